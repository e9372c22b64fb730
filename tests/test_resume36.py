"""resume36: `survey --resume` continues with the settings the survey was started with, as its
help says (docs36 and fuzz36 both found it inert: `survey --resume --out DIR` on a survey of
other than the default settings was refused as "other settings", so a user had to retype
every flag). A flag given on the command line still has to match the folder's; a folder with
no survey says so and starts one, as `train --resume` does."""

from __future__ import annotations

import json

from clihelp import assert_one_line_error, invoke

SETTINGS = ("--problems", "2", "--blocks", "3", "--seed", "5", "--noise", "0.01",
            "--gallery", "0")


def _survey(out, *args: str) -> tuple[int, str, str]:
    return invoke("survey", "--workers", "1", "--out", str(out), *args)


def _records(out) -> list[dict]:
    return [json.loads(ln) for ln in (out / "problems.jsonl").read_text().splitlines()
            if ln.strip()]


def test_resume_alone_continues_a_stopped_survey_with_its_own_settings(tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    code, _, err = _survey(whole, *SETTINGS)
    assert code == 0, err
    code, _, err = _survey(cut, *SETTINGS)
    assert code == 0, err
    # a survey stopped after its first problem: its records file holds one line
    lines = (cut / "problems.jsonl").read_text().splitlines(keepends=True)
    assert len(lines) == 2
    (cut / "problems.jsonl").write_text(lines[0])
    (cut / "survey.json").unlink()
    code, out, err = _survey(cut, "--resume", "--json")
    assert code == 0, err
    summary = json.loads(out)
    # the oracle: the survey run whole with the settings typed out
    assert summary["config"] == json.loads((whole / "survey_config.json").read_text())
    assert _records(cut) == _records(whole)
    assert summary["totals"] == json.loads((whole / "survey.json").read_text())["totals"]


def test_a_flag_given_with_resume_must_match_the_folders(tmp_path):
    out = tmp_path / "s"
    assert _survey(out, *SETTINGS)[0] == 0
    before = (out / "problems.jsonl").read_text()
    code, stdout, err = _survey(out, "--resume", "--seed", "6")
    assert_one_line_error(code, err, "other settings (seed)", "seed 5", "seed 6")
    assert stdout == ""
    assert (out / "problems.jsonl").read_text() == before
    # the folder's own value given again, and --gallery changed (it may): continued
    code, _, err = _survey(out, "--resume", "--seed", "5", "--gallery", "1")
    assert code == 0, err
    assert json.loads((out / "survey_config.json").read_text())["gallery"] == 1


def test_resume_on_a_folder_without_a_survey_says_so_and_starts_one(tmp_path):
    out = tmp_path / "new"
    code, stdout, err = _survey(out, "--resume", *SETTINGS)
    assert code == 0, err
    assert "no survey to resume there; starting a new one" in stdout + err
    assert json.loads((out / "survey_config.json").read_text())["seed"] == 5
    assert len(_records(out)) == 2


def test_a_damaged_folder_configuration_is_still_refused_on_resume(tmp_path):
    out = tmp_path / "s"
    assert _survey(out, *SETTINGS)[0] == 0
    (out / "survey_config.json").write_text("[1, 2]")
    code, _, err = _survey(out, "--resume")
    assert_one_line_error(code, err, "not a survey configuration")


def test_the_help_says_what_resume_takes():
    code, stdout, _ = invoke("survey", "--help")
    assert code == 0
    text = " ".join(stdout.split())
    assert "with the settings it was started with for every flag not given" in text


def test_validate_resume_on_a_folder_without_a_run_says_so_and_starts_one(tmp_path):
    out = tmp_path / "v"
    code, stdout, err = invoke("validate", "--blocks", "3", "--trials", "1", "--workers", "1",
                               "--resume", "--out", str(out))
    assert code == 0, err
    assert "no run to resume there; starting a new one" in stdout + err
    assert len((out / "trials.jsonl").read_text().splitlines()) == 1
    code, stdout, err = invoke("validate", "--blocks", "3", "--trials", "1", "--workers", "1",
                               "--resume", "--out", str(out))
    assert code == 0, err
    assert "no run to resume" not in stdout + err  # a run there: resumed, nothing said
