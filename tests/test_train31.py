"""Campaign train31: the RL tuning pipeline's public calls and records (X1, X2, ...)."""

from __future__ import annotations

import pytest

from neurovm.experiments.train import TrainConfig, train, train_repeats


def _tiny(**more) -> TrainConfig:
    return TrainConfig(iterations=1, problems=1, episodes=3, blocks=(2,), bases=2,
                       heldout_problems=0, workers=1, **more)


# --------------------------------------------------------------------------- X1


@pytest.mark.parametrize("call, kind, words", [
    (lambda out: train("x", out), TypeError, "cfg must be a TrainConfig"),
    (lambda out: train(_tiny().as_dict(), out), TypeError, "cfg must be a TrainConfig"),
    (lambda out: train(_tiny(), 5), TypeError, "out must be a folder path"),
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
def test_x1_bad_arguments_of_train_are_refused_before_any_file(tmp_path, call, kind, words):
    out = tmp_path / "run"
    with pytest.raises(kind, match=words):
        call(out)
    assert not out.exists()  # nothing trained, no figure of no run, no checkpoint left
