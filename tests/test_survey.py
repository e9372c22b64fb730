"""`neurovm survey` on a few small problems: records, totals, gallery, resume, checkpoints.

Exploration noise (``noise``) makes failures common on 3-4 block problems, so a handful of
problems has some to classify and picture; the default world fails on only a few percent.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pybullet  # noqa: F401  (a core dependency: missing is a failure, not a skip)
import pytest
import torch

from clihelp import invoke
from neurovm.blocks.problem import Problem
from neurovm.episode import machine_commands, process_world, rollout
from neurovm.errors import NeurovmError
from neurovm.experiments.failures import FAILURE_TYPES
from neurovm.experiments.survey import (
    RECORDS_FILE,
    SURVEY_FILE,
    SurveyConfig,
    run_survey,
    survey_noise,
    survey_problem,
)

CFG = SurveyConfig(problems=6, blocks=(3, 4), seed=0, noise=0.03, gallery=2)


@pytest.fixture(scope="module")
def surveyed(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("survey")
    return out, run_survey(out, CFG, workers=1)


def _recount(records: list[dict], label: str) -> dict:
    by_type = dict.fromkeys(FAILURE_TYPES, 0)
    for r in records:
        for f in r[label]["failures"]:
            by_type[f["type"]] += 1
    return by_type


def test_totals_are_the_records_and_failures_are_the_distances(surveyed):
    _, s = surveyed
    recs = s["records"]
    assert [r["index"] for r in recs] == list(range(CFG.problems))
    assert [r["blocks"] for r in recs] == [3, 4, 3, 4, 3, 4]
    t = s["totals"]["compiled"]
    assert t["by_type"] == _recount(recs, "compiled")
    assert t["failures"] == sum(len(r["compiled"]["failures"]) for r in recs)
    assert t["problems_failed"] == sum(1 for r in recs if r["compiled"]["distance"])
    assert t["mean_symbolic_distance"] == pytest.approx(
        np.mean([r["compiled"]["distance"] for r in recs]))
    for b, group in s["by_blocks"].items():
        mine = [r for r in recs if r["blocks"] == int(b)]
        assert group["compiled"]["by_type"] == _recount(mine, "compiled")
    for r in recs:  # one failure per missing goal pair (eq. 10), each of a known type
        run = r["compiled"]
        assert len(run["failures"]) == run["distance"]
        assert all(f["type"] in FAILURE_TYPES for f in run["failures"])
        assert all(f["step"] is None or 0 <= f["step"] < run["physics_steps"]
                   for f in run["failures"])
    assert t["failures"] >= 1  # this noise makes some


def test_distances_match_an_independent_episode(surveyed):
    # the same problem, the NVM's commands and the same noise, in a plain rollout without
    # any recording: the survey's recording does not change the episode
    _, s = surveyed
    problems = [survey_problem(CFG, j)[0] for j in range(CFG.problems)]
    for p, r in zip(problems, s["records"]):
        assert Problem.from_json(r["problem"]).to_json() == p.to_json()
    run = machine_commands(problems, "nvm", sim="pybullet")
    world = process_world(CFG.bases)
    for j, (p, c) in enumerate(zip(problems, run.commands)):
        ro = rollout(world, p, c.joints, noise=survey_noise(CFG, j, len(c)))
        assert ro.symbolic_distance(p.goal) == s["records"][j]["compiled"]["distance"]


def test_gallery_files_decode_and_show_the_failures(surveyed):
    out, s = surveyed
    n = min(CFG.gallery, s["totals"]["compiled"]["failures"])
    assert len(s["gallery"]) == n >= 1
    for g in s["gallery"]:
        frames = iio.imread(out / g["gif"], index=None)
        assert frames.ndim == 4 and frames.shape[0] >= 10 and frames.shape[2] == 320
        still = iio.imread(out / g["png"])
        assert still.shape[1] == 320 and still.shape[2] == 3 and still.std() > 10
        rec = s["records"][g["index"]]
        assert rec["compiled"]["failures"][g["failure"]]["type"] == g["type"]
    table = (out / "table.md").read_text()
    assert f"| compiled | all | {CFG.problems} |" in table


def test_resume_continues_and_gives_the_same_survey(surveyed, tmp_path):
    out, s = surveyed
    first = (out / SURVEY_FILE).read_bytes()
    lines = (out / RECORDS_FILE).read_bytes().splitlines(keepends=True)
    (out / RECORDS_FILE).write_bytes(b"".join(lines[:-2]) + lines[-2][:30])  # torn, 2 lost
    gif = out / s["gallery"][0]["gif"]
    gif.unlink()
    again = run_survey(out, CFG, workers=1)
    assert (out / SURVEY_FILE).read_bytes() == first and again == s
    assert gif.exists()
    assert len((out / RECORDS_FILE).read_bytes().splitlines()) == CFG.problems
    with pytest.raises(NeurovmError, match="other settings"):
        run_survey(out, SurveyConfig(**{**CFG.__dict__, "seed": 1}), workers=1)
    # fuzz21 C7: --gallery picks how many failures get pictures, not the records: a rerun
    # with another one draws them and says so in survey_config.json
    records = (out / RECORDS_FILE).read_bytes()
    one = run_survey(out, SurveyConfig(**{**CFG.__dict__, "gallery": 1}), workers=1)
    assert one["gallery"] == s["gallery"][:1] and one["totals"] == s["totals"]
    assert json.loads((out / "survey_config.json").read_text())["gallery"] == 1
    assert (out / RECORDS_FILE).read_bytes() == records  # (no problem run again)
    assert run_survey(out, CFG, workers=1) == s  # (and back: the module's survey is shared)
    assert (out / SURVEY_FILE).read_bytes() == first


def test_two_workers_give_the_same_survey_problem_by_problem(surveyed, tmp_path):
    """Each problem's episodes are a job of their own (the NVM batch stays the chunk): two
    workers share even a one-chunk survey, the progress moves per problem, and every record
    and figure is the one-worker survey's."""
    out, s = surveyed
    calls = []
    two = run_survey(tmp_path, CFG, workers=2, progress=lambda n, total: calls.append((n, total)))
    assert calls == [(1, CFG.problems)] * CFG.problems
    assert two == s
    assert (tmp_path / SURVEY_FILE).read_bytes() == (out / SURVEY_FILE).read_bytes()
    lines = sorted((tmp_path / RECORDS_FILE).read_text().splitlines())
    assert lines == sorted((out / RECORDS_FILE).read_text().splitlines())


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("trained")
    code, _, err = invoke("train", "--iterations", "1", "--problems", "2", "--episodes", "3",
                          "--heldout-problems", "0", "--blocks", "3", "--bases", "5",
                          "--workers", "1", "--lr", "0.002", "--out", str(out))
    assert code == 0, err[-2000:]
    return out / "checkpoint.pt"


def _figures_decode(out: Path, s: dict) -> None:
    for name in ("fig13", "fig12c"):
        assert iio.imread(out / s["figures"][name]).ndim == 3
    if s["fixed_case"] is None:
        assert "fixed_case_note" in s and not (out / "fig11_fixed_case.gif").exists()
        return
    rec = s["records"][s["fixed_case"]["index"]]
    assert rec["compiled"]["distance"] > 0 and rec["tuned"]["distance"] == 0
    gif = iio.imread(out / s["figures"]["fig11"], index=None)
    assert gif.shape[2] == 2 * 320 + 6  # compiled | tuned
    assert iio.imread(out / s["figures"]["fig12ab"]).ndim == 3


def test_compiled_vs_tuned_with_a_checkpoint(checkpoint, tmp_path):
    cfg = SurveyConfig(problems=8, blocks=(3,), noise=0.02, gallery=1,
                       checkpoint=str(checkpoint))
    s = run_survey(tmp_path / "s", cfg, workers=1)
    assert s["config"]["bases"] == 5 and s["runs"] == ["compiled", "tuned"]
    for label in s["runs"]:
        assert s["totals"][label]["by_type"] == _recount(s["records"], label)
        assert all(len(r[label]["failures"]) == r[label]["distance"] for r in s["records"])
        pictured = s["gallery" if label == "compiled" else "gallery_tuned"]
        assert len(pictured) == min(1, s["totals"][label]["failures"])
        for g in pictured:
            assert s["records"][g["index"]][label]["failures"][g["failure"]]["type"] == g["type"]
            assert iio.imread(tmp_path / "s" / g["png"]).shape[1] == 320
    _figures_decode(tmp_path / "s", s)


def test_tuned_weights_equal_to_the_compiled_ones_change_nothing(checkpoint, tmp_path):
    ckpt = torch.load(checkpoint, weights_only=True)
    ckpt["weights"] = {k: v.clone() for k, v in ckpt["initial"].items() if k in ckpt["weights"]}
    same = tmp_path / "same.pt"
    torch.save(ckpt, same)
    cfg = SurveyConfig(problems=4, blocks=(3,), noise=0.03, gallery=0, checkpoint=str(same))
    s = run_survey(tmp_path / "s", cfg, workers=1)
    for r in s["records"]:
        assert r["compiled"] == r["tuned"]  # the same episode, failures and penalties
    assert s["fixed_case"] is None and "fixed_case_note" in s
    _figures_decode(tmp_path / "s", s)
    assert json.loads((tmp_path / "s" / SURVEY_FILE).read_text()) == s


def test_a_survey_continues_only_with_the_checkpoint_it_ran(checkpoint, tmp_path):
    """The config records the checkpoint file's SHA-256: other weights at the same path
    are refused in one line (problems.jsonl untouched), the same bytes again continue; a
    worker refuses a file that is not the one recorded."""
    import hashlib
    import shutil

    from neurovm.experiments.survey import weight_sets

    ck = tmp_path / "c.pt"
    shutil.copyfile(checkpoint, ck)
    cfg = SurveyConfig(problems=1, blocks=(3,), gallery=0, checkpoint=str(ck))
    s = run_survey(tmp_path / "s", cfg, workers=1)
    digest = hashlib.sha256(ck.read_bytes()).hexdigest()
    assert s["config"]["checkpoint_sha256"] == digest
    records = (tmp_path / "s" / RECORDS_FILE).read_bytes()
    other = torch.load(ck, weights_only=True)
    other["weights"] = {k: v.clone() for k, v in other["initial"].items() if k in other["weights"]}
    torch.save(other, ck)
    with pytest.raises(NeurovmError, match=f"holds a survey of other weights: {ck} has "
                                           f"changed since .SHA-256 {digest[:16]} then") as e:
        run_survey(tmp_path / "s", cfg, workers=1)
    assert "\n" not in str(e.value)
    assert (tmp_path / "s" / RECORDS_FILE).read_bytes() == records
    with pytest.raises(NeurovmError, match="the checkpoint changed while the survey ran"):
        weight_sets(SurveyConfig(checkpoint=str(ck), checkpoint_sha256="0" * 64))
    shutil.copyfile(checkpoint, ck)
    assert run_survey(tmp_path / "s", cfg, workers=1) == s
    # fuzz17 B7: the same bytes named another way (an absolute path, ./, a copy) continue
    copy = tmp_path / "copy" / "c.pt"
    copy.parent.mkdir()
    shutil.copyfile(checkpoint, copy)
    for name in (str(ck.resolve()), str(copy), os.path.relpath(ck)):
        again = run_survey(tmp_path / "s", SurveyConfig(problems=1, blocks=(3,), gallery=0,
                                                        checkpoint=name), workers=1)
        assert again["records"] == s["records"]


def test_world_setting_reaches_every_episode_with_validates_world_seed(tmp_path):
    """--world: problem j meets the world seed of validate's trial (blocks, index), and its
    recorded distance is what a plain rollout of the same commands gives in that world."""
    from neurovm.sim.perturb import parse_world, world_seed

    cfg = SurveyConfig(problems=3, blocks=(3,), seed=2, world="hard", gallery=0)
    s = run_survey(tmp_path, cfg, workers=1)
    setting = parse_world("hard")
    assert s["config"]["world"] == setting.spec
    probs = [Problem.from_json(r["problem"]) for r in s["records"]]
    run = machine_commands(probs, "nvm", sim="pybullet")  # one chunk: the survey's batch
    world = process_world(probs[0].bases, setting)
    for r, p, c in zip(s["records"], probs, run.commands):
        assert r["world_seed"] == world_seed(2, 3, r["index"])
        ro = rollout(world, p, c.joints, world_seed=r["world_seed"])
        assert world.perturbation is not None
        assert r["compiled"]["distance"] == ro.symbolic_distance(p.goal)
    with pytest.raises(NeurovmError, match="world"):  # a resume under another world
        run_survey(tmp_path, SurveyConfig(problems=3, blocks=(3,), seed=2, gallery=0), workers=1)
