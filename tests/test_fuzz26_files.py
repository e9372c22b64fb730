"""fuzz26 A3, A5, A6, A12, A15: result files through links, probes that try for real,
pictures checked before the work, a gallery that holds what survey.json lists, and a
survey's block check against its checkpoint's bases."""

from __future__ import annotations

import json
import os
import shutil
import stat
import sys
import tempfile
from pathlib import Path

import pytest

from clihelp import ROOT, assert_one_line_error, invoke
from neurovm.errors import NeurovmError

EXAMPLE = ROOT / "docs" / "example.json"
TRAIN = ["--problems", "1", "--episodes", "3", "--blocks", "2", "--bases", "2",
         "--heldout-problems", "0", "--workers", "1", "--trainable", "ik"]
SURVEY = ["--problems", "1", "--blocks", "2", "--gallery", "0", "--workers", "1"]


def _ce(result):
    code, _, err = result
    return code, err


def _no_episode(monkeypatch):
    from neurovm import episode

    def never(*a, **k):
        raise AssertionError("the episode ran before the result file was checked")

    monkeypatch.setattr(episode, "solve", never)


# --------------------------------------------------------------------------- A5: links


def test_a_result_file_that_is_a_link_is_written_through_it(tmp_path):
    """A5: the rename replaced the link by a plain file and left its target stale."""
    from neurovm.atomic import write_text

    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "target.json"
    target.write_text("old")
    target.chmod(0o640)
    link = tmp_path / "result.json"
    link.symlink_to(Path("real") / "target.json")
    write_text(link, "new")
    assert link.is_symlink() and os.readlink(link) == str(Path("real") / "target.json")
    assert target.read_text() == "new" and stat.S_IMODE(target.stat().st_mode) == 0o640
    # a dangling link whose folder exists: its target is made, the link kept
    dangling = tmp_path / "d.json"
    dangling.symlink_to(Path("real") / "made.json")
    write_text(dangling, "made")
    assert dangling.is_symlink() and (tmp_path / "real" / "made.json").read_text() == "made"
    assert sorted(p.name for p in (tmp_path / "real").iterdir()) == ["made.json", "target.json"]


def test_a_dangling_result_link_with_no_folder_is_refused_before_the_work(tmp_path, monkeypatch):
    """A5: render --out (and --record) to a link to nowhere/x.png wrote a file in the
    link's place; the folder checked was the link's, not its target's."""
    from neurovm.out_paths import check_out_file, check_written_files

    _no_episode(monkeypatch)
    link = tmp_path / "dangling.png"
    link.symlink_to(Path("nowhere") / "x.png")
    with pytest.raises(NeurovmError, match="cannot write: no folder .*nowhere"):
        check_out_file(link, (".png",))
    assert_one_line_error(*_ce(invoke("render", str(EXAMPLE), "--out", str(link))),
                          "cannot write: no folder")
    gif = tmp_path / "dangling.gif"
    gif.symlink_to(Path("nowhere") / "x.gif")
    assert_one_line_error(*_ce(invoke("solve", str(EXAMPLE), "--sim", "pybullet",
                                      "--record", str(gif))), "cannot write: no folder")
    assert link.is_symlink() and gif.is_symlink() and not (tmp_path / "nowhere").exists()
    # a run folder's file: refused with the folder's other checks, before the run
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "summary.json").symlink_to(tmp_path / "nowhere" / "s.json")
    with pytest.raises(NeurovmError, match="a symbolic link to .*whose folder does not exist"):
        check_written_files(tmp_path / "run", ("summary.json",))


# --------------------------------------------------------------------------- A12: a real probe


def _unwritable(monkeypatch, folder: Path) -> None:
    """``folder`` as root meets a read-only mount: os.access says yes, making a file fails."""
    real = tempfile.mkstemp

    def mkstemp(*a, dir=None, **k):
        if dir is not None and Path(dir).resolve() == folder.resolve():
            raise PermissionError(13, "Permission denied")
        return real(*a, dir=dir, **k)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(os, "access", lambda *a, **k: True)  # (root's answer)


def test_an_unwritable_record_folder_is_found_before_the_episode(tmp_path, monkeypatch):
    """A12: os.access is true for root, so solve --record ran the whole episode first."""
    from neurovm.out_paths import check_out_file

    _unwritable(monkeypatch, tmp_path)
    with pytest.raises(NeurovmError, match="is not writable"):
        check_out_file(tmp_path / "a.gif", (".gif",), "--record")
    _no_episode(monkeypatch)
    line = assert_one_line_error(*_ce(invoke("solve", str(EXAMPLE), "--sim", "pybullet",
                                             "--record", str(tmp_path / "a.gif"))),
                                 "is not writable")
    assert "--record" in line
    assert_one_line_error(*_ce(invoke("render", str(EXAMPLE), "--out", str(tmp_path / "a.png"))),
                          "--out", "is not writable")
    assert list(tmp_path.iterdir()) == []  # the probe leaves nothing


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_a_proc_folder_is_not_writable_for_root_either():
    from neurovm.out_paths import check_out_file

    with pytest.raises(NeurovmError, match="is not writable"):
        check_out_file("/proc/fuzz26.gif", (".gif",), "--record")


# --------------------------------------------------------------------------- A15: pictures


@pytest.mark.parametrize(("cmd", "folder", "args"), [
    ("train", "figures/fig10a_reward_distance.png", ["train", *TRAIN, "--iterations", "1"]),
    ("train --repeats", "figures/fig14_repeats.png",
     ["train", *TRAIN, "--iterations", "1", "--repeats", "2"]),
    ("validate", "figures/fig9a_symbolic_distance.png",
     ["validate", "--blocks", "2", "--trials", "1", "--workers", "1"]),
    ("survey", "gallery/00000-0-displaced.gif", ["survey", *SURVEY]),
])
def test_a_folder_where_a_picture_goes_is_refused_before_the_work(tmp_path, cmd, folder, args):
    """A15: found after the iterations or trials were written (survey: exit 0, the folder
    listed as the GIF); refused now before anything is written."""
    out = tmp_path / "run"
    (out / folder).mkdir(parents=True)
    assert_one_line_error(*_ce(invoke(*args, "--out", str(out))), folder,
                          "is a folder where this run writes its own")
    made = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    assert made == sorted([folder.split("/")[0], folder]), made


# --------------------------------------------------------------------------- A6: the gallery


def test_remove_unlisted_keeps_the_listed_pictures_and_the_users_files(tmp_path):
    from neurovm.experiments.survey_figures import remove_unlisted

    gallery = tmp_path / "gallery"
    gallery.mkdir()
    names = ["00000-0-displaced.gif", "00000-0-displaced.png", "00001-1-unstable-release.gif",
             "00001-1-unstable-release.png", "tuned-00002-0-other.png", "mine.png",
             "00003-0-displaced.gif.bak", "notes.txt"]
    for n in names:
        (gallery / n).write_text(n)
    (gallery / "00004-0-knocked.gif").mkdir()  # a folder: never removed
    summary = {"gallery": [{"gif": "gallery/00000-0-displaced.gif",
                            "png": "gallery/00000-0-displaced.png"}], "gallery_tuned": []}
    remove_unlisted(tmp_path, summary)
    assert sorted(p.name for p in gallery.iterdir()) == sorted(
        ["00000-0-displaced.gif", "00000-0-displaced.png", "mine.png",
         "00003-0-displaced.gif.bak", "notes.txt", "00004-0-knocked.gif"])


def test_a_survey_rerun_removes_the_pictures_it_no_longer_lists(tmp_path):
    """A6: a rerun with a smaller --gallery left the earlier run's pictures in gallery/."""
    out = tmp_path / "s"
    code, _, err = invoke("survey", *SURVEY, "--out", str(out))
    assert code == 0, err
    (out / "gallery").mkdir(exist_ok=True)
    for n in ("00000-0-displaced.gif", "00000-0-displaced.png", "mine.png"):
        (out / "gallery" / n).write_text("an earlier run's")
    code, _, err = invoke("survey", *SURVEY, "--out", str(out))
    assert code == 0, err
    listed = json.loads((out / "survey.json").read_text())["gallery"]
    kept = sorted(p.name for p in (out / "gallery").iterdir())
    assert kept == sorted(["mine.png", *(Path(e[k]).name for e in listed for k in ("gif", "png"))])


# --------------------------------------------------------------------------- A3: bases


@pytest.fixture(scope="module")
def checkpoint8(tmp_path_factory) -> Path:
    """A checkpoint of 8 bases (its compiled weights, iteration 0: no physics to train)."""
    from neurovm.experiments.checkpoint import new_state, save_checkpoint
    from neurovm.experiments.train import network
    from neurovm.experiments.train_config import TrainConfig

    cfg = TrainConfig(iterations=1, problems=1, episodes=3, blocks=(2,), bases=8,
                      trainable=("ik",), heldout_problems=0)
    path = tmp_path_factory.mktemp("ckpt8") / "checkpoint.pt"
    save_checkpoint(path, new_state(cfg, network(cfg.bases, cfg.dtype)))
    return path


class _Checked(Exception):
    """Every check before the survey's work passed."""


def test_survey_checks_the_blocks_against_the_checkpoints_bases(tmp_path, checkpoint8,
                                                                monkeypatch):
    """A3: --blocks 8 with an 8-base checkpoint was refused as not fitting 7 bases."""
    from neurovm.experiments import survey
    from neurovm.experiments.survey import SurveyConfig, run_survey

    def checked(*a, **k):
        raise _Checked

    monkeypatch.setattr(survey, "make_out_dir", checked)
    cfg = SurveyConfig(problems=1, blocks=(8,), checkpoint=str(checkpoint8), gallery=0)
    with pytest.raises(_Checked):
        run_survey(tmp_path / "s", cfg, workers=1)
    args = ["survey", "--problems", "1", "--blocks", "9", "--checkpoint", str(checkpoint8),
            "--gallery", "0", "--workers", "1", "--out", str(tmp_path / "s")]
    assert_one_line_error(*_ce(invoke(*args)), "does not fit 8 bases (the checkpoint's)")
    assert not (tmp_path / "s").exists()


def test_a_folder_where_a_survey_figure_goes_is_refused_before_the_work(tmp_path, checkpoint8):
    """A15: with a checkpoint, Figures 11-13 go in the survey's folder."""
    out = tmp_path / "s"
    (out / "fig13_failure_types.png").mkdir(parents=True)
    args = ["survey", *SURVEY, "--checkpoint", str(checkpoint8), "--out", str(out)]
    assert_one_line_error(*_ce(invoke(*args)), "fig13_failure_types.png is a folder")
    assert sorted(p.name for p in out.iterdir()) == ["fig13_failure_types.png"]
    shutil.rmtree(out)
