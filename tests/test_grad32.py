"""Campaign grad32: the differentiable NVM's gradients and what the machine side of training
takes as weights (X1, X2, ...)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from neurovm.blocks.problem import sample_problem
from neurovm.episode import compiled_restack, ik_table, machine_commands, restack_nvm
from neurovm.experiments import rl
from neurovm.nvm import fast_store_erase, store_erase_delta

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _problems(n: int = 2) -> list:
    return [sample_problem(np.random.default_rng(s), 3, 4) for s in range(n)]


# --------------------------------------------------------------------------- X1


@pytest.mark.parametrize("names", [("obj_at",), ("loc_of", "goal"), None])
def test_x1_weights_naming_a_problem_connection_are_refused(names):
    """A problem connection given in ``weights`` replaced every problem's memories (a whole
    weight set, dict(nvm.weights), ran the blank compiled ones: 1 motion, "halt")."""
    nvm = restack_nvm(4, 3, "none")
    weights = dict(nvm.weights) if names is None else {n: nvm.weights[n] for n in names}
    with pytest.raises(ValueError, match="a problem connection"):
        machine_commands(_problems(), "nvm", sim="none", weights=weights)


def test_x1_trainable_weights_still_run_as_before():
    nvm = restack_nvm(4, 3, "none")
    plain = machine_commands(_problems(), "nvm", sim="none")
    given = machine_commands(_problems(), "nvm", sim="none",
                             weights={"ik": nvm.weights["ik"].clone()})
    assert given.ticks == plain.ticks and given.outcomes == plain.outcomes
    assert [len(c) for c in given.commands] == [len(c) for c in plain.commands]
    assert all(len(c) > 1 for c in plain.commands)


# --------------------------------------------------------------------------- X2


def test_x2_grad_with_the_rvm_is_refused():
    """grad=True with the RVM was taken and gave Commands.means None for every problem."""
    with pytest.raises(ValueError, match="grad=True is for the NVM"):
        machine_commands(_problems(1), "rvm", sim="none", grad=True)
    run = machine_commands(_problems(1), "rvm", sim="none")  # grad=False: as before
    assert run.commands[0].means is None and run.outcomes == ["halt"]


# --------------------------------------------------------------------------- X3

# a loop that recalls, stores and recalls the stored symbols back: sigma on every write
LOOP = """
.register a p q r nil
.register b u v w nil
.register c c0 c1 c2 c3 nil
.connection f a b
.memory f p u
.memory f q v
.memory f r w
.memory f nil nil
.connection t c b plastic default nil
.connection nx c c
.memory nx c0 c1
.memory nx c1 c2
.memory nx c2 c3
.memory nx c3 nil
.connection ca c a default nil
.memory ca c0 p
.memory ca c1 q
.memory ca c2 r
.program second other
main:
    put c c0
loop:
    recall ca
    recall f
    store t
    recall nx
    cmp c c3
    jne loop
    put c c1
    recall t
    halt
other:
    put c c1
    jmp loop
"""


def _loop_nvm(dtype):
    from neurovm.asm import assemble
    from neurovm.nvm import NVM, compile_program

    return NVM(compile_program(assemble(LOOP, "loop.nasm"), seed=1), dtype=dtype)


@pytest.mark.parametrize("dtype", [torch.float16, torch.float32, torch.float64])
@pytest.mark.parametrize("starts", [None, ["main", "second", "second", "main", "second"]])
def test_x3_autograd_on_gives_the_same_forward_as_off(dtype, starts):
    """sigma with gradients multiplied by the Python float 1/tanh(1), without by its 0-dim
    tensor: in float16 the two products differ by an ulp, and the outputs by 3."""
    nvm = _loop_nvm(dtype)
    batch = 1 if starts is None else len(starts)
    runs = []
    for grad in (False, True):
        w = {n: nvm.weights[n].clone().requires_grad_(grad) for n in ("f", "ca")}
        runs.append(nvm.run(batch, weights=w, outputs=("b",), starts=starts))
    trained = w["f"]
    off, on = runs
    assert on.ticks == off.ticks and on.outcome == off.outcome == ["halt"] * batch
    for a, b in zip(off.outputs["b"], on.outputs["b"]):
        assert [t for t, _ in a] == [t for t, _ in b] and len(a) >= 2
        for (_, x), (_, y) in zip(a, b):
            assert torch.equal(x, y.detach())
    for name, v in off.acts.items():
        assert torch.equal(v, on.acts[name].detach()), name
    (g,) = torch.autograd.grad(sum(v.float().sum() for _, v in on.outputs["b"][0]),
                               trained)
    assert torch.isfinite(g).all() and g.abs().max() > 0  # gradients still flow


# --------------------------------------------------------------------------- X4


def _rule_args():
    w = torch.zeros(3, 4, dtype=torch.float64)
    return w, torch.ones(4, dtype=torch.float64), torch.ones(3, dtype=torch.float64)


@pytest.mark.parametrize("call, kind, words", [
    (lambda w, x, y: store_erase_delta(w.numpy(), x.numpy(), y.numpy()), TypeError,
     "w must be a real floating-point torch tensor, got ndarray"),
    (lambda w, x, y: fast_store_erase([[0.0] * 4] * 3, x, y), TypeError, "got list"),
    (lambda w, x, y: store_erase_delta(w.long(), x.long(), y.long()), TypeError, "got int64"),
    (lambda w, x, y: store_erase_delta(w.float(), x, y), TypeError, "share one dtype"),
    (lambda w, x, y: store_erase_delta(w, torch.ones(5, dtype=w.dtype), y), ValueError,
     r"got w \(3, 4\), x \(5,\)"),
    (lambda w, x, y: fast_store_erase(w, x, y[:2]), ValueError, r"y \(2,\)"),
    (lambda w, x, y: store_erase_delta(w, x[0], y), ValueError, r"x \(\)"),
    (lambda w, x, y: store_erase_delta(w.expand(2, 3, 4), x, y), ValueError, "batched"),
    (lambda w, x, y: store_erase_delta(w, x.expand(2, 4), y), ValueError, r"y \(3,\)"),
    (lambda w, x, y: store_erase_delta(w.expand(2, 3, 4), x.expand(5, 4), y.expand(5, 3)),
     ValueError, r"w \(2, 3, 4\)"),
    (lambda w, x, y: store_erase_delta(w, x, y, out=torch.empty(2, 2, dtype=w.dtype)),
     ValueError, r"out must be a torch.float64 tensor of shape \(3, 4\)"),
    (lambda w, x, y: store_erase_delta(w.requires_grad_(True), x, y, out=torch.empty_like(w)),
     ValueError, "out= records no gradients"),
])
def test_x4_the_public_store_erase_rule_checks_its_arguments(call, kind, words):
    """Wrong types, shapes, dtypes and out= under autograd failed inside torch with an
    AttributeError, IndexError or RuntimeError (or warned and resized ``out``)."""
    with pytest.raises(kind, match=words):
        call(*_rule_args())


def test_x4_the_checked_rule_still_computes_eq_4_and_its_gradient():
    w, x, y = _rule_args()
    w = (w + torch.arange(12, dtype=w.dtype).view(3, 4) / 10).requires_grad_(True)
    x = torch.tensor([1.0, -1.0, 1.0, 1.0], dtype=w.dtype)
    d = store_erase_delta(w, x, y)
    assert torch.allclose(d, torch.outer(y - w.detach() @ x, x) / 4)
    assert torch.allclose(fast_store_erase(w, x, y) @ x, y)
    (g,) = torch.autograd.grad(d.sum(), w)
    assert torch.allclose(g, -torch.outer(torch.ones(3, dtype=w.dtype), x) * x.sum() / 4)
    out = torch.empty(2, 3, 4, dtype=w.dtype)
    with torch.no_grad():
        b = store_erase_delta(w.expand(2, 3, 4), x.expand(2, 4), y.expand(2, 3), out=out)
    assert b.data_ptr() == out.data_ptr() and torch.allclose(b[1], d)


# --------------------------------------------------------------------------- X5


@pytest.mark.parametrize("call, kind, words", [
    (lambda: restack_nvm(3, 3, "pybulet"), ValueError, "sim must be 'none' or 'pybullet'"),
    (lambda: restack_nvm(3, 3, None), ValueError, "got None"),
    (lambda: compiled_restack(3, 3, "None"), ValueError, "got 'None'"),
    (lambda: ik_table("bogus", 3, 3), ValueError, "sim must be"),
    (lambda: restack_nvm(3, 3, "none", torch.float64), TypeError, "dtype must be 'float16'"),
    (lambda: restack_nvm(3, 3, "none", "foo"), TypeError, "got 'foo'"),
    (lambda: restack_nvm("3", 3, "none"), TypeError, "num_bases must be an integer"),
    (lambda: compiled_restack(3, 2.5, "none"), TypeError, "max_height must be an integer"),
    (lambda: restack_nvm(3, 3, "none", "float32", []), TypeError, "device must be"),
])
def test_x5_the_restacking_network_checks_its_world_arguments(call, kind, words):
    """A misspelt sim ran the placeholder poses of sim='none' (no error, other joint
    commands); a torch dtype, "3" bases or a list device failed inside (getattr, range,
    the cache's hash)."""
    with pytest.raises(kind, match=words):
        call()


def test_x5_good_world_arguments_still_build_the_cached_network():
    nvm = restack_nvm(3, 3, "none", "float64")
    assert nvm.dtype == torch.float64 and restack_nvm(3, 3, "none", "float64") is nvm
    assert compiled_restack(3, 3, "none") is nvm.compiled


# --------------------------------------------------------------------------- X6

# a real register recalled through a plastic table and a fixed one, the table's keys symbolic
REAL = """
.register a p q nil
.register b u v nil
.real x 3
.connection f a b default nil
.memory f p u
.memory f q v
.connection g b x plastic default [0.05, -0.1, 0.2]
.memory g u [0.3, -0.2, 0.7]
.memory g v [0.1, 0.5, -0.6]
.connection h b x default [0.0, 0.0, 0.0]
.memory h u [0.6, 0.1, -0.3]
main:
    put a p
    recall f
    recall g
    recall h | store g
    put a q
    recall f
    recall g
    halt
"""


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_x6_a_compiled_network_whose_weights_require_grad_builds_and_differentiates(dtype):
    """NVM(compiled) failed in the real-precision check ("Can't call numpy() on Tensor that
    requires grad") where the compiled weights of a connection into a real register, or
    of one the margins read, had requires_grad set: a network to differentiate directly."""
    from neurovm.asm import assemble
    from neurovm.nvm import NVM, compile_program
    from neurovm.nvm.capacity import recall_margins

    compiled = compile_program(assemble(REAL, "real.nasm"), seed=1)
    for name in ("f", "g", "h"):
        compiled.weights[name].requires_grad_(True)
    assert recall_margins(compiled, "f")[0] > 0.5
    nvm = NVM(compiled, dtype=dtype)
    run = nvm.run(outputs=("x",))
    assert run.outcome == ["halt"] and len(run.outputs["x"][0]) == 3
    loss = sum((v.double() ** 2).sum() for _, v in run.outputs["x"][0])
    grads = torch.autograd.grad(loss, [compiled.weights[n] for n in ("f", "g", "h")])
    assert all(torch.isfinite(g).all() for g in grads) and grads[2].abs().max() > 0


# --------------------------------------------------------------------------- X7


def _policy(K: int = 4, T: int = 3):
    means = torch.linspace(-0.3, 0.3, T * 6, dtype=torch.float64).view(T, 6).requires_grad_(True)
    noise = 0.02 * np.random.default_rng(0).standard_normal((K, T, 6))
    return means, noise, np.arange(K * T, dtype=np.float64).reshape(K, T) - 5.0


@pytest.mark.parametrize("change, words", [
    (lambda m, z, a: (m, z[:, :1], a), r"noise must be \[K, T, joints\]"),
    (lambda m, z, a: (m, z[0], a), r"got \(3, 6\)"),
    (lambda m, z, a: (m, z, a[0]), r"adv must be \[K, T\] = \(4, 3\)"),
    (lambda m, z, a: (m, z, a[:, :1]), r"got \(4, 1\)"),
    (lambda m, z, a: (m[0], z, a), "means must be a"),
])
def test_x7_the_policy_gradient_losses_refuse_shapes_that_broadcast(change, words):
    """One motion's noise for every motion, or one advantage per motion for all episodes,
    broadcast into a loss of another estimator, and training stepped along its gradient."""
    m, z, a = change(*_policy())
    with pytest.raises(ValueError, match=words):
        rl.surrogate_loss(m, z, a, 0.02, 0.1)
    theta = torch.zeros(np.shape(z), dtype=torch.float64)
    with pytest.raises(ValueError, match=words.replace("noise", "theta")):
        rl.clipped_surrogate_loss(m, theta, torch.zeros(theta.shape[:2], dtype=torch.float64),
                                  a, 0.02, 0.2, 0.1)


@pytest.mark.parametrize("epsilon", [0.0, -0.02, float("nan"), True])
def test_x7_epsilon_must_be_above_0(epsilon):
    m, z, a = _policy()
    with pytest.raises(ValueError, match="epsilon must be a finite number above 0"):
        rl.surrogate_loss(m, z, a, epsilon, 0.1)


def test_x7_good_shapes_give_eq_18_and_ppo_its_first_epoch_gradient():
    m, z, a = _policy()
    (g,) = torch.autograd.grad(rl.surrogate_loss(m, z, a, 0.02, 0.1), m)
    by_hand = -0.1 * (torch.from_numpy(a)[..., None] * torch.from_numpy(z) / 0.02**2).sum(0)
    assert torch.allclose(g, by_hand)
    theta = m.detach().unsqueeze(0) + torch.from_numpy(z)
    old = rl.gaussian_log_prob(theta, m.detach().unsqueeze(0), 0.02)
    with pytest.raises(ValueError, match=r"log_prob_old must be \[K, T\]"):
        rl.clipped_surrogate_loss(m, theta, old[0], a, 0.02, 0.2, 0.1)
    loss, ratio = rl.clipped_surrogate_loss(m, theta, old, a, np.float32(0.02), 0.2, 0.1)
    assert torch.allclose(torch.autograd.grad(loss, m)[0], by_hand, rtol=1e-5)
    assert torch.allclose(ratio, torch.ones_like(ratio), rtol=1e-4)


# --------------------------------------------------------------------------- X8


@pytest.mark.parametrize("call, words", [
    (lambda: rl.rewards(np.ones(3), np.ones(1)), r"penalties must be \[K, T\]"),
    (lambda: rl.advantages(np.ones((4, 3)), np.ones(3)), r"distance must be \[K\] = \(4,\)"),
    (lambda: rl.advantages(np.ones((4, 3)), np.ones(2), 0.5), r"got \(2,\)"),
    (lambda: rl.advantages(np.ones((4, 3)), 1.0), r"got \(\)"),
    (lambda: rl.advantages(np.ones((4, 0)), np.ones(4)), "T >= 1"),
    (lambda: rl.rewards_to_go(np.ones((4, 3)), 2.0), r"discount must be a number in \[0, 1\]"),
    (lambda: rl.rewards_to_go(np.ones((4, 3)), float("nan")), "discount must be"),
    (lambda: rl.advantages(np.ones((4, 3)), np.ones(4), -0.5), "discount must be"),
    (lambda: rl.rewards_to_go(np.ones(3)), r"rewards must be \[K, T\]"),
])
def test_x8_the_reward_pieces_check_episode_shapes_and_discount(call, words):
    """1-D penalties failed as "too many indices", a distance per motion as numpy's
    broadcast error, one of another length or a scalar broadcast over the episodes, and a
    discount of 2 grew the rewards-to-go without a word."""
    with pytest.raises(ValueError, match=words):
        call()


def test_x8_good_episodes_still_give_eq_14_to_17():
    pen = np.array([[0.1, 0.2], [0.3, 0.0]])
    R = rl.rewards_to_go(rl.rewards(pen, np.array([1.0, 0.5])))
    np.testing.assert_allclose(R, [[-1.3, -1.2], [-0.8, -0.5]])
    np.testing.assert_allclose(rl.advantages(pen, np.array([1.0, 0.5])), R - R.mean(0))


# --------------------------------------------------------------------------- X9


def test_x9_gradient_step_takes_one_scalar_loss_per_problem():
    """A float term failed as "'float' object has no attribute 'requires_grad'", a vector
    one in backward ("grad can be implicitly created only for scalar outputs")."""
    from neurovm.experiments import tuning

    w = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.SGD([w], lr=0.5)
    for terms in ([1.0, (w * 3).sum()], [w * 2, (w * 3).sum()], (w * 2).sum()):
        with pytest.raises(TypeError, match="terms must be a list of 0-dim loss tensors"):
            tuning.gradient_step(opt, {"ik": w}, terms)
    assert torch.equal(w, torch.zeros(3, dtype=torch.float64))  # no step was taken
    row = tuning.gradient_step(opt, {"ik": w}, [(w - 1).pow(2).sum(), None, (w + 1).sum()])
    assert row["grad_norm_ik"] == pytest.approx(float(torch.ones(3).norm() * 1))
    assert torch.allclose(w.detach(), torch.full((3,), 0.5, dtype=torch.float64))


@pytest.mark.parametrize("call, words", [
    (lambda: rl.split_half_cosine(torch.ones(3), torch.ones(4)), "one size, got 3 and 4"),
    (lambda: rl.sample_noise(np.random.default_rng(0), 2, 3, -0.1), "epsilon must be"),
    (lambda: rl.antithetic_noise(np.random.default_rng(0), 2, 3, 0.0), "epsilon must be"),
])
def test_x9_the_diagnostics_and_the_noise_check_their_arguments(call, words):
    """Gradients of two sizes were torch's "inconsistent tensor size"; a negative epsilon
    drew mirrored noise without a word."""
    with pytest.raises(ValueError, match=words):
        call()
