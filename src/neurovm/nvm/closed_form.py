"""Compiling many associations at once: the fast store-erase rule in closed form.

Storing pairs ``(x_i, y_i)`` one step at a time (eq. 4) from weights ``W``::

    W <- W + (y_i - W x_i) x_i^T / N            for i = 1 .. K

leaves, when the keys are distinct and exactly orthogonal (``x_i^T x_j = N δ_ij``: every step
sees ``W x_i`` untouched by the earlier ones)::

    W' = W + (Y - W X) X^T / N                   X = [x_1 .. x_K], Y = [y_1 .. y_K]

one matrix product instead of K rank-one updates. For a Hadamard codec the keys are rows of
``H D`` (Sylvester matrix, neuron signs ``D``), so ``Y X^T = Z H D`` with ``Z`` the values
scattered to the keys' Hadamard rows: a fast Walsh–Hadamard transform of ``Z``'s rows,
O(M N log N) whatever K is, and exact for ±1 values (integer sums). A build of 2,000 program
addresses is then a fraction of a second. Random codes are not orthogonal: there the rule
is applied step by step, as the network itself would.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from neurovm.nvm.codec import Codec, hadamard

#: Rows of Z transformed at a time: bounds the scratch memory (bytes) of a large build.
CHUNK_BYTES = 32 * 2**20


#: The first log2(RADIX) butterfly passes are done at once, as a product with H_RADIX.
RADIX = 32


def fwht_(x: torch.Tensor) -> torch.Tensor:
    """Walsh–Hadamard transform of every row of ``x [R, N]`` in place (``x <- x H``, N a
    power of two): a product with a small Sylvester matrix for the low bits, then
    butterflies (sums and differences) for the others."""
    R, N = x.shape
    h = 1
    if N >= RADIX:
        small = torch.from_numpy(hadamard(RADIX)).to(x.dtype)
        x.copy_((x.view(-1, RADIX) @ small).view(R, N))  # H_N = H_(N/r) ⊗ H_r
        h = RADIX
    while h < N:
        v = x.view(R, N // (2 * h), 2, h)
        a, b = v[:, :, 0, :], v[:, :, 1, :]
        s = a + b
        b.sub_(a).neg_()  # a - b
        a.copy_(s)
        h *= 2
    return x


def _sequential_low_rank(keys: Codec, key_idx: np.ndarray, table: np.ndarray,
                         val_idx: np.ndarray, base: torch.Tensor | None) -> torch.Tensor:
    """The K store-erase steps one at a time, for keys that are not orthogonal (random
    codes), without touching the [M, N] weights K times: after step k the weights are
    ``W + sum_{i<=k} a_i x_i^T`` with ``a_k = (y_k - W x_k - sum_{i<k} a_i (x_i . x_k)) / N``,
    so the steps need only the keys' Gram matrix, and W once at the end (one product). The
    same steps as :func:`~neurovm.nvm.learning.fast_store_erase` in a loop, summed in
    another order (equal to rounding)."""
    N = keys.size
    x = torch.from_numpy(keys.patterns[key_idx])  # [K, N]
    y = torch.from_numpy(np.ascontiguousarray(table[val_idx])).double()  # [K, M]
    gram = x @ x.T  # [K, K]
    r = y.T.clone()  # [M, K]: y_k - W x_k, then a_k N
    if base is not None:
        r -= base.double() @ x.T
    a = torch.empty_like(r)
    for k in range(len(key_idx)):
        col = r[:, k] - a[:, :k] @ gram[:k, k] if k else r[:, k]
        a[:, k] = col / N
    w = a @ x
    return w if base is None else w + base.double()


def _small(k: int, n: int) -> bool:
    """Few enough keys that plain matrix products beat the transform."""
    return k <= 2 * math.log2(max(n, 2)) + 8


def stored_weights(keys: Codec, key_idx: np.ndarray, table: np.ndarray, val_idx: np.ndarray,
                   base: torch.Tensor | None = None, rows_out: int | None = None) -> torch.Tensor:
    """Weights ``[M, N]`` (float64) after storing value ``table[val_idx[i]]`` under the pattern
    of key symbol ``key_idx[i]`` for every ``i``, one fast store-erase step each, from
    ``base`` (zeros if None). Keys must be distinct. ``table``: ``[V, M]`` value rows (a
    destination codec's patterns, gate vectors, real vectors); ``rows_out``: M when the
    table has no rows to tell it."""
    M = table.shape[1] if table.ndim == 2 and table.shape[0] else int(rows_out or 0)
    N, K = keys.size, len(key_idx)
    if K == 0:
        return torch.zeros(M, N, dtype=torch.float64) if base is None else base.double().clone()
    if not keys.orthogonal:
        return _sequential_low_rank(keys, key_idx, table, val_idx, base)
    if _small(K, N):
        x = torch.from_numpy(keys.patterns[key_idx])  # [K, N]
        y = torch.from_numpy(np.ascontiguousarray(table[val_idx]))  # [K, M]
        if base is None:
            return y.T @ (x / N)
        w = base.double()
        return w + (y.T - w @ x.T) @ (x / N)
    w = torch.empty(M, N, dtype=torch.float64) if base is None else base.double().clone()
    rows = torch.from_numpy(keys.rows[key_idx])  # Hadamard row of every key
    scale = torch.from_numpy(keys.signs) / N  # D / N
    step = max(1, CHUNK_BYTES // (8 * N))
    buf = torch.empty(min(step, M), N, dtype=torch.float64)
    for m0 in range(0, M, step):
        m1 = min(M, m0 + step)
        z = buf[: m1 - m0].zero_()
        z[:, rows] = torch.from_numpy(np.ascontiguousarray(table[val_idx, m0:m1].T))
        if base is not None:  # subtract W X: the old values of the keys being rewritten
            z[:, rows] -= fwht_(w[m0:m1] * torch.from_numpy(keys.signs))[:, rows]
            w[m0:m1] += fwht_(z) * scale
        else:
            w[m0:m1] = fwht_(z) * scale
    return w
