"""Codecs: one ±1 pattern per symbol of a register (paper §2.4.2, Figure 1C), and decoding.

Hadamard codecs (the default) take distinct rows of a Sylvester Hadamard matrix, chosen at
random, with every neuron's sign flipped at random (both keep the rows orthogonal), so
distinct keys are exactly orthogonal, as the fast store-erase rule needs. Random codecs
draw every entry ±1 independently (Katz et al. 2019): any layer size works, but distinct
patterns are only nearly orthogonal, so recalls carry crosstalk and decoding margins shrink
as a layer fills up (see :mod:`neurovm.nvm.capacity`).

The codec owns decoding: :meth:`Codec.decode_batch` turns activities ``[..., N]`` (NumPy or
torch) into symbol indices and margins; every other decoder calls it.
"""

from __future__ import annotations

import numpy as np

from neurovm.errors import show
from neurovm.machine import check_codec_size, next_pow2

#: A pattern names a symbol only if its normalized similarity to it exceeds this.
DECODE_THRESHOLD = 0.5


def hadamard(n: int) -> np.ndarray:
    """Sylvester's construction: an ``n x n`` ±1 matrix with orthogonal rows (n a power of 2)."""
    import numbers

    from neurovm.machine import max_build_bytes

    if isinstance(n, bool) or not isinstance(n, numbers.Integral):  # (cap32 X2)
        raise TypeError(f"Hadamard size must be an integer, got {n!r:.40}")
    if n < 1 or n & (n - 1):
        raise ValueError(f"Hadamard size must be a power of two, got {n}")
    if 8 * n * n > max_build_bytes():  # (2**40: a MemoryError)
        raise ValueError(f"a Hadamard matrix of size {n:,} needs {8 * n * n:,} bytes, over "
                         f"the build limit of {max_build_bytes():,}")
    return hadamard_rows(np.arange(n), n)


def hadamard_rows(rows: np.ndarray, n: int) -> np.ndarray:
    """Rows ``rows`` of the ``n x n`` Sylvester matrix without building it.

    ``H_2m = [[H_m, H_m], [H_m, -H_m]]``: row ``i`` of ``H_2m`` is row ``i mod m`` of
    ``H_m`` followed by the same row times -1 if bit ``log2 m`` of ``i`` is set. Doubling
    from ``H_1 = [1]`` costs about two writes per entry of the result.
    """
    rows = np.asarray(rows, dtype=np.int64)
    out = np.empty((len(rows), n))  # [S, n]
    out[:, :1] = 1.0
    m, level = 1, 0
    while m < n:
        flip = np.where((rows >> level) & 1, -1.0, 1.0)[:, None]  # [S, 1]
        np.multiply(out[:, :m], flip, out=out[:, m : 2 * m])
        m, level = 2 * m, level + 1
    return out


def _check_args(symbols, size, rng, kind: str) -> None:
    """cap32 X2: a TypeError or ValueError in one line for what no codec can be built from
    (size 0 gave a codec of no neurons whose every similarity is NaN, "ab" the symbols 'a'
    and 'b', a repeated symbol two patterns under one name, kind "hadamrd" a Hadamard
    codec, rng=5 an AttributeError, 2**40 random neurons a MemoryError)."""
    import numbers

    from neurovm.machine import max_build_bytes

    if kind not in ("hadamard", "random"):
        raise ValueError(f"codec kind must be 'hadamard' or 'random', got {kind!r:.40}")
    if not isinstance(symbols, (tuple, list)) or not all(isinstance(x, str) for x in symbols):
        raise TypeError(f"symbols must be a tuple or list of strings, got {symbols!r:.60}")
    if len(set(symbols)) != len(symbols):
        raise ValueError(f"symbols must be distinct, got {tuple(symbols)!r:.60}")
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator or None, got {type(rng).__name__}")
    if size is None:
        return
    if isinstance(size, bool) or not isinstance(size, numbers.Integral):
        raise TypeError(f"codec size must be an integer or None, got {size!r:.40}")
    if size < 1:
        raise ValueError(f"codec size must be at least 1, got {size}")
    need = 8 * int(size) * (len(symbols) + (kind == "hadamard"))  # the patterns (and rows)
    if need > max_build_bytes():
        raise ValueError(f"a codec of {size:,} neurons for {len(symbols)} symbols needs "
                         f"{need:,} bytes, over the build limit of {max_build_bytes():,}")


class Codec:
    """Bidirectional symbol <-> pattern table of one register.

    ``patterns`` has shape ``[S, N]``: row ``i`` is the pattern of ``symbols[i]``. ``kind`` is
    ``"hadamard"`` (exactly orthogonal rows; the size a power of two) or ``"random"``
    (independent ±1 entries; any size). For a Hadamard codec, ``rows`` and ``signs`` give
    the construction: ``patterns[i] = H[rows[i]] * signs``.
    """

    def __init__(self, symbols: tuple[str, ...], size: int | None = None,
                 rng: np.random.Generator | None = None, name: str = "?",
                 kind: str = "hadamard"):
        _check_args(symbols, size, rng, kind)
        rng = rng if rng is not None else np.random.default_rng(0)
        self.name = name
        self.symbols = tuple(symbols)
        self.kind = kind
        if kind == "random":
            n = size if size is not None else max(1, 4 * len(symbols))
            self.rows = None
            self.signs = None
            self.patterns = rng.choice(np.array([-1.0, 1.0]), size=(len(symbols), n))
        else:
            n = size if size is not None else next_pow2(len(symbols))
            check_codec_size(name, n, len(symbols))
            self.rows = rng.permutation(n)[: len(symbols)]
            self.signs = rng.choice(np.array([-1.0, 1.0]), size=n)
            self.patterns = hadamard_rows(self.rows, n) * self.signs  # [S, N]
        self.size = n
        self.index = {s: i for i, s in enumerate(self.symbols)}
        self._torch: dict = {}

    @property
    def orthogonal(self) -> bool:
        """Distinct patterns exactly orthogonal (what the closed-form compilation needs)."""
        return self.kind == "hadamard"

    def described(self) -> str:
        """'N random neurons, K symbols', in the singular where a count is 1 (for messages)."""
        def n(k: int, word: str) -> str:
            return f"{k} {word}" + ("" if k == 1 else "s")
        return f"{n(self.size, self.kind + ' neuron')}, {n(len(self.symbols), 'symbol')}"

    def encode(self, symbol: str) -> np.ndarray:
        i = self.index.get(symbol) if isinstance(symbol, str) else None
        if i is None:  # (api35 X7: a bare KeyError 'zz')
            raise ValueError(f"{show(symbol)} is not a symbol of the codec {self.name!r}")
        return self.patterns[i]

    def similarities(self, v):
        """Normalized dot products ``[..., S]`` of activities ``v [..., N]`` with every
        symbol's pattern: 1 for an exact match. NumPy in, NumPy out; torch in, torch out."""
        if not hasattr(v, "dtype"):  # (api35 X9: a list was "no attribute 'dtype'")
            try:
                v = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise TypeError(f"activities must be numbers [..., {self.size}], got "
                                f"{show(v)}") from None
        if v.ndim < 1 or v.shape[-1] != self.size:  # (numpy's or torch's matmul message)
            raise ValueError(f"activities must be [..., {self.size}] for the codec "
                             f"{self.name!r} ({self.size} neurons), got shape {tuple(v.shape)}")
        return v @ self._patterns_like(v).T / self.size

    def decode_batch(self, v, margins: bool = True):
        """Symbol indices and margins of activities ``v`` of shape ``[..., N]``.

        Returns ``(indices, margins)``, both ``[...]`` (NumPy or torch, like ``v``): the
        index of the most similar symbol, ``-1`` where no similarity exceeds
        :data:`DECODE_THRESHOLD` (too far from every symbol to name one); the margin is the
        best similarity minus the second best (``best + 1`` for a one-symbol codec), or
        None when ``margins`` is False (cheaper: one max instead of a top-2).
        """
        sims = self.similarities(v)  # [..., S]
        if isinstance(sims, np.ndarray):
            idx = sims.argmax(-1)
            best = np.take_along_axis(sims, idx[..., None], -1)[..., 0]
            idx = np.where(best > DECODE_THRESHOLD, idx, -1)
            if not margins:
                return idx, None
            if sims.shape[-1] < 2:
                return idx, best + 1.0
            top2 = -np.partition(-sims, 1, axis=-1)[..., :2]
            return idx, top2[..., 0] - top2[..., 1]
        import torch

        if not margins or sims.shape[-1] < 2:
            best, idx = sims.max(-1)
            idx = torch.where(best > DECODE_THRESHOLD, idx, torch.full_like(idx, -1))
            return idx, (best + 1.0 if margins else None)
        top, arg = sims.topk(2, dim=-1)
        idx = torch.where(top[..., 0] > DECODE_THRESHOLD, arg[..., 0], torch.full_like(arg[..., 0], -1))
        return idx, top[..., 0] - top[..., 1]

    def decode_symbols(self, v) -> tuple[list[str | None], np.ndarray]:
        """Symbols (None where undecodable) and margins of activities ``v [K, N]``."""
        idx, margin = self.decode_batch(np.asarray(v, dtype=float))
        return [self.symbols[i] if i >= 0 else None for i in idx.tolist()], margin

    def decode(self, v) -> tuple[str | None, float]:
        """The symbol one pattern ``v [N]`` represents and its margin over the next-closest
        symbol; ``(None, margin)`` when no symbol is similar enough (see decode_batch)."""
        syms, margin = self.decode_symbols(np.asarray(v, dtype=float)[None, :])
        return syms[0], float(margin[0])

    def _patterns_like(self, v):
        if isinstance(v, np.ndarray):
            return self.patterns
        key = (v.dtype, v.device)
        p = self._torch.get(key)
        if p is None:
            import torch

            p = self._torch[key] = torch.from_numpy(self.patterns).to(dtype=v.dtype, device=v.device)
        return p

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_torch"] = {}
        return state
