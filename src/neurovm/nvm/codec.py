"""Codecs: one ±1 Hadamard pattern per symbol of a register (paper §2.4.2, Figure 1C).

Patterns are distinct rows of a Sylvester Hadamard matrix, chosen at random and with every
neuron's sign flipped at random (both keep the rows orthogonal), so distinct keys are exactly
orthogonal, as the fast store-erase rule needs. NumPy only.
"""

from __future__ import annotations

import numpy as np

from neurovm.machine import check_codec_size, next_pow2


def hadamard(n: int) -> np.ndarray:
    """Sylvester's construction: an ``n x n`` ±1 matrix with orthogonal rows (n a power of 2)."""
    if n < 1 or n & (n - 1):
        raise ValueError(f"Hadamard size must be a power of two, got {n}")
    h = np.ones((1, 1))
    while h.shape[0] < n:
        h = np.block([[h, h], [h, -h]])
    return h


class Codec:
    """Bidirectional symbol <-> pattern table of one register.

    ``patterns`` has shape ``[S, N]``: row ``i`` is the pattern of ``symbols[i]``.
    """

    def __init__(self, symbols: tuple[str, ...], size: int | None = None,
                 rng: np.random.Generator | None = None, name: str = "?"):
        n = size if size is not None else next_pow2(len(symbols))
        check_codec_size(name, n, len(symbols))
        rng = rng if rng is not None else np.random.default_rng(0)
        rows = rng.permutation(n)[: len(symbols)]
        signs = rng.choice(np.array([-1.0, 1.0]), size=n)
        self.name = name
        self.symbols = tuple(symbols)
        self.size = n
        self.patterns = hadamard(n)[rows] * signs  # [S, N]
        self.index = {s: i for i, s in enumerate(self.symbols)}

    def encode(self, symbol: str) -> np.ndarray:
        return self.patterns[self.index[symbol]]

    def similarities(self, v: np.ndarray) -> np.ndarray:
        """Normalized dot products with every symbol's pattern: 1 for an exact match."""
        return self.patterns @ np.asarray(v, dtype=float) / self.size

    def decode(self, v: np.ndarray) -> tuple[str | None, float]:
        """The symbol ``v`` represents and its margin over the next-closest symbol.

        Returns ``(None, margin)`` when no symbol's similarity exceeds 1/2 (the pattern is too
        far from every symbol to name one).
        """
        sims = self.similarities(v)
        order = np.argsort(sims)[::-1]
        best = sims[order[0]]
        second = sims[order[1]] if len(order) > 1 else -1.0
        margin = float(best - second)
        return (self.symbols[order[0]] if best > 0.5 else None), margin
