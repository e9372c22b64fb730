"""resume31: training runs stopped at run time and resumed. A resume that failed in its first
iteration had already rewritten config.json and started a TensorBoard file, and a resume of a
finished run left an empty one (R1); a kill after a checkpoint lost TensorBoard scalars that the
uninterrupted run logs (R2); the checkpoint saved torch's generator as each process had seeded it
at random (R3)."""

from __future__ import annotations

import json
import shutil
import warnings

import pytest

from clihelp import invoke

TINY = ("--problems", "1", "--episodes", "3", "--blocks", "2", "--bases", "2", "--seed", "3",
        "--heldout-problems", "1", "--heldout-noisy", "2", "--workers", "1")


def _config(out, **changes):
    from neurovm.experiments.train_config import TrainConfig

    doc = json.loads((out / "config.json").read_text())
    return TrainConfig.from_dict({**doc, **changes})


def _events(out) -> list[str]:
    return sorted(p.name for p in (out / "tensorboard").iterdir())


def _scalars(out) -> dict:
    """Every TensorBoard tag's steps, as TensorBoard shows them (purges applied)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        acc = EventAccumulator(str(out / "tensorboard"), size_guidance={"scalars": 0})
        acc.Reload()
    return {t: [e.step for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished two-iteration run with a held-out check after iteration 1 (seconds)."""
    out = tmp_path_factory.mktemp("resume31") / "run"
    code, _, err = invoke("train", "--iterations", "2", "--heldout-every", "1", *TINY,
                          "--out", str(out))
    assert code == 0, err
    return out


def test_a_resume_stopped_in_its_first_iteration_leaves_the_folder_as_it_was(
        finished, tmp_path, monkeypatch):
    """R1: config.json said the 9 iterations the stopped resume asked for (the folder's
    summary and checkpoint: 2), and tensorboard/ held a new event file."""
    from neurovm.experiments import train as train_mod

    out = tmp_path / "run"
    shutil.copytree(finished, out)
    before = (out / "config.json").read_bytes(), _events(out)

    def stopped(state):
        raise KeyboardInterrupt

    monkeypatch.setattr(train_mod, "train_iteration", stopped)
    with pytest.raises(KeyboardInterrupt):
        train_mod.train(_config(out, iterations=9, heldout_every=0), out, resume=True)
    assert ((out / "config.json").read_bytes(), _events(out)) == before


def test_a_resume_of_a_finished_run_starts_no_event_file(finished, tmp_path):
    """R1: every resume of a finished run added an empty TensorBoard event file."""
    out = tmp_path / "run"
    shutil.copytree(finished, out)
    before = _events(out)
    code, _, err = invoke("train", "--iterations", "2", "--heldout-every", "1", *TINY,
                          "--out", str(out), "--resume")
    assert code == 0, err
    assert _events(out) == before


def test_a_kill_after_the_checkpoint_loses_no_scalar(finished, tmp_path, monkeypatch):
    """R2: stopped after iteration 1's check and checkpoint, before its scalars, the resumed
    run's TensorBoard lacked the check's heldout/* and iteration 0's train/* was all it had
    of the run before (the writer purged from the checkpoint's iteration on)."""
    from neurovm.experiments import train as train_mod
    from neurovm.experiments.train_records import Scalars

    out = tmp_path / "run"
    real = Scalars.add

    def add(self, row):
        if row["iteration"] == 0:
            raise KeyboardInterrupt
        real(self, row)

    monkeypatch.setattr(Scalars, "add", add)
    with pytest.raises(KeyboardInterrupt):
        train_mod.train(_config(finished), out)
    assert (out / "heldout" / "iteration-1.json").is_file()
    monkeypatch.setattr(Scalars, "add", real)
    code, _, err = invoke("train", "--iterations", "2", "--heldout-every", "1", *TINY,
                          "--out", str(out), "--resume")
    assert code == 0, err
    want = _scalars(finished)
    assert "heldout/reward_difference" in want
    assert _scalars(out) == want


def test_the_checkpoint_saves_the_seeds_torch_state(finished):
    """R3: the checkpoint saved the process's torch generator, seeded at random by each
    process, so two runs of one seed (and a resumed run and the run it continues) wrote
    different checkpoints; now it is the state --seed gives."""
    import torch

    ckpt = torch.load(finished / "checkpoint.pt", weights_only=True)
    want = torch.Generator().manual_seed(3).get_state()
    assert torch.equal(ckpt["rng"]["torch"], want)


_STOP_AT_SUMMARY = """
import os, re, signal, sys
import neurovm.cli.experiments as experiments
real, pattern = experiments.say, re.compile(sys.argv[1])
def say(msg=""):
    if pattern.match(msg):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C as the summary is printed
    real(msg)
experiments.say = say
from neurovm.cli import main
main(sys.argv[2:])
"""


@pytest.mark.parametrize("pattern,command", [
    (r"\d+ trials? \(", ("validate", "--blocks", "2", "--trials", "1", "--workers", "1",
                         "--json")),
    (r"written to ", ("survey", "--problems", "1", "--blocks", "2", "--gallery", "0",
                      "--workers", "1", "--json")),
    (r"\d+ iterations? in ", ("train", "--iterations", "1", *TINY)),
])
def test_a_ctrl_c_once_the_results_are_written_ends_the_command_as_it_would_have(
        tmp_path, pattern, command):
    """R4: README "stopping a run": a Ctrl-C once its results are written is ignored, the
    command ending as it would have. One while validate, survey or train printed its summary
    (every result file written) said "aborted", exit 130, and --json printed nothing."""
    import subprocess
    import sys

    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-c", _STOP_AT_SUMMARY, pattern, *command,
                        "--out", str(out)], check=False, capture_output=True, text=True,
                       timeout=240)
    assert (p.returncode, "aborted" in p.stderr) == (0, False), p.stderr[-300:]
    if "--json" in command:
        assert isinstance(json.loads(p.stdout), dict)


_STOP_AT_IMPORT = """
import os, sys
class Stop:
    def find_spec(self, name, path=None, target=None):
        if name == sys.argv[1]:
            os.kill(os.getpid(), 2)  # Ctrl-C as the command line imports it
        return None
sys.meta_path.insert(0, Stop())
from neurovm.cli import main
main(["validate", "--blocks", "2", "--trials", "1", "--out", sys.argv[2]])
"""


@pytest.mark.parametrize("module", ["signal", "enum", "click"])
def test_a_ctrl_c_in_the_first_imports_is_aborted_not_a_traceback(tmp_path, module):
    """R5: the loading handler (fuzz20 C1) was set only after `import signal`, which loads
    enum: a Ctrl-C in the command's first 30 ms was a KeyboardInterrupt traceback."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", _STOP_AT_IMPORT, module, str(tmp_path / "v")],
                       check=False, capture_output=True, text=True, timeout=120)
    assert (p.returncode, p.stderr) == (130, "aborted\n")
    assert not (tmp_path / "v").exists()


@pytest.mark.parametrize("left", ["", '{"index": 0, "blo'])
def test_a_survey_stopped_before_its_first_record_takes_other_settings(tmp_path, left):
    """R6: a survey stopped in its first seconds (survey_config.json written, no record in
    problems.jsonl, or a torn one) refused every rerun with other settings as "holds a
    survey with other settings": there was no survey to continue. A record there still
    keeps its settings."""
    out = tmp_path / "s"
    args = ("survey", "--problems", "1", "--gallery", "0", "--workers", "1", "--out", str(out))
    code, _, err = invoke(*args, "--blocks", "2")
    assert code == 0, err[-2000:]
    records = (out / "problems.jsonl").read_text()
    for name in ("survey.json", "table.md"):
        (out / name).unlink()
    (out / "problems.jsonl").write_text(left)
    code, _, err = invoke(*args, "--blocks", "3")
    assert code == 0, err[-2000:]
    assert json.loads((out / "survey_config.json").read_text())["blocks"] == [3]
    assert json.loads((out / "problems.jsonl").read_text())["blocks"] == 3
    (out / "problems.jsonl").write_text(records)
    code, _, err = invoke(*args, "--blocks", "2")
    assert code == 2 and "other settings (blocks)" in err, err
