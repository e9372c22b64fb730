"""What training did to a symbolic connection (``above``, ``right_of``, ``next`` ...): which
associations moved, in which direction, and what that does to the recalled symbols.

A compiled connection is an associative memory: for a bound key x (a ±1 pattern of the
source codec) W(0) x = y, the ±1 pattern of the value it recalls (fast store-erase, eq. 4),
so the *association strength* of x -> s, a_s(x) = s . W x / N_dst, is 1 for the stored
value and 0 for every other symbol s. Training moves W by dW; per key we report

- ``association_change`` da_s(x) = s . dW x / N_dst for the destination symbols it moved
  most: + towards s, - away from s (the stored value's own strength falling is the
  association weakening; another symbol's rising is a rival growing);
- ``change_outside_symbols``: the part of dW x orthogonal to every destination symbol, as
  the root mean square per neuron (1: a whole ±1 pattern). No a_s sees it, yet through
  sigma it can wash a recall out (sym33 X2: such a key read "unchanged" everywhere and was
  listed last); keys are ranked by the larger of it and their largest da_s(x);
- keys W(0) leaves unbound (recalling nothing) are skipped, but for one the tuned W makes
  recall a symbol: it is listed with ``compiled`` None;
- the recalled symbol and its margin (best - second similarity after sigma, eq. 5) under
  W(0) and under the tuned W: 0 or more, whichever symbol is recalled (one that is not
  the compiled one shows in ``tuned``, not in the margin);
- ``in_key_span``: the share of |dW| (Frobenius) that lies in the span of the source
  codec's patterns (None where dW is 0). The rest moves directions no key ever presents:
  it changes no recall.
"""

from __future__ import annotations

import numpy as np
import torch

from neurovm.nvm.learning import sigma
from neurovm.trace import checked_count

#: an association change this small is the float32 rounding of the weights, not a direction
#: (expl31 X2: an untouched connection listed "away from b0 +0.0000")
UNCHANGED = 1e-6


def explain_associations(w0: torch.Tensor, w1: torch.Tensor, src, dst, top: int = 5,
                         per_key: int = 2) -> dict:
    """Association changes of one symbolic connection, W(0) -> W(1) ``[N_dst, N_src]``.

    Args:
        src, dst: the source and destination codecs (:class:`~neurovm.nvm.codec.Codec`).
        top: how many keys to list (the largest change first: along a symbol or off them).
        per_key: how many destination symbols to list per key.
    """
    w0, w1 = _checked(w0, w1, src, dst)  # (sym33 X1: AttributeError, or top=-2 cut keys)
    top, per_key = checked_count(top, "top", 1), checked_count(per_key, "per_key", 1)
    x = torch.from_numpy(src.patterns).T  # [N_src, S_src]
    dw = w1 - w0
    assoc = dst.patterns @ (dw @ x).numpy() / dst.size  # [S_dst, S_src]: da_s(x)
    s0, m0 = dst.decode_symbols(sigma(w0 @ x).numpy().T)  # the codec decodes, [S_src]
    s1, m1 = dst.decode_symbols(sigma(w1 @ x).numpy().T)
    # projection of dW onto the span of the keys: Q Q^T, Q an orthonormal basis of it (for a
    # Hadamard codec patterns / sqrt N; sym33 X7: that for random patterns made 107 %)
    q = _basis(src.patterns.T)  # [N_src, rank]
    dwn = dw.numpy()
    total = float(np.linalg.norm(dwn))
    in_span = float(np.linalg.norm(dwn @ q)) / total if total else None  # (no change: none)
    outside = _outside_symbols((dw @ x).numpy(), dst)  # [S_src]
    keys = []
    for k, key in enumerate(src.symbols):
        if s0[k] is None and s1[k] is None:
            continue  # unbound, and still so: no association to read (one that training
            # bound is listed, compiled None: sym33 X5, "0 decode differently" hid it)
        order = np.argsort(-np.abs(assoc[:, k]))[:per_key]
        keys.append({
            "key": key, "compiled": s0[k], "tuned": s1[k],
            "margin_compiled": float(m0[k]), "margin_tuned": float(m1[k]),
            "largest_change": float(np.abs(assoc[:, k]).max()),
            "change_outside_symbols": float(outside[k]),
            "associations": [{"symbol": dst.symbols[i], "association_change": float(assoc[i, k]),
                              "direction": _direction(float(assoc[i, k]))}
                             for i in order],
        })
    # a recall moved off every symbol (sym33 X2) counts as much as one moved along them
    # in steps of UNCHANGED: keys tied but for float32's rounding keep the codec's order
    # (sym33 X8: four unmoved keys of `next` came in the order of their 1e-8 noise)
    keys.sort(key=lambda e: -round(max(e["largest_change"], e["change_outside_symbols"])
                                   / UNCHANGED))
    stored = [assoc[dst.index[e["compiled"]], src.index[e["key"]]] for e in keys
              if e["compiled"] is not None]
    return {
        "in_key_span": in_span,
        "bound_keys": len(stored),
        "keys_recalling_differently": [e["key"] for e in keys if e["tuned"] != e["compiled"]],
        "mean_stored_association_change": float(np.mean(stored)) if stored else None,
        "largest_association_changes": keys[:top],
    }


def _basis(a: np.ndarray) -> np.ndarray:
    """An orthonormal basis ``[N, rank]`` of the span of the columns of ``a``."""
    u, sv, _ = np.linalg.svd(a, full_matrices=False)
    return u[:, sv > sv.max() * max(a.shape) * np.finfo(float).eps] if sv.size else u


def _outside_symbols(dy: np.ndarray, dst) -> np.ndarray:
    """Per key, the part of its recall's change ``dy [N_dst, S_src]`` that no destination
    symbol reads (orthogonal to all their patterns), as the root mean square per neuron: 1
    for a whole ±1 pattern's worth, the scale of an association change."""
    p = dst.patterns.T  # [N_dst, S_dst]
    along = p @ np.linalg.lstsq(p, dy, rcond=None)[0]  # the projection onto the symbols
    return np.linalg.norm(dy - along, axis=0) / np.sqrt(dst.size)


def _checked(w0, w1, src, dst) -> tuple[torch.Tensor, torch.Tensor]:
    """The two weight sets as float64, after a TypeError or ValueError for anything that is
    not two finite ``[N_dst, N_src]`` tensors and two codecs."""
    from neurovm.errors import show
    from neurovm.nvm.codec import Codec

    for name, c in (("src", src), ("dst", dst)):
        if not isinstance(c, Codec):
            raise TypeError(f"{name} must be a Codec, got {show(c)}")
    shape = (dst.size, src.size)
    for name, w in (("w0", w0), ("w1", w1)):
        if not isinstance(w, torch.Tensor) or not w.is_floating_point():
            raise TypeError(f"{name} must be a floating-point torch.Tensor, got {show(w)}")
        if tuple(w.shape) != shape:
            raise ValueError(f"{name} must have shape [dst.size, src.size] = {list(shape)}, "
                             f"got {list(w.shape)}")
        if not bool(torch.isfinite(w).all()):
            raise ValueError(f"{name} holds NaN or infinite values")
    return w0.detach().double(), w1.detach().double()


def _direction(change: float) -> str:
    """``towards`` / ``away from`` the symbol, or ``unchanged`` within :data:`UNCHANGED`."""
    if abs(change) <= UNCHANGED:
        return "unchanged"
    return "towards" if change > 0 else "away from"
