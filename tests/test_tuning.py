"""Issue 13: PPO's clipped surrogate, the practical options, the gradient diagnostics and the
held-out statistics, each against a hand computation; tiny end-to-end PPO runs with a real
kill and resume; the comparison table; ``explain`` on the symbolic connections."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from clihelp import metric_numbers as _numbers
from clihelp import run_main as _neurovm
from neurovm.experiments import rl, tuning
from neurovm.experiments.stats import mean_ci, t_quantile_975

# --------------------------------------------------------------------------- PPO by hand


def test_penalty_discount_by_hand() -> None:
    """gamma = 0.5, two episodes, three motions: R_t = -sum_k 0.5^(k-t) rho_k - d_sym.

    episode 0: rho = (0.1, 0.2, 0.4), d = 1: R_2 = -0.4 - 1 = -1.4,
               R_1 = -0.2 - 0.5 * 0.4 - 1 = -1.4, R_0 = -0.1 - 0.5 * 0.2 - 0.25 * 0.4 - 1 = -1.3
    episode 1: rho = (0, 0.4, 0), d = 0: R = (-0.2, -0.4, 0)
    baseline: (-0.75, -0.9, -0.7); advantages (-0.55, -0.5, -0.7) and (+0.55, +0.5, +0.7)
    """
    penalties = np.array([[0.1, 0.2, 0.4], [0.0, 0.4, 0.0]])
    distance = np.array([1.0, 0.0])
    np.testing.assert_allclose(rl.rewards_to_go(-penalties, 0.5),
                               [[-0.3, -0.4, -0.4], [-0.2, -0.4, 0.0]])
    np.testing.assert_allclose(rl.advantages(penalties, distance, 0.5),
                               [[-0.55, -0.5, -0.7], [0.55, 0.5, 0.7]])
    # gamma = 1 is the paper's eq. 16 exactly (the same code path as the default)
    np.testing.assert_array_equal(rl.advantages(penalties, distance, 1.0),
                                  rl.advantages(penalties, distance))
    # and the loop agrees with the cumulative sum when gamma is just below 1
    np.testing.assert_allclose(rl.rewards_to_go(-penalties, 1 - 1e-12),
                               rl.rewards_to_go(-penalties), atol=1e-9)


def test_clipped_surrogate_and_its_gradient_by_hand() -> None:
    """Three motions, one episode, one joint, eps = 0.5, clip 0.2:

    t0: A = +1, r = exp(0.03 / 0.5) = 1.0618 inside [0.8, 1.2]: r A, gradient r A (theta - v) / eps^2
    t1: A = -2, r = exp(-0.4 / 0.5) = 0.4493 < 0.8: min picks clip(r) A = -1.6, no gradient
    t2: A = -1, r = exp(0.21 / 0.5) = 1.5220 > 1.2: min picks r A (the worse), gradient flows
    """
    eps, clip = 0.5, 0.2
    v_old = torch.tensor([[0.0], [0.0], [0.0]], dtype=torch.float64)
    theta = torch.tensor([[[0.2], [-0.3], [0.5]]], dtype=torch.float64)  # [K=1, T=3, 1]
    v = torch.tensor([[0.1], [0.4], [0.3]], dtype=torch.float64, requires_grad=True)
    adv = np.array([[1.0, -2.0, -1.0]])
    logp_old = rl.gaussian_log_prob(theta, v_old.unsqueeze(0), eps)
    loss, ratio = rl.clipped_surrogate_loss(v, theta, logp_old, adv, eps, clip, scale=1.0)
    r = [math.exp(-((0.2 - 0.1) ** 2 - 0.2**2) / (2 * eps**2)),
         math.exp(-((-0.3 - 0.4) ** 2 - 0.3**2) / (2 * eps**2)),
         math.exp(-((0.5 - 0.3) ** 2 - 0.5**2) / (2 * eps**2))]
    np.testing.assert_allclose(r, [1.0618365, 0.4493290, 1.5219616], rtol=1e-6)
    np.testing.assert_allclose(ratio[0].numpy(), r, rtol=1e-12)
    want_loss = -(r[0] * 1.0 + 0.8 * -2.0 + r[2] * -1.0)
    assert loss.item() == pytest.approx(want_loss, rel=1e-12)
    (g,) = torch.autograd.grad(loss, v)
    want_g = [-(r[0] * 1.0 * (0.2 - 0.1) / eps**2), 0.0, -(r[2] * -1.0 * (0.5 - 0.3) / eps**2)]
    np.testing.assert_allclose(g[:, 0].numpy(), want_g, rtol=1e-12, atol=1e-15)
    st = rl.ppo_statistics(ratio, clip)
    assert st["clip_fraction"] == pytest.approx(2 / 3)
    assert st["approx_kl"] == pytest.approx(np.mean([(x - 1) - math.log(x) for x in r]))


def test_ppo_first_epoch_gradient_is_vpgs() -> None:
    """At v == v_old (r = 1) the clipped surrogate's gradient is eq. 18's."""
    rng = np.random.default_rng(5)
    T, K, eps = 4, 3, 0.0174
    w = torch.as_tensor(rng.standard_normal((T, 6)), dtype=torch.float64).requires_grad_(True)
    noise = rl.sample_noise(rng, K, T, eps)
    adv = rl.advantages(rng.random((K, T)), rng.integers(0, 3, K).astype(float))
    theta = w.detach().unsqueeze(0) + torch.as_tensor(noise)
    logp_old = rl.gaussian_log_prob(theta, w.detach().unsqueeze(0), eps)
    (g_ppo,) = torch.autograd.grad(
        rl.clipped_surrogate_loss(w, theta, logp_old, adv, eps, 0.2, 0.1)[0], w)
    (g_vpg,) = torch.autograd.grad(rl.surrogate_loss(w, noise, adv, eps, 0.1), w)
    np.testing.assert_allclose(g_ppo.numpy(), g_vpg.numpy(), rtol=1e-10)


def test_ppo_update_takes_epochs_steps_and_drops_changed_motion_sequences() -> None:
    """A fake NVM (means = w) and a re-run that changes problem 1's ticks after epoch 0."""
    from neurovm.episode import Commands
    from neurovm.experiments.ppo import ppo_update

    rng = np.random.default_rng(1)
    w = torch.zeros(2, 6, dtype=torch.float64, requires_grad=True)
    params = {"ik": w}
    opt = torch.optim.SGD([w], lr=1e-4)

    def commands(ticks=((3, 9), (4, 8))):
        return [Commands(np.zeros((2, 6)), t, ("a", "b"), w * 1.0) for t in ticks]

    noise = [rl.sample_noise(rng, 2, 2, 0.1) for _ in range(2)]
    adv = [np.array([[1.0, -1.0], [-1.0, 1.0]])] * 2
    calls = []

    def rerun():
        calls.append(1)
        return commands(((3, 9), (4, 7)))  # problem 1 now moves at another tick

    row = ppo_update(opt, params, commands(), noise, adv, epsilon=0.1, clip=0.2, epochs=3,
                     scale=0.25, rerun=rerun)
    assert len(calls) == 2  # epoch 0 reuses the collection's means
    assert row["ppo_dropped"] == 2.0  # problem 1 sat out epochs 1 and 2
    assert math.isfinite(row["grad_cosine_ik"]) and row["grad_norm_ik"] > 0
    assert 0.0 <= row["ppo_clip_fraction"] <= 1.0 and row["ppo_approx_kl"] >= 0.0


# --------------------------------------------------------------------------- options


def test_advantage_normalisation_and_antithetic_noise() -> None:
    adv = [np.array([[1.0, 3.0]]), np.array([[5.0], [7.0]])]
    out = rl.normalise_advantages(adv)
    flat = np.array([1.0, 3.0, 5.0, 7.0])
    np.testing.assert_allclose(out[0], (adv[0] - 4.0) / (flat.std() + 1e-8))
    np.testing.assert_allclose(out[1], (adv[1] - 4.0) / (flat.std() + 1e-8))
    z = rl.antithetic_noise(np.random.default_rng(0), 5, 3, 0.1)
    assert z.shape == (5, 3, 6)
    np.testing.assert_array_equal(z[1], -z[0])
    np.testing.assert_array_equal(z[3], -z[2])
    assert not np.array_equal(z[4], -z[3])
    # the default is the paper's independent noise, draw for draw
    from neurovm.experiments.train_config import TrainConfig

    a = tuning.exploration_noise(TrainConfig(), np.random.default_rng(3), 4, 2)
    np.testing.assert_array_equal(a, rl.sample_noise(np.random.default_rng(3), 4, 2, 0.0174))


def test_per_connection_learning_rates() -> None:
    from neurovm.errors import NeurovmError
    from neurovm.experiments.train_config import TrainConfig

    params = {"next": torch.zeros(16, 16), "ik": torch.zeros(6, 64)}
    assert tuning.param_groups(TrainConfig(), params) == list(params.values())  # the paper's
    groups = tuning.param_groups(TrainConfig(lr_per_connection="ik=0.0001"), params)
    assert [g["lr"] for g in groups] == [0.0005, 0.0001]
    groups = tuning.param_groups(TrainConfig(lr_scale="fan-in", lr=0.0064), params)
    assert [g["lr"] for g in groups] == [0.0064 / 16, 0.0064 / 64]
    for bad in ("ik=x", "ik=-1", "nope=0.1", "=0.1", "ik=0.1,ik=0.2"):
        with pytest.raises(NeurovmError, match="lr-per-connection"):
            TrainConfig(lr_per_connection=bad)


@pytest.mark.parametrize("scale", ["none", "fan-in"])
def test_trainable_in_one_order_and_an_old_order_adam_state_reordered(scale) -> None:
    """fuzz22 B4: ``--trainable ik,next`` and ``next,ik`` are one configuration (kept in the
    machine's order), and an Adam state saved in a typed order is moved to that order: the
    same moments per connection, and the next step moves each tensor alike."""
    from neurovm.experiments.checkpoint_adam import reorder_adam
    from neurovm.experiments.train_config import TrainConfig

    cfg = TrainConfig(trainable=("ik", "next"), lr_scale=scale)
    assert cfg.trainable == ("next", "ik")
    assert TrainConfig.from_dict(cfg.as_dict()).difference(TrainConfig()) == (
        "trainable", list(TrainConfig().trainable), ["next", "ik"])
    gen = torch.Generator().manual_seed(3)
    start = {"next": torch.randn(16, 16, generator=gen), "ik": torch.randn(6, 64, generator=gen)}
    grads = [{c: torch.randn(w.shape, generator=gen) for c, w in start.items()} for _ in range(3)]

    def adam(order):
        params = {c: start[c].clone().requires_grad_(True) for c in order}
        return params, torch.optim.Adam(tuning.param_groups(cfg, params), lr=cfg.lr)

    def step(params, opt, g):
        for c, w in params.items():
            w.grad = g[c].clone()
        opt.step()

    typed, opt_typed = adam(("ik", "next"))  # an older version's order
    for g in grads[:2]:
        step(typed, opt_typed, g)
    kept, opt_kept = adam(cfg.trainable)
    with torch.no_grad():
        for c in kept:
            kept[c].copy_(typed[c])
    saved = copy.deepcopy(opt_typed.state_dict())  # (as torch.load gives it: no shared tensors)
    opt_kept.load_state_dict(reorder_adam(saved, ("ik", "next"), cfg.trainable))
    for c in cfg.trainable:
        assert torch.equal(opt_kept.state[kept[c]]["exp_avg"], opt_typed.state[typed[c]]["exp_avg"])
        assert opt_kept.param_groups[0 if scale == "none" else cfg.trainable.index(c)]["lr"] == (
            cfg.lr / (start[c].shape[-1] if scale == "fan-in" else 1))
    step(typed, opt_typed, grads[2])
    step(kept, opt_kept, grads[2])
    assert all(torch.equal(kept[c], typed[c]) for c in cfg.trainable)


# --------------------------------------------------------------------------- diagnostics


def test_split_half_cosine_of_known_vectors() -> None:
    a = torch.tensor([1.0, 0.0, 1.0])
    assert rl.split_half_cosine(a, torch.tensor([1.0, 0.0, 1.0])) == pytest.approx(1.0)
    assert rl.split_half_cosine(a, torch.tensor([0.0, 5.0, 0.0])) == pytest.approx(0.0)
    assert rl.split_half_cosine(a, torch.tensor([1.0, 1.0, 0.0])) == pytest.approx(0.5)
    assert rl.split_half_cosine(a, -2 * a) == pytest.approx(-1.0)
    assert math.isnan(rl.split_half_cosine(a, torch.zeros(3)))


def test_gradient_step_columns_on_a_hand_built_case() -> None:
    """Loss terms linear in the weights, so the halves' gradients are known vectors:
    problems 0, 2 (half A) give u0 + u2 for ``a`` and p0 + p2 for ``b``; problem 1 gives u1
    for ``a`` and nothing for ``b`` (its cosine is NaN: nothing to compare)."""
    a = torch.zeros(2, dtype=torch.float64, requires_grad=True)
    b = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    u0, u1, u2 = (torch.tensor(x, dtype=torch.float64) for x in ([1.0, 2.0], [3.0, -1.0],
                                                                  [0.0, 1.0]))
    p0, p2 = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64), torch.tensor(
        [0.0, 2.0, 0.0], dtype=torch.float64)
    terms = [u0 @ a + p0 @ b, u1 @ a, None, u2 @ a + p2 @ b]  # a None: no motions
    # (the None sits at index 2: half A is indices 0 and 2, so A = {0}, B = {1, 3})
    opt = torch.optim.SGD([a, b], lr=1.0)
    before = {"a": a.detach().clone(), "b": b.detach().clone()}
    row = tuning.gradient_step(opt, {"a": a, "b": b}, terms)
    ga, gb = u0, u1 + u2  # half A (term 0), half B (terms 1 and 3)
    want = float(ga @ gb) / float(ga.norm() * gb.norm())
    assert row["grad_cosine_a"] == pytest.approx(want)
    assert row["grad_cosine_b"] == pytest.approx(0.0)  # p0 . p2 = 0
    assert row["grad_norm_a"] == pytest.approx(float((u0 + u1 + u2).norm()))
    assert row["grad_norm_b"] == pytest.approx(float((p0 + p2).norm()))
    np.testing.assert_allclose(a.detach().numpy(), -(u0 + u1 + u2).numpy())  # SGD, lr 1
    up = tuning.update_sizes(before, {"a": a, "b": b})
    assert up["update_max_a"] == pytest.approx(4.0)  # |-(1 + 3 + 0)|
    assert up["update_rms_b"] == pytest.approx(math.sqrt((1 + 4 + 0) / 3))
    one = tuning.gradient_step(opt, {"a": a, "b": b}, [u0 @ a])
    assert math.isnan(one["grad_cosine_a"])  # one problem: no halves


# --------------------------------------------------------------------------- statistics


def test_t_quantiles_and_mean_ci() -> None:
    assert t_quantile_975(1) == 12.706 and t_quantile_975(30) == 2.042
    assert t_quantile_975(31) == pytest.approx(2.0395, abs=2e-4)
    assert t_quantile_975(63) == pytest.approx(1.9983, abs=2e-4)
    assert t_quantile_975(1000) == pytest.approx(1.9623, abs=2e-4)
    s = mean_ci([1.0, 2.0, 6.0])
    se = np.std([1.0, 2.0, 6.0], ddof=1) / math.sqrt(3)
    assert s["mean"] == pytest.approx(3.0) and s["se"] == pytest.approx(se)
    assert s["ci_low"] == pytest.approx(3.0 - 4.303 * se)
    assert mean_ci([2.0])["ci_low"] is None


# --------------------------------------------------------------------------- end to end

PPO = ["--algo", "ppo", "--ppo-epochs", "2", "--problems", "2", "--episodes", "3", "--blocks",
       "3", "--bases", "3", "--seed", "3", "--workers", "1", "--heldout-problems", "3",
       "--heldout-noisy", "2"]


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    from neurovm.experiments.train import read_metrics

    out = tmp_path_factory.mktemp("ppo")
    _neurovm("train", "--iterations", "3", *PPO, "--heldout-every", "2", "--out", str(out))
    return out, read_metrics(out / "metrics.csv")


def test_ppo_run_writes_diagnostics_and_a_heldout_summary(ppo_run) -> None:
    from neurovm.blocks.machine import TRAINABLE
    from neurovm.experiments.train import metric_columns

    out, rows = ppo_run
    header = (out / "metrics.csv").read_text().splitlines()[0].split(",")
    assert header == metric_columns(TRAINABLE, "ppo")
    for c in TRAINABLE:
        for d in ("grad_cosine", "grad_norm", "update_max", "update_rms"):
            assert f"{d}_{c}" in header
    for r in rows:
        assert all(-1 <= r[f"grad_cosine_{c}"] <= 1 for c in TRAINABLE
                   if not math.isnan(r[f"grad_cosine_{c}"]))
        assert r["ppo_approx_kl"] >= 0 and 0 <= r["ppo_clip_fraction"] <= 1
    # the update sizes add up to the change since W(0) (first iteration: they are the same)
    assert rows[0]["update_max_ik"] == pytest.approx(rows[0]["max_change_ik"])
    s = json.loads((out / "summary.json").read_text())
    assert s["algo"] == "ppo" and s["iterations"] == 3 and s["episodes"] == 3 * 2 * 3
    assert s["wall_seconds"] >= s["training_seconds"] > 0
    # --heldout-every 2: a check after iteration 2 (the one after 3 is the summary's)
    assert sorted(p.name for p in (out / "heldout").iterdir()) == ["iteration-2.json"]
    mid = json.loads((out / "heldout" / "iteration-2.json").read_text())
    assert mid["iteration"] == 2 and mid["paired"]["reward"]["difference"]["n"] == 3


def test_heldout_statistics_recomputed_from_the_episodes(ppo_run) -> None:
    """The paired differences and CIs, redone here from the saved per-episode numbers."""
    out, _ = ppo_run
    h = json.loads((out / "summary.json").read_text())["heldout"]
    assert h["problems"] == 3 and h["noisy_episodes"] == 2
    ep = {w: {k: np.array(v) for k, v in h["episodes"][w].items()} for w in ("compiled", "tuned")}
    assert ep["compiled"]["symbolic_distance"].shape == (3, 3)  # [P, 1 + K]

    def figure(w, name):
        d, m = ep[w]["symbolic_distance"], ep[w]["movement_penalty"]
        x = {"reward": -(d + m), "symbolic_distance": d, "movement_penalty": m}[
            name.replace("_noiseless", "")]
        return x[:, 0] if name.endswith("_noiseless") else x[:, 1:].mean(1)

    for name in ("reward", "symbolic_distance", "movement_penalty", "reward_noiseless",
                 "symbolic_distance_noiseless", "movement_penalty_noiseless"):
        diff = figure("tuned", name) - figure("compiled", name)
        got = h["paired"][name]
        assert got["compiled"] == pytest.approx(figure("compiled", name).mean())
        assert got["difference"]["mean"] == pytest.approx(diff.mean())
        half = 4.303 * diff.std(ddof=1) / math.sqrt(3)  # t(0.975, 2 df)
        assert got["difference"]["ci_low"] == pytest.approx(diff.mean() - half)
        assert got["difference"]["ci_high"] == pytest.approx(diff.mean() + half)
    # the same check as `neurovm evaluate --noisy`: the held-out path is the evaluate one
    import torch as _t

    from neurovm.experiments.evaluate import evaluate_weights, evaluation_problems
    from neurovm.experiments.heldout import HELDOUT_SEED

    ckpt = _t.load(out / "checkpoint.pt", weights_only=True)
    probs = evaluation_problems(3, (3,), 3, HELDOUT_SEED)
    res = evaluate_weights(ckpt["weights"], probs, HELDOUT_SEED, 2, 0.0174, "float32", workers=1)
    assert res["episodes"] == h["episodes"]["tuned"]


def test_heldout_checks_of_a_run_share_w0s_episodes_which_are_the_fresh_ones(ppo_run) -> None:
    """The --heldout-every check and the summary's meet W(0) once in the run; its episodes
    there are the ones a fresh evaluation of the checkpoint's initial weights gives."""
    from neurovm.experiments.evaluate import evaluate_weights, evaluation_problems
    from neurovm.experiments.heldout import HELDOUT_SEED

    out, _ = ppo_run
    mid = json.loads((out / "heldout" / "iteration-2.json").read_text())["episodes"]
    end = json.loads((out / "summary.json").read_text())["heldout"]["episodes"]
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    probs = evaluation_problems(3, (3,), 3, HELDOUT_SEED)
    fresh = evaluate_weights(ckpt["initial"], probs, HELDOUT_SEED, 2, 0.0174, "float32", workers=1)
    assert mid["compiled"] == end["compiled"] == fresh["episodes"]
    assert mid["tuned"] != end["tuned"]  # the tuned weights moved between the two checks


def test_heldout_memo_runs_a_weight_set_once_per_setting(monkeypatch) -> None:
    """heldout_check with a memo evaluates each (setting, weights) once: W(0) again is not
    run, one changed bit or another check setting is; the episodes handed out are copies."""
    from dataclasses import replace

    import neurovm.experiments.evaluate as ev
    from neurovm.experiments.heldout import heldout_check
    from neurovm.experiments.train_config import TrainConfig

    calls = []

    def fake(weights, probs, seed, noisy, *a, **k):
        calls.append(float(weights["w"].sum()))
        row = [float(weights["w"].sum())] * (1 + noisy)
        return {"episodes": {"symbolic_distance": [row] * len(probs),
                             "movement_penalty": [row] * len(probs)}}

    monkeypatch.setattr(ev, "evaluate_weights", fake)
    cfg = TrainConfig(heldout_problems=2, heldout_noisy=1)
    w0, memo = {"w": torch.zeros(3)}, {}
    first = heldout_check(cfg, w0, {"w": torch.ones(3)}, 1, memo)
    heldout_check(cfg, w0, {"w": torch.full((3,), 2.0)}, 2, memo)
    assert calls == [0.0, 3.0, 6.0]  # W(0) once, each tuned set once
    first["episodes"]["compiled"]["symbolic_distance"][0][0] = 99.0  # a copy, not the memo's
    again = heldout_check(cfg, w0, w0, 3, memo)
    assert calls == [0.0, 3.0, 6.0] and again["episodes"]["compiled"]["symbolic_distance"][0][0] == 0
    bit = w0["w"].clone()
    bit.view(torch.int32)[0] = 1  # the smallest float32 above 0: one bit
    heldout_check(cfg, {"w": bit}, w0, 4, memo)  # the bit runs; W(0) as tuned does not
    assert calls[3:] == [float(bit.sum())]
    heldout_check(replace(cfg, heldout_noisy=2), w0, {"w": torch.ones(3)}, 5, memo)
    assert calls[4:] == [0.0, 3.0]  # another setting: both again
    heldout_check(cfg, w0, {"w": torch.ones(3)}, 6)  # no memo: both again
    assert calls[6:] == [0.0, 3.0]


def test_repeats_run_each_seed_and_meet_w0_once(tmp_path, monkeypatch) -> None:
    """train --repeats 2: two runs of seeds s and s + 1, each with its held-out check, the
    table and Figure 14; W(0)'s held-out episodes are run once for both, and equal."""
    import neurovm.experiments.evaluate as ev

    real, calls = ev.evaluate_weights, []
    monkeypatch.setattr(ev, "evaluate_weights",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    out = tmp_path / "rep"
    _neurovm("train", "--iterations", "1", "--problems", "1", "--episodes", "3", "--blocks",
             "3", "--bases", "3", "--seed", "5", "--workers", "1", "--heldout-problems", "2",
             "--heldout-noisy", "1", "--repeats", "2", "--out", str(out))
    runs = [json.loads((out / f"repeat-{r}" / "summary.json").read_text()) for r in (0, 1)]
    assert [r["seed"] for r in runs] == [5, 6]
    assert len(calls) == 3  # W(0) once, each run's tuned weights once
    assert runs[0]["heldout"]["episodes"]["compiled"] == runs[1]["heldout"]["episodes"]["compiled"]
    table = json.loads((out / "summary.json").read_text())
    assert [len(c["runs"]) for c in table["configurations"]] == [2]
    assert "| rep (vpg) |" in (out / "table.md").read_text()
    assert (out / "figures").is_dir() and any((out / "figures").iterdir())
    # check15 K5: a repeat's unwritable figures/ is found before any repeat trains on
    import os
    from pathlib import Path

    from clihelp import invoke

    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **k: False if (
        Path(p).name == "figures" and Path(p).parent.name == "repeat-1" and mode & os.W_OK)
        else real(p, mode, **k))
    before = (out / "repeat-0" / "checkpoint.pt").read_bytes()
    code, _, err = invoke("train", "--iterations", "2", "--problems", "1", "--episodes", "3",
                          "--blocks", "3", "--bases", "3", "--seed", "5", "--workers", "1",
                          "--heldout-problems", "2", "--heldout-noisy", "1", "--repeats", "2",
                          "--out", str(out), "--resume")
    assert code == 2 and "repeat-1/figures: the folder is not writable" in err, err
    assert (out / "repeat-0" / "checkpoint.pt").read_bytes() == before


def test_ppo_kill_and_resume_is_exact(ppo_run, tmp_path) -> None:
    """Kill a PPO run (SIGKILL) after its first iteration, resume: the same numbers."""
    import os

    from neurovm.experiments.train import read_metrics

    out_straight, rows = ppo_run
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-m", "neurovm.cli", "train", "--iterations", "3", *PPO,
                             "--out", str(out)], env=env, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and proc.poll() is None:
            if len(read_metrics(out / "metrics.csv")) >= 1:
                break
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait()
    assert 1 <= len(read_metrics(out / "metrics.csv")) < 3, "the run was not killed mid-way"
    _neurovm("train", "--iterations", "3", *PPO, "--out", str(out), "--resume")
    assert _numbers(read_metrics(out / "metrics.csv")) == _numbers(rows)
    a = torch.load(out / "checkpoint.pt", weights_only=True)
    b = torch.load(out_straight / "checkpoint.pt", weights_only=True)
    for c, w in b["weights"].items():
        assert torch.equal(a["weights"][c], w), c
    sa = json.loads((out / "summary.json").read_text())["heldout"]
    sb = json.loads((out_straight / "summary.json").read_text())["heldout"]
    assert sa["paired"] == sb["paired"] and sa["episodes"] == sb["episodes"]


def test_tune_table_from_run_folders(ppo_run, tmp_path, capsys) -> None:
    out, _ = ppo_run
    capsys.readouterr()
    _neurovm("tune-table", str(out), "--out", str(tmp_path), "--json")
    table = json.loads(capsys.readouterr().out)
    (cfg,) = table["configurations"]
    assert cfg["algo"] == "ppo" and len(cfg["runs"]) == 1
    run = cfg["runs"][0]
    h = json.loads((out / "summary.json").read_text())["heldout"]["paired"]
    assert run["reward"]["mean"] == h["reward"]["difference"]["mean"]
    assert run["targets"]["reward"] == (h["reward"]["difference"]["ci_low"] > 0)
    md = (tmp_path / "tune_table.md").read_text()
    assert f"| {out.name} (ppo) |" in md and "reward CI > 0" in md
    episodes = 3 * 2 * 3  # the physics budget: iterations x problems x episodes (PPO's flags)
    assert run["episodes"] == episodes and f"| {episodes:,} |" in md
    assert (tmp_path / f"fig14_{out.name}.png").stat().st_size > 1000  # Figure 14 of its runs
    # the same from a folder of repeats, one of them unfinished (no summary: left out)
    from neurovm.experiments.train_records import read_metrics
    from neurovm.experiments.tune_table import run_metrics

    reps = tmp_path / "reps"
    for r in (1, 3):
        (reps / f"repeat-{r}").mkdir(parents=True)
        for f in ("metrics.csv", "summary.json"):
            (reps / f"repeat-{r}" / f).write_bytes((out / f).read_bytes())
    (reps / "repeat-3" / "summary.json").unlink()
    (got,) = run_metrics(reps)
    assert _numbers(got) == _numbers(read_metrics(out / "metrics.csv"))
    with pytest.raises(SystemExit) as e:
        _neurovm("tune-table", str(tmp_path / "nothing"))
    assert e.value.code == 2


def test_tune_table_counts_an_undecided_target_as_undecided() -> None:
    """valid13 F5: with one held-out problem there is no interval, so a target is neither met
    nor missed: the run's all_targets is None (not False), and the counts say how many runs
    decided it ("0/1 (1 undecided)" was "0/1", read as missed)."""
    from neurovm.experiments.tune_table import markdown_table, run_row, targets_met

    def st(mean, lo, hi, compiled=0.2, tuned=0.1):
        return {"compiled": compiled, "tuned": tuned, "relative_change": tuned / compiled - 1,
                "difference": {"mean": mean, "ci_low": lo, "ci_high": hi}}

    names = ("reward", "symbolic_distance", "symbolic_distance_noiseless",
             "movement_penalty", "movement_penalty_noiseless")
    decided = {n: st(0.1 if n == "reward" else -0.1, 0.05 if n == "reward" else -0.2, 0.2)
               for n in names}
    undecided = {n: st(0.0, None, None) for n in names}
    assert targets_met(decided) == {"reward": True, "distance_halved": True,
                                    "noiseless_distance": True, "noiseless_penalty": True}
    assert set(targets_met(undecided).values()) == {None, True}  # the halving needs no CI
    summary = {"seed": 0, "algo": "vpg", "iterations": 1, "episodes": 3, "wall_seconds": 60.0}
    rows = [run_row({**summary, "heldout": {"problems": p, "noisy_episodes": 1, "paired": pd}})
            for p, pd in ((2, decided), (1, undecided))]
    assert rows[0]["all_targets"] is True and rows[1]["all_targets"] is None
    entry = {"label": "cfg", "algo": "vpg", "runs": rows,
             "targets_met": {"reward": 1, "distance_halved": 2, "noiseless_distance": 1,
                             "noiseless_penalty": 1, "all": 1},
             "targets_decided": {"reward": 1, "distance_halved": 2, "noiseless_distance": 1,
                                 "noiseless_penalty": 1, "all": 1}}
    last = markdown_table({"configurations": [entry]}).strip().splitlines()[-1]
    assert last == ("| cfg (vpg) | 2 | 1/1 (1 undecided) | 2/2 | 1/1 (1 undecided) | "
                    "1/1 (1 undecided) | 1/1 (1 undecided) |")


# --------------------------------------------------------------------------- explain


@pytest.mark.sim
def test_explain_reads_association_changes_of_above(tmp_path) -> None:
    """A hand-made change: above[l0_0] pulled 0.3 of the way towards l0_2's pattern."""
    from neurovm.episode import compiled_restack
    from neurovm.experiments.explain import explain_checkpoint

    c = compiled_restack(3, 3, "pybullet")
    w0 = c.weights["above"]
    key = torch.as_tensor(c.encode_value("loc", "l0_0"), dtype=torch.float64)
    towards = torch.as_tensor(c.encode_value("loc", "l0_2"), dtype=torch.float64)
    w1 = w0 + 0.3 * torch.outer(towards, key) / key.numel()
    # a complete checkpoint (explain checks it against the machine) holding that change
    from neurovm.experiments.checkpoint import new_state, save_checkpoint
    from neurovm.experiments.train import TrainConfig, network

    cfg = TrainConfig(iterations=1, problems=1, episodes=3, blocks=(3,), bases=3,
                      trainable=("above",))
    state = new_state(cfg, network(3, "float32"))
    state.params["above"].grad = torch.zeros_like(state.params["above"])
    state.optimizer.step()  # an iteration's Adam step (a zero gradient: nothing moves)
    state.iteration = 1
    with torch.no_grad():
        state.params["above"].copy_(w1.float())
    save_checkpoint(tmp_path / "ck.pt", state)
    a = explain_checkpoint(tmp_path / "ck.pt", top=3)["connections"]["above"]["associations"]
    top = a["largest_association_changes"][0]
    assert top["key"] == "l0_0" and top["compiled"] == "l0_1" == top["tuned"]
    assert top["associations"][0]["symbol"] == "l0_2"
    assert top["associations"][0]["direction"] == "towards"
    assert top["associations"][0]["association_change"] == pytest.approx(0.3, abs=1e-6)
    # sigma(1 * l0_1 + 0.3 * l0_2) still names l0_1, with a smaller margin
    assert top["margin_tuned"] < top["margin_compiled"] == pytest.approx(1.0)
    assert a["keys_recalling_differently"] == []
    assert a["in_key_span"] == pytest.approx(1.0)


# --------------------------------------------------------------------------- --freeze-keys

def test_freeze_keys_projection_on_a_hand_built_case() -> None:
    """Q = I - X^T (X X^T)^-1 X keeps the frozen keys' recall and no other (by hand)."""
    from neurovm.experiments.checkpoint import TrainState

    x = torch.tensor([[1.0, 1.0, 1.0, 1.0], [1.0, -1.0, 1.0, -1.0], [1.0, 1.0, -1.0, -1.0]])
    frozen = x[:1].double()
    q = torch.eye(4, dtype=torch.float64) - frozen.T @ frozen / 4  # orthogonal codes: X X^T = 4
    w0 = torch.zeros(2, 4)
    w = torch.tensor([[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 8.0]], requires_grad=True)
    state = TrainState(None, {"c": w}, {"c": w0}, None, None, keep={"c": q})
    state.hold_frozen_keys()
    assert torch.allclose(w.detach() @ x[0], w0 @ x[0], atol=1e-6)  # the frozen key: as compiled
    # the other keys keep the whole change: (W - W0) x_k unchanged for k orthogonal to x_0
    before = torch.tensor([[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 8.0]])
    for k in (1, 2):
        assert torch.allclose(w.detach() @ x[k], before @ x[k], atol=1e-6)


@pytest.mark.parametrize("algo", ["vpg", "ppo"])
def test_freeze_keys_holds_the_closed_poses_through_training(algo, tmp_path) -> None:
    """A tiny run with --freeze-keys ik=tc*: every closed pose's joint vector is the
    compiled one, open poses moved (PPO: after each of its Adam steps); a bad spec is one
    line and exit 2."""
    from neurovm.blocks.vocabulary import MAX_HEIGHT
    from neurovm.episode import compiled_restack

    out = tmp_path / "freeze"
    _neurovm("train", "--iterations", "2", "--problems", "2", "--episodes", "3", "--blocks", "3",
             "--bases", "3", "--seed", "4", "--workers", "1", "--heldout-problems", "0",
             "--algo", algo, *(["--ppo-epochs", "2"] if algo == "ppo" else []),
             "--lr-scale", "fan-in", "--lr", "0.05", "--freeze-keys", "ik=tc*", "--out", str(out))
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert ckpt["config"]["freeze_keys"] == "ik=tc*"
    from neurovm.experiments.checkpoint import load_checkpoint

    load_checkpoint(out / "checkpoint.pt")  # (fuzz19 A2's check: a held run's keys did not move)
    compiled = compiled_restack(3, MAX_HEIGHT, "pybullet")
    codec = compiled.codecs[compiled.program.connection("ik").src]
    x = torch.from_numpy(codec.patterns).double().T  # [N, S]
    j0, j1 = ckpt["initial"]["ik"].double() @ x, ckpt["weights"]["ik"].double() @ x
    moved = (j1 - j0).abs().max(0).values
    closed = [i for i, s in enumerate(codec.symbols) if s.startswith("tc")]
    opened = [i for i, s in enumerate(codec.symbols) if s.startswith("to")]
    assert closed and float(moved[closed].max()) < 1e-6
    assert float(moved[opened].max()) > 1e-3
    for bad, says in (("ik", "CONNECTION=PATTERN"), ("ik=zz*", "no key of 'ik' matches"),
                      ("inc=t*", "not among the trained connections")):
        with pytest.raises(SystemExit) as e:
            _neurovm("train", "--iterations", "1", "--problems", "1", "--episodes", "3",
                     "--blocks", "3", "--bases", "3", "--workers", "1", "--freeze-keys", bad,
                     "--out", str(tmp_path / "bad"))
        assert e.value.code == 2
    assert not (tmp_path / "bad" / "checkpoint.pt").exists()
