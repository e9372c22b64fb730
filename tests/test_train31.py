"""Campaign train31: the RL tuning pipeline's public calls and records (X1, X2, ...)."""

from __future__ import annotations

import math

import pytest

from neurovm.experiments.train import TrainConfig, train, train_repeats


def _tiny(**more) -> TrainConfig:
    return TrainConfig(**{"iterations": 1, "problems": 1, "episodes": 3, "blocks": (2,),
                          "bases": 2, "heldout_problems": 0, "workers": 1, **more})


# --------------------------------------------------------------------------- X1


@pytest.mark.parametrize("call, kind, words", [
    (lambda out: train("x", out), TypeError, "cfg must be a TrainConfig"),
    (lambda out: train(_tiny().as_dict(), out), TypeError, "cfg must be a TrainConfig"),
    (lambda out: train(_tiny(), 5), TypeError, "out must be a folder path"),
    (lambda out: train(_tiny(), ""), ValueError, "out must name a folder"),
    (lambda out: train(_tiny(), out, resume="no"), TypeError, "resume must be True or False"),
    (lambda out: train(_tiny(), out, log=5), TypeError, "log must be a function"),
    (lambda out: train(_tiny(), out, memo=[]), TypeError, "memo must be a dict"),
    (lambda out: train_repeats(_tiny(), out, 0), ValueError, "repeats must be at least 1"),
    (lambda out: train_repeats(_tiny(), out, -1), ValueError, "repeats must be at least 1"),
    (lambda out: train_repeats(_tiny(), out, 1.5), TypeError, "repeats must be an integer"),
    (lambda out: train_repeats(_tiny(), out, True), TypeError, "repeats must be an integer"),
    (lambda out: train_repeats(_tiny(), out, "2"), TypeError, "repeats must be an integer"),
    (lambda out: train_repeats(_tiny(), out, 1, resume=1), TypeError, "resume must be True"),
])
def test_x1_bad_arguments_of_train_are_refused_before_any_file(tmp_path, monkeypatch, call,
                                                              kind, words):
    monkeypatch.chdir(tmp_path)  # out="" named the current folder
    with pytest.raises(kind, match=words):
        call(tmp_path / "run")
    assert not list(tmp_path.iterdir())  # nothing trained, no figure of no run, no checkpoint


# --------------------------------------------------------------------------- X2


def _heldout_steps(folder) -> list[int]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(folder / "tensorboard"))
    acc.Reload()
    return [e.step for e in acc.Scalars("heldout/reward_difference")]


def test_x2_a_resumed_run_keeps_the_periodic_checks_in_tensorboard(tmp_path, monkeypatch):
    import neurovm.experiments.train as T

    cfg = _tiny(iterations=3, heldout_problems=1, heldout_noisy=1, heldout_every=1)
    first = T.train_iteration

    def killed_in_iteration_1(state):
        if state.iteration == 1:  # after iteration 0, its check at 1 and its checkpoint
            raise KeyboardInterrupt
        return first(state)

    monkeypatch.setattr(T, "train_iteration", killed_in_iteration_1)
    with pytest.raises(KeyboardInterrupt):
        train(cfg, tmp_path / "run")
    assert (tmp_path / "run" / "heldout" / "iteration-1.json").is_file()
    monkeypatch.setattr(T, "train_iteration", first)
    train(cfg, tmp_path / "run", resume=True)
    # the resume purges TensorBoard's events from step 1 on; the check of iteration 1 is
    # not run again (its file is there), so its scalars must be written again from it
    assert _heldout_steps(tmp_path / "run") == [1, 2]


# --------------------------------------------------------------------------- X3


def test_x3_iterations_whose_nvm_does_not_halt_say_so(tmp_path):
    lines: list[str] = []
    cfg = _tiny(iterations=4, problems=2, lr=0.05)  # a step so large the program faults
    rows = train(cfg, tmp_path / "run", log=lines.append)
    progress = [ln for ln in lines if ln.startswith("iteration ")]
    assert len(progress) == 4
    assert "did not halt" not in progress[0]  # the compiled weights run the program
    assert "the NVM did not halt on 2 of 2 problems" in progress[-1]
    assert all("did_not_halt" not in r for r in rows)  # not a metrics.csv column


# --------------------------------------------------------------------------- X4


def test_x4_a_fan_in_rate_that_rounds_to_0_in_float32_is_refused(tmp_path, capsys):
    from clihelp import run_main

    out = tmp_path / "run"
    with pytest.raises(SystemExit) as e:
        run_main("train", "--iterations", "1", "--problems", "1", "--episodes", "3",
                 "--blocks", "2", "--bases", "2", "--heldout-problems", "0", "--workers",
                 "1", "--lr", "1e-44", "--lr-scale", "fan-in", "--out", str(out))
    err = capsys.readouterr().err
    assert e.value.code == 2, err
    assert "rounds to 0 in float32" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


# --------------------------------------------------------------------------- X5


def test_x5_numpy_numbers_in_the_config_are_plain_and_the_run_finishes(tmp_path):
    import json

    import numpy as np

    cfg = _tiny(iterations=np.int64(1), bases=np.int64(2), workers=np.int32(1),
                seed=np.uint64(3), lr=np.float32(0.001), epsilon=np.float64(0.0174))
    assert [type(x) for x in (cfg.iterations, cfg.bases, cfg.workers, cfg.seed)] == [int] * 4
    assert type(cfg.lr) is float and type(cfg.epsilon) is float
    train(cfg, tmp_path / "run")
    saved = json.loads((tmp_path / "run" / "config.json").read_text())
    assert saved["iterations"] == 1 and saved["seed"] == 3
    assert (tmp_path / "run" / "summary.json").is_file()


# --------------------------------------------------------------------------- X8


def test_x8_ppo_far_from_pi_old_writes_a_finite_kl_and_resumes(tmp_path):
    from neurovm.experiments.train_records import read_metrics

    cfg = _tiny(problems=2, lr=0.05, algo="ppo", ppo_epochs=3)  # ratios underflow to 0
    rows = train(cfg, tmp_path / "run")
    assert rows[0]["ppo_clip_fraction"] == 1.0
    assert math.isfinite(rows[0]["ppo_approx_kl"]) and rows[0]["ppo_approx_kl"] > 100
    more = train(_tiny(problems=2, lr=0.05, algo="ppo", ppo_epochs=3, iterations=2),
                 tmp_path / "run", resume=True)  # its own metrics.csv is read back
    assert [r["iteration"] for r in more] == [0, 1]
    assert len(read_metrics(tmp_path / "run" / "metrics.csv")) == 2


def test_x8_the_kl_from_log_ratios_equals_the_ratio_form_where_both_are_finite():
    import torch

    from neurovm.experiments import rl

    log_r = torch.tensor([-800.0, -0.3, 0.0, 0.2, 4.0], dtype=torch.float64)
    st = rl.ppo_statistics(torch.exp(log_r), 0.2, log_r)
    want = [(-1.0 + 800.0)] + [math.exp(x) - 1 - x for x in (-0.3, 0.0, 0.2, 4.0)]
    assert st["approx_kl"] == pytest.approx(sum(want) / 5, rel=1e-12)
    assert st["clip_fraction"] == pytest.approx(4 / 5)  # all but log r = 0


# --------------------------------------------------------------------------- X9


def test_x9_the_compiled_episodes_stay_memoised_however_many_checks(monkeypatch):
    import torch

    from neurovm.experiments import evaluate, heldout

    runs = []

    def fake(weights, probs, *args, **kwargs):  # no physics: count who is run
        runs.append(float(weights["ik"].sum()))
        return {"episodes": {"symbolic_distance": [[0.0, 0.0]] * len(probs),
                             "movement_penalty": [[0.1, 0.2]] * len(probs)},
                "machine_outcomes": ["halt"] * len(probs)}

    monkeypatch.setattr(evaluate, "evaluate_weights", fake)
    cfg = _tiny(heldout_problems=2, heldout_noisy=1)
    w0 = {"ik": torch.zeros(2, 2)}
    memo: dict = {}
    for k in range(1, 13):  # 12 checks, each of a new tuned weight set (--heldout-every)
        heldout.heldout_check(cfg, w0, {"ik": torch.full((2, 2), float(k))}, k, memo)
    assert runs.count(0.0) == 1  # W(0)'s episodes were run once, as the README promises
    assert len(runs) == 13
