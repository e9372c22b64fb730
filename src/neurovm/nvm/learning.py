"""The fast store-erase learning rule (paper eq. 4) and the activation of eq. 5.

A connection C from register q to register r recalls v_r = sigma(W_C v_q) (eq. 1) and learns
by W_C(t+1) = W_C(t) + Delta W_C(t) (eq. 2) with Delta W_C = H(W_C, v_q, v_r) (eq. 3), H
the fast store-erase rule of eq. 4 (:func:`store_erase_delta`, :func:`fast_store_erase`).
"""

from __future__ import annotations

import math

import torch

TANH1 = math.tanh(1.0)


def sigma(a: torch.Tensor) -> torch.Tensor:
    """tanh(a) / tanh(1): stable fixed points at ±1 keep ±1 patterns clean (eq. 5)."""
    return torch.tanh(a) * (1.0 / TANH1)


def batched_mv(w: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """``w[b] @ x[b]`` for every b: ``w [B, N, M]``, ``x [B, M]`` -> ``[B, N]``.

    Written as rows times the transposed matrices, ``x[b]^T w[b]^T``: PyTorch's CPU ``bmm``
    of ``[B, N, M]`` by ``[B, M, 1]`` (a batch of matrix-vector products) runs 5-7x slower
    than this form at the NVM's sizes (measured: B = 24, 128 x 64, 248 against 35 us), and
    the per-instance memories (``ret``, a problem's tables) are read this way on every tick.
    The products are the same; the order of the sums may differ by kernel, but on the
    restacking NVM (``benchmarks/nvm_digest.py``: ticks, joint commands and final registers
    of 138 runs) and its gradients the results were bit-identical to the ``bmm`` form.
    """
    return torch.bmm(x.unsqueeze(1), w.transpose(1, 2)).squeeze(1)


def store_erase_delta(w: torch.Tensor, x: torch.Tensor, y: torch.Tensor,
                      out: torch.Tensor | None = None) -> torch.Tensor:
    """H(W, x, y) = (y - W x) x^T / N (eq. 4), N = len(x), the arguments checked (shapes
    below; one real floating dtype; a TypeError or ValueError naming what is wrong).

    Unbatched: ``w [Ny, Nx]``, ``x [Nx]``, ``y [Ny]``. Batched: ``w [B, Ny, Nx]`` (or shared
    ``[Ny, Nx]``), ``x [B, Nx]``, ``y [B, Ny]`` -> ``[B, Ny, Nx]``, written into ``out`` when
    given (a buffer reused across ticks saves a large allocation per store, and the heap
    fragmentation that allocations of that size, freed tick after tick among the small
    lasting ones of a recorded run, left behind: 380 MB for 5,400 ticks of a 512 x 1024 store).
    ``out`` takes no part in autograd: not while an argument requires grad.
    """
    _check_rule(w, x, y, out)
    return delta(w, x, y, out)


def _check_rule(w, x, y, out) -> None:
    """The arguments of eq. 4 (grad32 X4: numpy arrays, mismatched shapes or dtypes and
    ``out`` under autograd failed inside torch: AttributeError, IndexError, RuntimeError)."""
    for name, t in (("w", w), ("x", x), ("y", y)):
        if not isinstance(t, torch.Tensor) or not t.is_floating_point():
            got = str(t.dtype).removeprefix("torch.") if isinstance(t, torch.Tensor) \
                else type(t).__name__
            raise TypeError(f"{name} must be a real floating-point torch tensor, got {got}")
    if not w.dtype == x.dtype == y.dtype:
        raise TypeError(f"w, x and y must share one dtype, got {w.dtype}, {x.dtype}, {y.dtype}")
    batched = x.dim() == 2
    shapes = f"w {tuple(w.shape)}, x {tuple(x.shape)}, y {tuple(y.shape)}"
    ok = x.dim() in (1, 2) and x.shape[-1] > 0 and w.dim() in ((2, 3) if batched else (2,))
    if ok:
        rows = w.shape[-2]
        ok = w.shape[-1] == x.shape[-1] and tuple(y.shape) == (
            (x.shape[0], rows) if batched else (rows,)) and (w.dim() == 2 or
                                                             w.shape[0] == x.shape[0])
    if not ok:
        raise ValueError(f"store_erase_delta: expected w [Ny, Nx], x [Nx], y [Ny], or batched "
                         f"w [Ny, Nx] or [B, Ny, Nx], x [B, Nx], y [B, Ny]; got {shapes}")
    if out is None:
        return
    want = (*x.shape[:-1], w.shape[-2], x.shape[-1]) if batched else tuple(w.shape)
    if not isinstance(out, torch.Tensor) or tuple(out.shape) != want or out.dtype != w.dtype:
        got = f"{tuple(out.shape)} {out.dtype}" if isinstance(out, torch.Tensor) \
            else type(out).__name__
        raise ValueError(f"out must be a {w.dtype} tensor of shape {want}, got {got}")
    if torch.is_grad_enabled() and (w.requires_grad or x.requires_grad or y.requires_grad):
        raise ValueError("out= records no gradients: leave it out where w, x or y requires grad")


def delta(w: torch.Tensor, x: torch.Tensor, y: torch.Tensor,
          out: torch.Tensor | None = None) -> torch.Tensor:
    """:func:`store_erase_delta` unchecked: the network's own stores, every tick."""
    xn = x / x.shape[-1]  # scale the key, not the [.., Ny, Nx] product: one op fewer per entry
    if x.dim() == 1:
        return torch.outer(y - w @ x, xn) if out is None else torch.outer(y - w @ x, xn, out=out)
    wx = torch.einsum("...ij,bj->bi", w, x) if w.dim() == 2 else batched_mv(w, x)
    if out is None:
        return (y - wx).unsqueeze(2) * xn.unsqueeze(1)
    return torch.mul((y - wx).unsqueeze(2), xn.unsqueeze(1), out=out)


def fast_store_erase(w: torch.Tensor, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """W + H(W, x, y) (eqs. 2-4): after it, W x == y for ±1 x, and every key orthogonal to x
    is untouched (the arguments checked as :func:`store_erase_delta`'s)."""
    return w + store_erase_delta(w, x, y)
