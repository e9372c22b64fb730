"""Fast store-erase learning (paper eq. 4), the activation (eq. 5), codecs and Hadamard.

The store-erase rule must replicate a key-value table (paper §2.4.2, Katz et al. 2019): the
oracle is a Python dict fed the same stores.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from neurovm.errors import NeurovmError
from neurovm.machine import MachineBuilder
from neurovm.nvm import Codec, fast_store_erase, hadamard, sigma, store_erase_delta

KEYS = tuple(f"k{i}" for i in range(6))
VALUES = tuple(f"v{i}" for i in range(5))


def codecs(seed: int = 0, key_size: int | None = None, value_size: int | None = None):
    rng = np.random.default_rng(seed)
    return Codec(KEYS, key_size, rng, "key"), Codec(VALUES, value_size, rng, "val")


def t(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.asarray(a, dtype=np.float64))


def recall(w: torch.Tensor, kc: Codec, vc: Codec, key: str) -> str | None:
    return vc.decode(sigma(w @ t(kc.encode(key))).numpy())[0]


# ---------------------------------------------------------------------- store-erase


def test_store_then_recall_gives_the_value() -> None:
    kc, vc = codecs()
    w = torch.zeros(vc.size, kc.size, dtype=torch.float64)
    w = fast_store_erase(w, t(kc.encode("k2")), t(vc.encode("v3")))
    assert torch.allclose(w @ t(kc.encode("k2")), t(vc.encode("v3")), atol=1e-12)
    # sigma keeps a clean ±1 pattern clean (eq. 5 has fixed points at ±1)
    assert torch.allclose(sigma(w @ t(kc.encode("k2"))), t(vc.encode("v3")), atol=1e-12)
    assert recall(w, kc, vc, "k2") == "v3"


def test_second_store_with_the_same_key_overwrites() -> None:
    kc, vc = codecs()
    w = torch.zeros(vc.size, kc.size, dtype=torch.float64)
    w = fast_store_erase(w, t(kc.encode("k1")), t(vc.encode("v0")))
    w = fast_store_erase(w, t(kc.encode("k1")), t(vc.encode("v4")))
    # exactly the new value: the old one is erased, not merely outvoted
    assert torch.allclose(w @ t(kc.encode("k1")), t(vc.encode("v4")), atol=1e-12)
    assert recall(w, kc, vc, "k1") == "v4"


def test_other_keys_are_untouched() -> None:
    kc, vc = codecs(seed=5)
    w = torch.zeros(vc.size, kc.size, dtype=torch.float64)
    for k, v in zip(KEYS, VALUES):
        w = fast_store_erase(w, t(kc.encode(k)), t(vc.encode(v)))
    before = {k: w @ t(kc.encode(k)) for k in KEYS}
    w2 = fast_store_erase(w, t(kc.encode("k0")), t(vc.encode("v2")))
    for k in KEYS[1:]:
        assert torch.allclose(w2 @ t(kc.encode(k)), before[k], atol=1e-12)
    # the update is rank one along the stored key: H x' = 0 for every orthogonal key x'
    h = store_erase_delta(w, t(kc.encode("k0")), t(vc.encode("v2")))
    assert torch.linalg.matrix_rank(h) == 1
    for k in KEYS[1:]:
        assert torch.allclose(
            h @ t(kc.encode(k)), torch.zeros(vc.size, dtype=torch.float64), atol=1e-12
        )


def test_unbound_key_recalls_nothing() -> None:
    kc, vc = codecs()
    w = fast_store_erase(
        torch.zeros(vc.size, kc.size, dtype=torch.float64), t(kc.encode("k0")), t(vc.encode("v0"))
    )
    assert torch.allclose(w @ t(kc.encode("k1")), torch.zeros(vc.size, dtype=torch.float64))
    assert recall(w, kc, vc, "k1") is None


@settings(max_examples=60, deadline=None)
@given(
    stores=st.lists(st.tuples(st.sampled_from(KEYS), st.sampled_from(VALUES)), max_size=25),
    seed=st.integers(0, 1000),
    roomy=st.booleans(),
)
def test_store_erase_replicates_a_dict(stores, seed: int, roomy: bool) -> None:
    """Any sequence of stores recalls exactly what a Python dict holds (unbound: nothing)."""
    kc, vc = codecs(seed, 16 if roomy else None, 16 if roomy else None)
    w = torch.zeros(vc.size, kc.size, dtype=torch.float64)
    table: dict[str, str] = {}
    for k, v in stores:
        w = fast_store_erase(w, t(kc.encode(k)), t(vc.encode(v)))
        table[k] = v
    for k in KEYS:
        assert recall(w, kc, vc, k) == table.get(k)


@settings(max_examples=40, deadline=None)
@given(data=st.data(), batch=st.integers(1, 4), seed=st.integers(0, 1000))
def test_batched_delta_equals_per_instance_delta(data, batch: int, seed: int) -> None:
    kc, vc = codecs(seed)
    ws = []
    for _ in range(batch):  # each instance with its own prior memory
        w = torch.zeros(vc.size, kc.size, dtype=torch.float64)
        for k, v in data.draw(
            st.lists(st.tuples(st.sampled_from(KEYS), st.sampled_from(VALUES)), max_size=4)
        ):
            w = fast_store_erase(w, t(kc.encode(k)), t(vc.encode(v)))
        ws.append(w)
    keys = data.draw(st.lists(st.sampled_from(KEYS), min_size=batch, max_size=batch))
    vals = data.draw(st.lists(st.sampled_from(VALUES), min_size=batch, max_size=batch))
    x = torch.stack([t(kc.encode(k)) for k in keys])  # [B, Nx]
    y = torch.stack([t(vc.encode(v)) for v in vals])  # [B, Ny]
    wb = torch.stack(ws)  # [B, Ny, Nx]
    got = store_erase_delta(wb, x, y)
    want = torch.stack([store_erase_delta(ws[b], x[b], y[b]) for b in range(batch)])
    assert got.shape == (batch, vc.size, kc.size)
    assert torch.allclose(got, want, atol=1e-12)
    assert torch.allclose(fast_store_erase(wb, x, y), wb + want, atol=1e-12)
    # a shared [Ny, Nx] memory broadcast over the batch
    shared = store_erase_delta(ws[0], x, y)
    assert torch.allclose(
        shared,
        torch.stack([store_erase_delta(ws[0], x[b], y[b]) for b in range(batch)]),
        atol=1e-12,
    )


def test_delta_matches_eq4_by_hand() -> None:
    w = torch.tensor([[0.5, -1.0], [2.0, 0.0]], dtype=torch.float64)
    x = torch.tensor([1.0, -1.0], dtype=torch.float64)
    y = torch.tensor([1.0, 1.0], dtype=torch.float64)
    # y - W x = [1 - 1.5, 1 - 2] = [-0.5, -1];  outer with x, / N = 2
    want = torch.tensor([[-0.25, 0.25], [-0.5, 0.5]], dtype=torch.float64)
    assert torch.allclose(store_erase_delta(w, x, y), want)


def test_sigma_is_tanh_over_tanh1_with_fixed_points_at_pm1() -> None:
    a = torch.tensor([-1.0, 0.0, 1.0, 0.3, -2.0], dtype=torch.float64)
    assert torch.allclose(sigma(a), torch.tanh(a) / math.tanh(1.0))
    assert sigma(torch.tensor(1.0, dtype=torch.float64)).item() == pytest.approx(1.0, abs=1e-15)
    assert sigma(torch.tensor(-1.0, dtype=torch.float64)).item() == pytest.approx(-1.0, abs=1e-15)
    # stable: a perturbed pattern moves back toward ±1
    for x0 in (0.8, 1.2):
        x = torch.tensor(x0, dtype=torch.float64)
        for _ in range(30):
            x = sigma(x)
        assert x.item() == pytest.approx(1.0, abs=1e-6)


# ---------------------------------------------------------------------- codecs


@pytest.mark.parametrize(
    "n_symbols, size", [(1, None), (3, None), (4, None), (5, None), (5, 32), (16, None), (17, 64)]
)
def test_codec_patterns_are_orthogonal_pm1_rows(n_symbols: int, size: int | None) -> None:
    syms = tuple(f"s{i}" for i in range(n_symbols))
    c = Codec(syms, size, np.random.default_rng(n_symbols), "r")
    n = c.size
    assert n == (size or 1 << max(0, (n_symbols - 1).bit_length()))
    assert c.patterns.shape == (n_symbols, n)
    assert set(np.unique(c.patterns)) <= {-1.0, 1.0}
    assert np.array_equal(c.patterns @ c.patterns.T, n * np.eye(n_symbols))  # P P^T = N I
    assert len({row.tobytes() for row in c.patterns}) == n_symbols  # distinct rows
    for s in syms:
        assert np.array_equal(c.encode(s), c.patterns[c.index[s]])


def test_codec_is_seeded() -> None:
    a = Codec(KEYS, None, np.random.default_rng(7))
    b = Codec(KEYS, None, np.random.default_rng(7))
    c = Codec(KEYS, None, np.random.default_rng(8))
    assert np.array_equal(a.patterns, b.patterns)
    assert not np.array_equal(a.patterns, c.patterns)


def test_decode_exact_patterns_with_full_margin() -> None:
    c = Codec(KEYS, 16, np.random.default_rng(1))
    for s in KEYS:
        sym, margin = c.decode(c.encode(s))
        assert sym == s
        assert margin == pytest.approx(1.0)  # similarity 1 to itself, 0 to every other row
    assert np.allclose(c.similarities(c.encode("k3")), np.eye(len(KEYS))[3])


def test_decode_noisy_pattern_and_margin() -> None:
    c = Codec(KEYS, 16, np.random.default_rng(2))
    v = c.encode("k4").copy()
    v[:3] *= -1  # three of 16 neurons flipped: similarity 1 - 2*3/16
    sym, margin = c.decode(v)
    assert sym == "k4"
    assert c.similarities(v)[c.index["k4"]] == pytest.approx(1 - 6 / 16)
    assert 0 < margin < 1
    # scaled-down patterns still decode (tanh(1)-ish amplitudes), with a smaller margin
    sym, margin = c.decode(0.7 * c.encode("k1"))
    assert sym == "k1" and margin == pytest.approx(0.7)


def test_decode_refuses_patterns_far_from_every_symbol() -> None:
    c = Codec(KEYS, 8, np.random.default_rng(3))
    assert c.decode(np.zeros(8))[0] is None  # an unbound-key recall
    mix = 0.5 * (c.encode("k0") + c.encode("k1"))  # similarity exactly 1/2 to both
    sym, margin = c.decode(mix)
    assert sym is None and margin == pytest.approx(0.0)
    sym, margin = c.decode(0.6 * c.encode("k0") + 0.4 * c.encode("k1"))
    assert sym == "k0" and margin == pytest.approx(0.2)


def test_codec_too_small_is_a_user_error() -> None:
    with pytest.raises(
        NeurovmError, match="codec too small: register 'loc' has 5 symbols but size 4"
    ):
        Codec(tuple("abcde"), 4, name="loc")
    with pytest.raises(NeurovmError, match="not a power of two"):
        Codec(tuple("abc"), 6, name="loc")
    with pytest.raises(NeurovmError, match="codec too small"):
        MachineBuilder().register("loc", list("abcde"), size=4)


# ---------------------------------------------------------------------- hadamard


@pytest.mark.parametrize("n", [1, 2, 4, 8, 64])
def test_hadamard_properties(n: int) -> None:
    h = hadamard(n)
    assert h.shape == (n, n)
    assert set(np.unique(h)) <= {-1.0, 1.0}
    assert np.array_equal(h @ h.T, n * np.eye(n))
    assert np.array_equal(h, h.T)  # Sylvester's construction is symmetric
    assert np.all(h[0] == 1) and np.all(h[:, 0] == 1)
    if n > 1:  # H_2n = [[H, H], [H, -H]]
        half = hadamard(n // 2)
        assert np.array_equal(h, np.block([[half, half], [half, -half]]))


@pytest.mark.parametrize("n", [0, 3, 6, 12, -4])
def test_hadamard_rejects_sizes_that_are_not_powers_of_two(n: int) -> None:
    with pytest.raises(ValueError):
        hadamard(n)


# ---------------------------------------------------------------------- build limit


@pytest.mark.parametrize(
    "src, largest",
    [
        (".stack 100000\n.register a x\nmain: put a x\n", "connection 'push' 131072 x 131072"),
        (".register t a b nil\n.codec t 65536\n.connection f t t default nil\nmain: recall f\n",
         "connection 'f' 65536 x 65536"),
        (".register many " + " ".join(f"s{i}" for i in range(20_000)) + "\nmain: put many s1\n",
         "the codec of 'many' (20000 symbols x 32768 neurons)"),
    ],
)
def test_builds_over_the_limit_fail_before_allocating(src: str, largest: str) -> None:
    import time

    from neurovm.asm import assemble
    from neurovm.nvm import compile_program
    from neurovm.nvm.compile import build_bytes

    program = assemble(src, "big.nasm")
    need, what = build_bytes(program)
    assert what == largest and need > 4 * 2**30
    t0 = time.perf_counter()
    with pytest.raises(NeurovmError) as info:
        compile_program(program)
    assert time.perf_counter() - t0 < 5  # an estimate, not an allocation
    text = str(info.value)
    assert text.startswith(f"big.nasm: building the NVM (largest: {largest}) needs about ")
    assert "over the build limit of 4.0 GiB" in text and "\n" not in text
    # the argument moves the limit (here: down, so a small build is refused too)
    small = assemble(".register a x y\nmain: put a x\n", "small.nasm")
    compile_program(small)
    with pytest.raises(NeurovmError, match="over the build limit of 100 B"):
        compile_program(small, max_build_bytes=100)


def test_build_estimate_counts_what_compiling_allocates() -> None:
    from neurovm.asm import assemble_file
    from neurovm.nvm import compile_program
    from neurovm.nvm.compile import build_bytes

    program = assemble_file(Path(__file__).resolve().parent.parent / "examples" / "counter.nasm")
    c = compile_program(program)
    held = 8 * (c.exe.numel() + sum(w.numel() for w in c.weights.values())
                + sum(cd.patterns.size for cd in c.codecs.values()))
    need, _ = build_bytes(program)
    assert held <= need <= 2 * held


def test_decode_batch_numpy_and_torch_agree_with_decode() -> None:
    c = Codec(KEYS, 16, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    v = np.stack([c.encode("k2"), 0.7 * c.encode("k5"), np.zeros(16),
                  0.6 * c.encode("k0") + 0.4 * c.encode("k1"), rng.standard_normal(16)])
    idx, margin = c.decode_batch(v)  # [5], [5]
    want = [c.decode(row) for row in v]
    assert [c.symbols[i] if i >= 0 else None for i in idx] == [w[0] for w in want]
    assert np.allclose(margin, [w[1] for w in want])
    tidx, tmargin = c.decode_batch(torch.from_numpy(v))
    assert tidx.tolist() == idx.tolist() and np.allclose(tmargin.numpy(), margin)
    syms, m = c.decode_symbols(v[:2])
    assert syms == ["k2", "k5"] and np.allclose(m, [1.0, 0.7])
    # leading batch dimensions pass through: [2, 5, N] -> [2, 5]
    assert c.decode_batch(np.stack([v, v]))[0].shape == (2, 5)


@pytest.mark.parametrize("shape", [(3, 1), (1, 3), (4, 4), (8, 2)])
def test_the_runs_transposed_weights_are_copies_that_a_store_keeps_in_step(shape) -> None:
    """W^T is kept for fast recalls and updated by the stores in place; a view of W (which
    ``.T.contiguous()`` returns when a side has size 1) would take every change twice."""
    from neurovm.nvm import tick
    from neurovm.nvm.state import RunState

    g = torch.Generator().manual_seed(0)
    w = torch.randn(*shape, generator=g, dtype=torch.float64)
    x = torch.randn(1, shape[1], generator=g, dtype=torch.float64).sign()
    y = torch.randn(1, shape[0], generator=g, dtype=torch.float64).sign()
    s = RunState(W={"c": w}, acts={"x": x, "y": y}, gb=torch.zeros(1, 1, dtype=torch.bool),
                 halted=torch.zeros(1, dtype=torch.bool), ticks=[-1], outcome=["limit"])
    wt = s.wt("c")
    assert wt.data_ptr() != w.data_ptr() and wt.is_contiguous()
    plan = tick.Plan(recalls=[], stores=[("c", "x", "y", 0, True)], halt=False)
    tick.stores(s, plan, grad=False)  # the store of one instance: W and W^T in place
    x, y = x[0], y[0]
    assert torch.equal(s.wt("c"), w.T.contiguous())
    assert torch.allclose(w @ x, y)  # eq. 4: after the store, W x == y


def test_a_build_just_over_the_limit_says_so_in_bytes():
    """1 byte over a 23.6 MiB limit read "needs about 23.6 MiB ... over the build limit of
    23.6 MiB"; where the rounded figures are equal, the message gives the bytes."""
    from neurovm.errors import NeurovmError
    from neurovm.machine import check_build_bytes

    limit = 24_747_000
    with pytest.raises(NeurovmError, match=re.escape(
            "needs about 24,747,001 bytes of memory, over the build limit of 24,747,000 bytes")):
        check_build_bytes(limit + 1, "the program", limit)
    check_build_bytes(limit, "the program", limit)
