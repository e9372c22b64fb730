"""tune33: the tuning experiment's accounting and held-out-ness, each checked by a recount.

X1: the held-out check's problems were drawn from a stream of their own, which README read
as "problems no training run draws"; on a small problem space the two streams meet (3 blocks
on 3 bases: 146 of seed 0's 1,024 training problems were held-out ones, 55 of the 60 distinct
held-out problems trained on), so the check measured partly the training set.
"""

from __future__ import annotations

import numpy as np
import pytest

from clihelp import assert_one_line_error, invoke, run_subprocess


def _plain_stream(cfg, iteration):
    """The training draw as it was before X1: the stream alone."""
    from neurovm.blocks.problem import sample_problem
    from neurovm.blocks.vocabulary import MAX_HEIGHT
    from neurovm.experiments.train_config import TRAIN_STREAM

    rng = np.random.default_rng([TRAIN_STREAM, cfg.seed, iteration])
    return [sample_problem(rng, int(rng.choice(cfg.blocks)), cfg.bases, MAX_HEIGHT)
            for _ in range(cfg.problems)]


@pytest.mark.parametrize("blocks,bases", [((3,), 3), ((2, 3, 4, 5), 5), ((3,), 5)])
def test_x1_no_training_problem_is_a_held_out_one(blocks, bases):
    from neurovm.experiments.evaluate import evaluation_problems
    from neurovm.experiments.heldout import HELDOUT_SEED
    from neurovm.experiments.train import training_problems
    from neurovm.experiments.train_config import TrainConfig

    held = set(evaluation_problems(64, blocks, bases, HELDOUT_SEED))
    for seed in (0, 1):
        cfg = TrainConfig(blocks=blocks, bases=bases, seed=seed, problems=16)
        drawn = [p for i in range(64) for p in training_problems(cfg, i)]
        assert len(drawn) == 64 * 16
        assert not [p for p in drawn if p in held], (blocks, bases, seed)
        assert all(p.bases == bases and sum(map(len, p.start)) in blocks for p in drawn)


def test_x1_only_a_draw_that_meets_a_held_out_problem_changes():
    """On 3 blocks and 3 bases some draws were held-out problems and are drawn again; the
    paper's 5 blocks on 5 bases meet none for seeds 0-2, so those runs (and
    benchmarks/results) keep the plain stream's problems bit for bit, as does a run with no
    held-out check."""
    from neurovm.experiments.train import training_problems
    from neurovm.experiments.train_config import TrainConfig

    small = TrainConfig(blocks=(3,), bases=3, problems=16)
    assert any(training_problems(small, i) != _plain_stream(small, i) for i in range(8))
    for seed in (0, 1, 2):
        cfg = TrainConfig(seed=seed)
        for i in (0, 1, 31, 63):
            assert training_problems(cfg, i) == _plain_stream(cfg, i)
    cfg = TrainConfig(blocks=(3,), bases=3, heldout_problems=0, problems=8)
    assert all(training_problems(cfg, i) == _plain_stream(cfg, i) for i in range(8))


def test_x1_a_space_the_held_out_problems_fill_is_refused(tmp_path):
    """2 blocks on 2 bases have 4 problems, and the 64 held-out draws hold all of them:
    no training problem is left; refused in one line before a folder is made."""
    from neurovm.errors import NeurovmError
    from neurovm.experiments.train import training_problems
    from neurovm.experiments.train_config import TrainConfig

    with pytest.raises(NeurovmError, match="lower --heldout-problems"):
        training_problems(TrainConfig(blocks=(2,), bases=2, problems=1), 0)
    out = tmp_path / "run"
    assert_one_line_error(*invoke("train", "--iterations", "1", "--problems", "1",
                                  "--episodes", "3", "--blocks", "2", "--bases", "2",
                                  "--workers", "1", "--out", str(out))[::2],
                          "training draws in a row were all problems of the 64")
    assert not out.exists()
    # one held-out problem leaves three to train on
    cfg = TrainConfig(blocks=(2,), bases=2, problems=4, heldout_problems=1)
    assert len(training_problems(cfg, 0)) == 4


# X3: tune-table set configurations side by side whose held-out checks met other problems or
# other noise (a check of 2 problems beside one of 3, --epsilon 0.03 beside 0.0174), with
# no word that their rows were then no paired comparison.

RUN = ("--iterations", "1", "--problems", "1", "--episodes", "3", "--blocks", "3", "--bases",
       "3", "--heldout-noisy", "1", "--workers", "1")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("tune33")
    made = {}
    for name, extra in (("a", ("--heldout-problems", "2")), ("b", ("--heldout-problems", "2",
                                                                   "--seed", "1")),
                        ("c", ("--heldout-problems", "1")),
                        ("d", ("--heldout-problems", "2", "--epsilon", "0.03"))):
        code, _, err = invoke("train", *RUN, *extra, "--out", str(root / name))
        assert code == 0, err
        made[name] = root / name
    return made


def test_x3_configurations_checked_on_other_episodes_are_said_to_be_unpaired(runs):
    from neurovm.experiments.tune_table import RunFolderWarning, tune_table

    for other, needle in (("c", "heldout_problems 2 and 1"), ("d", "epsilon 0.0174 and 0.03")):
        with pytest.warns(RunFolderWarning, match="checked on different held-out episodes"
                          ) as got:
            tune_table([runs["a"], runs[other]])
        assert any(needle in str(w.message) for w in got), [str(w.message) for w in got]
    done = run_subprocess("tune-table", str(runs["c"]), str(runs["a"]))
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    want = ("neurovm: warning: c and a were checked on different held-out episodes "
            "(heldout_problems 1 and 2): their rows are not a paired comparison, read them apart")
    assert lines == [want], done.stderr
    assert "| a (vpg) |" in done.stdout and "| c (vpg) |" in done.stdout
    import warnings

    with warnings.catch_warnings():  # seeds 0 and 1 of one check: nothing to say
        warnings.simplefilter("error")
        table = tune_table([runs["a"], runs["b"]])
    first, second = (c["runs"][0] for c in table["configurations"])
    assert first["heldout_problems"] == second["heldout_problems"] == 2


# X2: a seed past 2**32 is two 32-bit words to numpy's SeedSequence, which ignores trailing
# zero words up to its pool of four: [stream, a + k 2**32, 0] was [stream, a, k], so a run of
# seed a + k 2**32 trained its first iteration on seed a's problems of iteration k.

def test_x2_a_seed_past_2_32_draws_its_own_problems():
    from neurovm.experiments.train import training_problems
    from neurovm.experiments.train_config import TrainConfig

    for a, k in ((0, 1), (3, 2), (7, 5)):
        big = training_problems(TrainConfig(seed=a + k * 2**32, problems=4), 0)
        assert big != training_problems(TrainConfig(seed=a, problems=4), k), (a, k)
    first = [training_problems(TrainConfig(seed=s, problems=4), 0)
             for s in (2**32, 2**32 + 1, 2**33, 2**63 - 1)]
    assert len({tuple(p) for p in first}) == 4
    again = training_problems(TrainConfig(seed=2**63 - 1, problems=4), 0)
    assert again == first[-1]  # still a function of the seed
    for seed in (0, 5, 2**32 - 1):  # seeds below 2**32 keep their problems
        cfg = TrainConfig(seed=seed)
        assert all(training_problems(cfg, i) == _plain_stream(cfg, i) for i in (0, 1, 9))




# X4: `neurovm evaluate` draws its problems from the evaluation stream with its own --seed
# (README's example: --seed 1), which training never avoided: on 3 blocks and 3 bases, 56 of
# --seed 1's 64 "held-out" problems were problems the run trained on, and nothing said so.

def test_x4_trained_on_counts_the_evaluation_problems_the_run_trained_on():
    from neurovm.experiments.evaluate import MAX_RECOUNT, evaluation_problems, trained_on
    from neurovm.experiments.train import training_problems
    from neurovm.experiments.train_config import TrainConfig

    cfg = TrainConfig(blocks=(3,), bases=3)
    probs = evaluation_problems(64, (3,), 3, 1)
    drawn = [(p.start, p.goal) for i in range(64) for p in training_problems(cfg, i)]
    recount = sum((p.start, p.goal) in set(drawn) for p in probs)
    assert recount > 40
    assert trained_on(cfg.as_dict(), 64, probs) == recount
    assert trained_on(cfg.as_dict(), 0, probs) == 0  # no iteration: nothing trained on
    # train's own check (seed 0, its 64 problems) is never trained on (X1)
    assert trained_on(cfg.as_dict(), 64, evaluation_problems(64, (3,), 3, 0)) == 0
    big = TrainConfig(blocks=(3,), bases=3, iterations=MAX_RECOUNT, problems=2)
    assert trained_on(big.as_dict(), MAX_RECOUNT, probs) is None  # not counted


def test_x4_evaluate_says_how_many_problems_were_trained_on(runs, tmp_path, monkeypatch):
    import json

    code, out, err = invoke("evaluate", str(runs["a"] / "checkpoint.pt"), "--problems", "2",
                            "--workers", "1", "--json")
    assert code == 0, err
    assert json.loads(out)["trained_on"] == 0
    import neurovm.experiments.evaluate as ev

    figures = {"mean_symbolic_distance": 0.25, "mean_movement_penalty": 0.125,
               "machine_outcomes": ["halt"] * 4}
    res = {"checkpoint": "c.pt", "iterations_trained": 2, "problems": 4, "blocks": [3],
           "bases": 3, "seed": 1, "noisy_episodes": 0, "trained_on": 3, "compiled": figures,
           "tuned": figures}
    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: res)
    code, _, err = invoke("evaluate", str(tmp_path / "c.pt"), "--problems", "4")
    assert code == 0, err
    assert "  3 of the 4 were training problems of the run too: not held out" in err


# X5: `train --heldout-problems 0 --heldout-noisy 3` was taken, the noisy episodes of a check
# that never runs, where `--heldout-every` with no check and PPO's options with VPG are refused.

def test_x5_heldout_noisy_without_a_check_is_refused(tmp_path):
    out = tmp_path / "run"
    for extra in (("--heldout-noisy", "3"), ("--heldout-noisy", "15")):
        assert_one_line_error(*invoke("train", "--iterations", "1", "--problems", "1",
                                      "--episodes", "3", "--blocks", "3", "--bases", "3",
                                      "--workers", "1", "--heldout-problems", "0", *extra,
                                      "--out", str(out))[::2],
                              f"--heldout-noisy {extra[1]}: with --heldout-problems 0")
        assert not out.exists()
    code, _, err = invoke("train", "--iterations", "1", "--problems", "1", "--episodes", "3",
                          "--blocks", "3", "--bases", "3", "--workers", "1",
                          "--heldout-problems", "0", "--out", str(out))
    assert code == 0, err  # the default --heldout-noisy is no request


# X6: a run whose tuned NVM did not halt on some held-out problems (its summary counts them:
# heldout.machine_did_not_halt) was tabled like any other, its episodes cut short reading as
# a smaller movement penalty, and neither the table nor its JSON said so.

def test_x6_tune_table_says_when_a_runs_nvm_did_not_halt(runs, tmp_path):
    import json
    import shutil

    from neurovm.experiments.tune_table import RunFolderWarning, tune_table

    run = tmp_path / "faulted"
    shutil.copytree(runs["a"], run)
    summary = json.loads((run / "summary.json").read_text())
    summary["heldout"]["machine_did_not_halt"] = {"compiled": 0, "tuned": 1}
    (run / "summary.json").write_text(json.dumps(summary))
    with pytest.warns(RunFolderWarning) as got:
        table = tune_table([run])
    said = [str(w.message) for w in got]
    assert ("faulted, seed 0: the NVM did not halt (a fault or the tick limit) on 1 with the "
            "tuned weights of its 2 held-out problems") in said[0], said
    assert table["configurations"][0]["runs"][0]["machine_did_not_halt"] == {"compiled": 0,
                                                                             "tuned": 1}


def test_x3_a_setting_an_older_run_lacks_is_its_default():
    """An older run's config has no `world` (or holds null for a setting it predates): it
    ran the default, so it is no other check."""
    import warnings

    from neurovm.experiments.run_folders import RunFolderWarning, warn_of_unpaired

    now = {"blocks": [5], "bases": 5, "heldout_problems": 64, "heldout_noisy": 15,
           "epsilon": 0.0174, "world": "default"}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_of_unpaired(["new", "old"], [now, {**now, "world": None}])
        warn_of_unpaired(["new", "old"], [now, {k: v for k, v in now.items() if k != "world"}])
    with pytest.warns(RunFolderWarning, match="blocks \\[5\\] and \\[3\\]"):
        warn_of_unpaired(["new", "three"], [now, {**now, "blocks": [3]}])
    # every configuration of README's table met the same 64 x 16 held-out episodes
    from pathlib import Path

    from neurovm.experiments.tune_table import tune_table

    root = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "tuning"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = tune_table([root / "vpg", root / "vpg-fanin", root / "vpg-fanin-128"])
    assert [len(c["runs"]) for c in table["configurations"]] == [5, 5, 5]


# X7: compiled W(0)'s held-out episodes are one check's, bit for bit, for every run of its
# settings; runs whose compiled episodes differ (another neurovm version's runs, made before
# the motion changed, or an edited summary) were tabled as one paired comparison, silently.

def test_x7_runs_of_one_check_with_other_compiled_episodes_are_said_to_differ(runs, tmp_path):
    import json
    import shutil
    import warnings

    from neurovm.experiments.heldout import paired_statistics
    from neurovm.experiments.tune_table import RunFolderWarning, tune_table

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        table = tune_table([runs["a"], runs["b"]])  # seeds 0 and 1 of one check
    digests = [c["runs"][0]["compiled_episodes_sha256"] for c in table["configurations"]]
    assert digests[0] == digests[1] and len(digests[0]) == 64
    other = tmp_path / "older"
    shutil.copytree(runs["b"], other)
    summary = json.loads((other / "summary.json").read_text())
    h = summary["heldout"]
    h["episodes"]["compiled"]["movement_penalty"] = [
        [x + 0.01 for x in row] for row in h["episodes"]["compiled"]["movement_penalty"]]
    h["paired"] = paired_statistics(h["episodes"]["compiled"], h["episodes"]["tuned"])
    (other / "summary.json").write_text(json.dumps(summary))
    with pytest.warns(RunFolderWarning) as got:
        tune_table([runs["a"], other])
    said = [str(w.message) for w in got]
    assert any(m.startswith("a, seed 0, and older, seed 1: one held-out check, but compiled "
                            "W(0)'s episodes differ") for m in said), said
