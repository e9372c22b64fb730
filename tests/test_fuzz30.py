"""fuzz30 A1-A3: result folders given again after an edit or a stopped run. A resume stopped
before its end named as a mix-up of two runs by tune-table (A1); a blank line in a survey's
problems.jsonl refused as a bad record, where validate's trials.jsonl passes over it (A2); a
key given twice in a run's config.json or survey_config.json read last-wins (A3)."""

from __future__ import annotations

import json
import shutil

import pytest

from clihelp import invoke

TINY = ("--problems", "1", "--episodes", "3", "--blocks", "2", "--bases", "2",
        "--heldout-problems", "1", "--heldout-noisy", "0", "--workers", "1")


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A finished two-iteration training run (seconds)."""
    out = tmp_path_factory.mktemp("fuzz30") / "run"
    code, _, err = invoke("train", "--iterations", "2", *TINY, "--out", str(out))
    assert code == 0, err
    return out


@pytest.fixture(scope="module")
def survey_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("fuzz30s") / "survey"
    code, _, err = invoke("survey", "--problems", "2", "--blocks", "2", "--gallery", "0",
                          "--workers", "1", "--out", str(out))
    assert code == 0, err
    return out


def _lines(err: str) -> list[str]:
    return [x for x in err.strip().splitlines() if x.strip()]


def test_tune_table_names_a_stopped_resume_as_unfinished(finished_run, tmp_path) -> None:
    """A1: `train --resume --iterations 50` stopped after a few iterations (Ctrl-C, a diverged
    weight) leaves config.json asking 50 beside the summary of the 2 done; tune-table said
    'config.iterations 2 is not its run's config.json (50)', as if two runs were mixed."""
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    cfg = json.loads((run / "config.json").read_text())
    cfg["iterations"] = 50  # what the resume writes before its first new iteration
    (run / "config.json").write_text(json.dumps(cfg, indent=1))
    code, out, err = invoke("tune-table", str(run))
    assert code == 2 and out == "" and len(_lines(err)) == 1, err
    assert "the run is not finished (2 iterations; config.json asks 50): resume it" in err
    cfg["iterations"], cfg["seed"] = 2, 9  # a real mix-up is still named as one
    (run / "config.json").write_text(json.dumps(cfg, indent=1))
    code, _, err = invoke("tune-table", str(run))
    assert code == 2 and "config.seed 0 is not its run's config.json (9)" in err, err
    cfg["iterations"], cfg["seed"] = 1, 0  # fewer asked than the summary holds: a mix-up
    (run / "config.json").write_text(json.dumps(cfg, indent=1))
    code, _, err = invoke("tune-table", str(run))
    assert code == 2 and "config.iterations 2 is not its run's config.json (1)" in err, err


def test_survey_rerun_passes_over_a_blank_line(survey_folder, tmp_path) -> None:
    """A2: an empty line in problems.jsonl (an editor's, `echo >> problems.jsonl`) was
    'problems.jsonl:3: not a survey record', exit 2; validate's trials.jsonl skips it."""
    out = tmp_path / "survey"
    shutil.copytree(survey_folder, out)
    records = (out / "problems.jsonl").read_text()
    (out / "problems.jsonl").write_text(records + "\n  \n")
    code, _, err = invoke("survey", "--problems", "2", "--blocks", "2", "--gallery", "0",
                          "--workers", "1", "--out", str(out))
    assert code == 0, err
    assert json.loads((out / "survey.json").read_text()) == json.loads(
        (survey_folder / "survey.json").read_text())
    (out / "problems.jsonl").write_text(records + "junk\n")  # junk is still refused
    code, _, err = invoke("survey", "--problems", "2", "--blocks", "2", "--gallery", "0",
                          "--workers", "1", "--out", str(out))
    assert code == 2 and "problems.jsonl:3: not a survey record" in err, err


def test_a_configuration_with_a_key_twice_is_refused(finished_run, survey_folder,
                                                     tmp_path) -> None:
    """A3: {"seed": 5, ..., "seed": 0} in config.json resumed as seed 0, and the same in
    survey_config.json continued the survey: two readers could read it two ways."""
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    text = (run / "config.json").read_text()
    (run / "config.json").write_text(text.replace("{", '{"seed": 5,', 1))
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    code, _, err = invoke("train", "--resume", "--iterations", "3", *TINY, "--out", str(run))
    assert code == 2 and len(_lines(err)) == 1, err
    assert "config.json: not a training run's configuration" in err
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before
    out = tmp_path / "survey"
    shutil.copytree(survey_folder, out)
    text = (out / "survey_config.json").read_text()
    (out / "survey_config.json").write_text(text.replace("{", '{"seed": 3,', 1))
    code, _, err = invoke("survey", "--problems", "2", "--blocks", "2", "--gallery", "0",
                          "--workers", "1", "--out", str(out))
    assert code == 2 and "survey_config.json: not a survey configuration" in err, err


def test_a_learning_rate_float32_rounds_to_0_is_refused(tmp_path) -> None:
    """A4: --lr 1e-46 (or 1e-320, or ik=1e-50 per connection) trained nothing: in float32 it
    rounds to 0, every update of every weight was exactly 0, and the run ended with exit 0
    and a checkpoint, as a real one. 2**-150 is the last rate float32 rounds to 0: a rate just
    above it moves the weights by the smallest float32 step."""
    from neurovm.errors import NeurovmError
    from neurovm.experiments.train_config import TrainConfig

    for flags in (("--lr", "1e-46"), ("--lr", "1e-320"), ("--lr-per-connection", "ik=1e-50")):
        out = tmp_path / "run"
        code, _, err = invoke("train", "--iterations", "1", *TINY, *flags, "--out", str(out))
        assert code == 2 and len(_lines(err)) == 1, err
        assert "rounds to 0 in float32: no Adam step would move a weight" in err
        assert not out.exists()
    with pytest.raises(NeurovmError, match="--lr 7e-46 rounds to 0 in float32"):
        TrainConfig(lr=7e-46)
    assert TrainConfig(lr=7.1e-46).lr == 7.1e-46  # float32 holds it (1.4e-45)
    assert TrainConfig(lr=1e-320, dtype="float64").lr == 1e-320  # float64 holds it


def test_an_empty_record_name_is_refused_before_the_episode(tmp_path, monkeypatch) -> None:
    """A5: `--record ''` is falsy, so no check saw it: with --sim none solve and demo ended in
    a ValueError traceback from the library; with --sim pybullet the episode ran (seconds)
    and then failed as ".: unknown video format ''", naming no flag."""
    monkeypatch.chdir(tmp_path)
    problem = tmp_path / "p.json"
    problem.write_text(json.dumps({"bases": 2, "start": [["b0"], ["b1"]],
                                   "goal": [["b1", "b0"], []]}))
    for args, want in ((("solve", str(problem), "--record", ""), "--record and --gui need --sim"),
                       (("demo", "--blocks", "2", "--bases", "2", "--sim", "none", "--record",
                         ""), "--record needs --sim pybullet"),
                       (("solve", str(problem), "--sim", "pybullet", "--record", ""),
                        "--record '': write a .gif or .mp4 file"),
                       (("demo", "--blocks", "2", "--bases", "2", "--record", ""),
                        "--record '': write a .gif or .mp4 file")):
        code, out, err = invoke(*args)
        assert code == 2 and out == "" and len(_lines(err)) == 1, (args, err)
        assert want in err, (args, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json"]
