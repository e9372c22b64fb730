"""Vanilla policy gradient (paper §3.5): the estimator against hand computations, and tiny
end-to-end training runs (files, checkpoint, exact resume, Ray backend == local)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from clihelp import local_ray
from clihelp import metric_numbers as _numbers
from clihelp import run_main as _neurovm
from neurovm.experiments import rl

# --------------------------------------------------------------------------- the estimator


def test_rewards_to_go_and_baseline_by_hand() -> None:
    penalties = np.array([[0.1, 0.2, 0.3],
                          [0.0, 0.1, 0.0]])
    distance = np.array([1.0, 0.0])
    r = rl.rewards(penalties, distance)  # eq. 14: -rho, and -d_sym at the last motion
    np.testing.assert_allclose(r, [[-0.1, -0.2, -1.3], [0.0, -0.1, 0.0]])
    R = rl.rewards_to_go(r)  # eq. 16
    np.testing.assert_allclose(R, [[-1.6, -1.5, -1.3], [-0.1, -0.1, 0.0]])
    b = rl.baseline(R)  # eq. 17
    np.testing.assert_allclose(b, [-0.85, -0.8, -0.65])
    np.testing.assert_allclose(rl.advantages(penalties, distance),
                               [[-0.75, -0.7, -0.65], [0.75, 0.7, 0.65]])
    assert penalties[0, 2] == 0.3  # inputs untouched


def test_log_prob_is_the_normal_density() -> None:
    theta = torch.tensor([[0.1, -0.2, 0.3]], dtype=torch.float64)
    mean = torch.tensor([[0.0, 0.0, 0.25]], dtype=torch.float64)
    eps = 0.2
    want = sum(math.log(math.exp(-((t - m) ** 2) / (2 * eps**2)) / (eps * math.sqrt(2 * math.pi)))
               for t, m in zip(theta[0].tolist(), mean[0].tolist()))
    assert rl.gaussian_log_prob(theta, mean, eps).item() == pytest.approx(want)


def test_surrogate_gradient_is_eq_18_in_closed_form() -> None:
    """A fake policy whose means depend linearly on a parameter: v = (A w + c) as [T, 6].

    d/dw of the surrogate must be -scale * sum_{n,t,j} (R - b)_{nt} (theta - v)_{ntj} / eps^2
    * dv_{tj}/dw, i.e. minus eq. 18's policy-gradient estimate.
    """
    rng = np.random.default_rng(3)
    T, K, D, eps = 4, 3, 5, 0.0174
    A = torch.as_tensor(rng.standard_normal((T * 6, D)))
    c = torch.as_tensor(rng.standard_normal(T * 6))
    w = torch.zeros(D, dtype=torch.float64, requires_grad=True)
    means = (A @ w + c).view(T, 6)
    noise = rl.sample_noise(rng, K, T, eps)
    adv = rl.advantages(rng.random((K, T)), rng.integers(0, 3, K).astype(float))
    scale = 1.0 / (2 * K)
    loss = rl.surrogate_loss(means, noise, adv, eps, scale)
    (grad,) = torch.autograd.grad(loss, w)
    # closed form: theta - v = noise; dv_{tj}/dw = A[6t + j]
    want = np.zeros(D)
    An = A.numpy()
    for n in range(K):
        for t in range(T):
            for j in range(6):
                want += adv[n, t] * noise[n, t, j] / eps**2 * An[6 * t + j]
    np.testing.assert_allclose(grad.numpy(), -scale * want, rtol=1e-9, atol=1e-9)


def test_policy_gradient_ascends_reward_on_a_bandit() -> None:
    """The sign end to end: reward -(theta - 0.3)^2 pulls a mean at 0 towards 0.3."""
    rng = np.random.default_rng(0)
    w = torch.zeros(6, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([w], lr=0.01)
    for _ in range(60):
        means = w.view(1, 6)
        noise = rl.sample_noise(rng, 16, 1, 0.05)
        theta = means.detach().numpy()[None] + noise
        pen = ((theta - 0.3) ** 2).sum(-1)  # [K, T=1], a penalty as in eq. 14
        loss = rl.surrogate_loss(means, noise, rl.advantages(pen, np.zeros(16)), 0.05, 1 / 16)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert np.all(w.detach().numpy() > 0.2)


# --------------------------------------------------------------------------- end to end

TINY = ["--problems", "2", "--episodes", "3", "--blocks", "3", "--bases", "3", "--seed", "7",
        "--heldout-problems", "2", "--heldout-noisy", "1"]
SMALL_HELDOUT = {"heldout_problems": 2, "heldout_noisy": 1}


@pytest.fixture(scope="module")
def two(tmp_path_factory):
    """2 iterations with two worker processes (the physics in parallel), started by
    --resume in a folder with nothing to resume: it says so and starts a new run (whose
    numbers the tests compare with a run started without --resume)."""
    import contextlib
    import io

    from neurovm.experiments.train import read_metrics

    out = tmp_path_factory.mktemp("two")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        _neurovm("train", "--iterations", "2", *TINY, "--workers", "2", "--out", str(out),
                 "--resume")
    assert f"{out}: no run to resume there; starting a new one" in err.getvalue()
    return out, read_metrics(out / "metrics.csv")


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """4 iterations in one go, one worker (in process)."""
    from neurovm.experiments.train import read_metrics

    out = tmp_path_factory.mktemp("straight")
    _neurovm("train", "--iterations", "4", *TINY, "--workers", "1", "--out", str(out))
    return out, read_metrics(out / "metrics.csv")


def test_training_run_writes_its_files(two, straight) -> None:
    from neurovm.blocks.machine import TRAINABLE
    from neurovm.experiments.train import metric_columns

    out, rows = two
    assert _numbers(rows) == _numbers(straight[1][:2])  # workers change no number
    header = (out / "metrics.csv").read_text().splitlines()[0].split(",")
    assert header == metric_columns(TRAINABLE)
    for col in ("iteration", "mean_reward", "mean_symbolic_distance",
                "noiseless_symbolic_distance", "seconds"):
        assert col in header
    assert [r["iteration"] for r in rows] == [0, 1]
    assert all(r["mean_reward"] <= 0 for r in rows)
    assert (out / "figures" / "fig10a_reward_distance.png").stat().st_size > 1000
    assert (out / "figures" / "fig10b_weight_change.png").stat().st_size > 1000
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))


def test_checkpoint_holds_plain_values_and_only_omega_moved(straight) -> None:
    from neurovm.blocks.machine import TRAINABLE
    from neurovm.episode import compiled_restack
    from neurovm.experiments.train import network

    out, rows = straight
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert ckpt["iteration"] == 4
    assert set(ckpt["weights"]) == set(TRAINABLE) == set(ckpt["initial"])
    assert ckpt["config"]["seed"] == 7 and ckpt["config"]["episodes"] == 3
    assert "state" in ckpt["adam"] and "numpy_noise" in ckpt["rng"]
    nvm = network(3, "float32")
    for c in TRAINABLE:
        change = (ckpt["weights"][c] - ckpt["initial"][c]).abs().max().item()
        assert change > 0, c  # every connection of Omega learned something
        assert change == pytest.approx(rows[-1][f"max_change_{c}"])
        assert torch.equal(ckpt["initial"][c], nvm.weights[c])
    # training never wrote into the network's own (fixed) weights
    compiled = compiled_restack(3, 3, "pybullet")
    for c in ("inc", "obj_at", "loc_of", "goal", "ret", "call"):
        if c in compiled.weights:
            assert torch.equal(nvm.weights[c], compiled.weights[c].to(torch.float32)), c
    assert torch.equal(nvm.exe_t, compiled.exe.T.contiguous().to(torch.float32))


def test_resume_is_exact(two, straight, tmp_path) -> None:
    """2 iterations (2 workers), then --resume to 4 (1 worker) == 4 straight."""
    import shutil

    from neurovm.errors import NeurovmError
    from neurovm.experiments.train import TrainConfig, read_metrics, train

    _, rows = straight
    out = tmp_path / "split"
    shutil.copytree(two[0], out)
    with pytest.raises(NeurovmError, match="--resume"):
        train(TrainConfig(iterations=3, problems=2, episodes=3, blocks=(3,), bases=3, seed=7,
                          **SMALL_HELDOUT), out)
    _neurovm("train", "--iterations", "4", *TINY, "--workers", "1", "--out", str(out),
             "--resume")
    assert _numbers(read_metrics(out / "metrics.csv")) == _numbers(rows)
    a = torch.load(out / "checkpoint.pt", weights_only=True)
    b = torch.load(straight[0] / "checkpoint.pt", weights_only=True)
    for c, w in b["weights"].items():
        assert torch.equal(a["weights"][c], w), c
    with pytest.raises(NeurovmError, match="seed"):
        train(TrainConfig(iterations=5, problems=2, episodes=3, blocks=(3,), bases=3, seed=8,
                          **SMALL_HELDOUT), out, resume=True)


def test_evaluate_compares_compiled_and_tuned(straight, capsys) -> None:
    import json

    out, _ = straight
    capsys.readouterr()
    _neurovm("evaluate", str(out / "checkpoint.pt"), "--problems", "2", "--blocks", "3",
             "--seed", "1", "--noisy", "1", "--workers", "1", "--json")
    res = json.loads(capsys.readouterr().out)
    assert res["iterations_trained"] == 4
    for name in ("compiled", "tuned"):
        assert len(res[name]["symbolic_distance"]) == 2
        assert res[name]["mean_movement_penalty"] >= 0
        assert res[name]["mean_symbolic_distance"] == np.mean(res[name]["symbolic_distance"])
        assert res[name]["noisy"]["mean_reward"] <= 0


def test_evaluate_from_python_names_bad_blocks_and_takes_a_world_by_name(straight) -> None:
    """fuzz23 C4: evaluate(blocks="2") was a raw TypeError, blocks=(2.5,) "does not fit",
    and world="hard" an AttributeError."""
    from neurovm.experiments.evaluate import evaluate

    out, _ = straight
    for blocks in ("2", (2.5,)):
        with pytest.raises(TypeError, match="blocks must be block counts"):
            evaluate(out / "checkpoint.pt", 1, blocks, workers=1)
    res = evaluate(out / "checkpoint.pt", 1, (3,), workers=1, world="servo_bias=0.01")
    assert res["world"] == "servo_bias=0.01" and len(res["tuned"]["symbolic_distance"]) == 1


def test_weights_whose_machine_does_not_halt_are_named_so(straight, tmp_path, capsys) -> None:
    """valid22 B1: tuned weights whose NVM faulted before its first motion read as distance
    1 and movement penalty 0 ("-100 %") in evaluate and the held-out check, with no word."""
    import torch

    from neurovm.experiments.heldout import report_lines

    out, _ = straight
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    ckpt["weights"]["next"] = torch.zeros_like(ckpt["weights"]["next"])  # the loop counter
    torch.save(ckpt, tmp_path / "broken.pt")
    capsys.readouterr()
    _neurovm("evaluate", str(tmp_path / "broken.pt"), "--problems", "2", "--blocks", "3",
             "--workers", "1")
    captured = capsys.readouterr()
    text = captured.out + captured.err
    assert text.count("did not halt") == 1 and "its NVM did not halt on 2 of 2 problems" in text
    assert text.index("tuned:") < text.index("did not halt")
    check = {"iteration": 1, "problems": 2, "noisy_episodes": 1, "paired": {},
             "machine_did_not_halt": {"compiled": 0, "tuned": 2}}
    said = ("  the tuned weights' NVM did not halt on 2 of 2 problems (a fault or the tick "
            "limit): their episodes end where it stopped, so a smaller penalty there is no "
            "better motion")
    assert report_lines(check)[1:] == [said]


def _tiny(*args: str) -> list[str]:
    """TINY with the flags of ``args`` (FLAG VALUE pairs) in place of its own (an option
    given twice is refused)."""
    given = set(args[::2])
    pairs = [TINY[i:i + 2] for i in range(0, len(TINY), 2)]
    return [x for pair in pairs if pair[0] not in given for x in pair] + list(args)


def test_user_errors_exit_2(tmp_path, capsys) -> None:
    for args in (["--trainable", "next,inc_typo"], ["--bases", "2"], ["--episodes", "1"],
                 ["--episodes", "2"],
                 ["--heldout-problems", "0", "--heldout-every", "1"],  # fuzz15 F13
                 ["--repeats", "2", "--seed", str(2**63 - 1)]):  # F15: before repeat 0 runs
        with pytest.raises(SystemExit) as e:
            _neurovm("train", "--iterations", "1", *_tiny(*args), "--out", str(tmp_path / "x"))
        assert e.value.code == 2
    err = capsys.readouterr().err
    assert "inc_typo" in err and "the runs take seeds up to 9223372036854775808" in err
    assert "there is no held-out check to repeat" in err and "given twice" not in err
    assert not (tmp_path / "x").exists()
    # fuzz14 B3: an empty --trainable trained the default 8 connections; an empty name
    for value, why in (("", "name at least one"), (",", "name at least one"),
                       ("ik,", "an empty name in 'ik,'"), ("ik,,tc", "an empty name")):
        with pytest.raises(SystemExit) as e:
            _neurovm("train", "--iterations", "1", *TINY, "--trainable", value, "--out",
                     str(tmp_path / "y"))
        assert e.value.code == 2 and f"--trainable: {why}" in capsys.readouterr().err
    assert not (tmp_path / "y").exists()
    with pytest.raises(SystemExit) as e:
        _neurovm("evaluate", str(tmp_path / "missing.pt"))
    assert e.value.code == 2


def test_repeats_are_independent_runs(tmp_path) -> None:
    import json

    from neurovm.experiments.train import TrainConfig, train_repeats

    cfg = TrainConfig(iterations=1, problems=1, episodes=3, blocks=(3,), bases=3, seed=7,
                      workers=1, heldout_problems=2, heldout_noisy=1)
    runs = train_repeats(cfg, tmp_path, repeats=2)
    assert [len(r) for r in runs] == [1, 1]
    assert (tmp_path / "repeat-1" / "checkpoint.pt").exists()
    assert torch.load(tmp_path / "repeat-1" / "checkpoint.pt", weights_only=True)["config"][
        "seed"] == 8
    assert (tmp_path / "figures" / "fig14_repeats.png").stat().st_size > 1000
    # the repeats' table: one row per run, from their summaries
    table = json.loads((tmp_path / "summary.json").read_text())
    assert [r["seed"] for r in table["configurations"][0]["runs"]] == [7, 8]
    assert "| seed |" in (tmp_path / "table.md").read_text()


def test_ray_backend_gives_the_same_numbers(straight, tmp_path) -> None:
    from neurovm.experiments.train import read_metrics

    _, rows = straight
    with local_ray(num_cpus=2):  # this process is connected: train uses it, no --address
        out = tmp_path / "ray"
        _neurovm("train", "--iterations", "2", *TINY, "--backend", "ray", "--out", str(out))
        assert _numbers(read_metrics(out / "metrics.csv")) == _numbers(rows[:2])


def test_a_diverged_update_stops_the_run_before_it_is_saved(tmp_path, capsys, monkeypatch):
    """fuzz15 F12: --epsilon 1e-200 overflowed the log-density, wrote NaN weights into the
    checkpoint (which the product then refused as its own file) and ended in a worker's
    reshape error, exit 1. The flag now has a floor, and an update that leaves any weight
    non-finite (here forced) stops the run in one line before anything of it is saved."""
    from neurovm.experiments import tuning

    for value in ("1e-200", "0", "9e-7"):
        with pytest.raises(SystemExit) as e:
            _neurovm("train", "--iterations", "1", *TINY, "--epsilon", value, "--out",
                     str(tmp_path / "e"))
        assert e.value.code == 2
        assert "--epsilon" in capsys.readouterr().err
    assert not (tmp_path / "e").exists()
    with pytest.raises(SystemExit) as e:  # fuzz15 F27: none ran, and left no checkpoint
        _neurovm("train", "--iterations", "0", *TINY, "--out", str(tmp_path / "e"))
    assert e.value.code == 2 and "--iterations" in capsys.readouterr().err
    real = tuning.gradient_step

    def diverge(optimizer, params, *a, **k):
        out = real(optimizer, params, *a, **k)
        with torch.no_grad():
            params["above"].view(-1)[0] = float("nan")
        return out

    monkeypatch.setattr(tuning, "gradient_step", diverge)
    with pytest.raises(SystemExit) as e:
        _neurovm("train", "--iterations", "2", *TINY, "--out", str(tmp_path / "d"))
    err = capsys.readouterr().err
    assert e.value.code == 2
    assert "iteration 0: the update left non-finite weights in 'above'" in err
    assert not (tmp_path / "d" / "checkpoint.pt").exists()
    # fuzz23 B2: what that first iteration left (config.json, a metrics header) is no run:
    # the advised rerun at another --lr, with or without --resume, starts it afresh
    monkeypatch.setattr(tuning, "gradient_step", real)
    for resume in ((), ("--resume",)):
        _neurovm("train", "--iterations", "1", *TINY, "--lr", "0.0001", *resume,
                 "--out", str(tmp_path / "d"))
        assert (tmp_path / "d" / "checkpoint.pt").exists()
        (tmp_path / "d" / "checkpoint.pt").unlink()
        (tmp_path / "d" / "summary.json").unlink()
        lines = (tmp_path / "d" / "metrics.csv").read_text().splitlines()
        (tmp_path / "d" / "metrics.csv").write_text(lines[0] + "\n")
