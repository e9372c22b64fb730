"""Held-out campaign validate32: the validation experiment (`neurovm validate`, paper §4.1)
against an independent recount.

X1: run_validation took numpy integers (and a progress that is not callable, a resume that
    is not a bool) through its up-front checks, then failed after the work had started.
X2: the first trial of each worker process timed one-time set-up (the pose table, the NVM's
    build, torch's import on Ray) as its episodes' seconds.
"""

from __future__ import annotations

import functools
import json
import time

import numpy as np
import pytest

from neurovm.experiments.validate import run_trial, run_validation, trial_problem


def test_x1_numpy_integers_are_the_counts_they_hold(tmp_path):
    """X1: seed=np.int64(3) ran a trial, then its record was not JSON (no line, no summary);
    trials=np.int64(1) ran every trial and failed at the summary; blocks=[np.int64(2)]
    was 'distinct block counts expected'. They are now the plain ints they hold."""
    out = tmp_path / "v"
    summary = run_validation(out, [np.int64(2)], np.int64(1), np.int64(3), np.int64(1))
    assert summary["blocks"] == [2] and summary["trials_per_block_count"] == 1
    assert summary["seed"] == 3 and summary["workers"] == 1
    assert summary["overall"]["completed"] == 1
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    (line,) = (out / "trials.jsonl").read_text().splitlines()
    rec = json.loads(line)
    assert (rec["blocks"], rec["index"], rec["seed"]) == (2, 0, 3)
    assert rec["problem"] == trial_problem(3, 2, 0).to_json()
    assert len(list((out / "figures").glob("*.png"))) == 6


@pytest.mark.parametrize(("kwargs", "needle"), [
    ({"progress": 5}, "progress must be a function"),
    ({"resume": "no"}, "resume must be True or False"),
    ({"resume": 1}, "resume must be True or False"),
    ({"out": None}, "out must be a folder name"),
    ({"out": 7}, "out must be a folder name"),
])
def test_x1_other_arguments_are_refused_before_any_work(tmp_path, kwargs, needle):
    """X1: progress=5 ran the first trial and wrote its line before "'int' object is not
    callable"; resume="no" resumed; out=None was pathlib's message. Each is now a
    TypeError naming the argument, and nothing is written."""
    args = {"out": tmp_path / "v", "blocks": [2], "trials": 1, "workers": 1, **kwargs}
    with pytest.raises(TypeError, match=needle):
        run_validation(**args)
    assert not list(tmp_path.iterdir())


def test_x2_a_process_first_trial_does_not_time_its_set_up(monkeypatch):
    """X2: a fresh worker's first trial timed the NVM's build (torch's import with it: on
    Ray 2.5 s of a 0.2 s NVM episode, "NVM 99 ticks/s with physics" against the RVM's 620)
    and the pose table's load as episode seconds. Here both are made slow (3 s each, on
    first use, as a cold process's are); the episodes' seconds do not hold them."""
    from neurovm.episode import machine
    from neurovm.sim import ik

    def slow_once(real):
        @functools.cache
        def slow(*args):
            time.sleep(3.0)
            return real(*args)
        return slow

    monkeypatch.setattr(machine, "_restack_nvm", slow_once(machine._restack_nvm))
    monkeypatch.setattr(ik, "_cached_table", slow_once(ik._cached_table))
    rec = run_trial(0, 2, 0, trial_problem(0, 2, 0).to_json())
    assert rec["traces_equal"] and rec["ticks_equal"]
    assert rec["nvm_seconds"] < 2.5, rec["nvm_seconds"]
    assert rec["rvm_seconds"] < 2.5, rec["rvm_seconds"]
    assert rec["trial_seconds"] >= 3.0  # (the set-up is the trial's, not an episode's)


@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_x3_a_trials_file_that_is_no_file_is_refused_without_resume(tmp_path, kind):
    """X3: without --resume a FIFO in place of trials.jsonl was opened to append records
    and waited on for ever (for a reader); a folder there "already holds trials: use
    --resume". Both are now refused in one line, exit 2, before any work."""
    import os
    import subprocess
    import sys

    out = tmp_path / "v"
    out.mkdir()
    if kind == "fifo":
        os.mkfifo(out / "trials.jsonl")
    else:
        (out / "trials.jsonl").mkdir()
    try:
        p = subprocess.run([sys.executable, "-m", "neurovm.cli", "validate", "--blocks", "2",
                            "--trials", "1", "--workers", "1", "--out", str(out)],
                           check=False, capture_output=True, text=True, timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail("validate waited on the trials file")
    assert p.returncode == 2, p.stderr[-500:]
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "trials.jsonl" in err[0], err
    assert ("is not a regular file" if kind == "fifo" else "is a folder") in err[0]
    assert "already holds trials" not in err[0]
    assert sorted(q.name for q in out.iterdir()) == ["trials.jsonl"]


def _placed_states(blocks: int, bases: int = 7, height: int = 3) -> dict[tuple, float]:
    """Every placement the paper's sampler makes (block n's tower, in block order) with its
    probability: each block on a tower chosen uniformly among those not yet full."""
    from collections import Counter

    out = {(): 1.0}
    for _ in range(blocks):
        grown: dict[tuple, float] = {}
        for placed, p in out.items():
            heights = Counter(placed)
            free = [k for k in range(bases) if heights[k] < height]
            for k in free:
                grown[placed + (k,)] = grown.get(placed + (k,), 0.0) + p / len(free)
        out = grown
    return out


def _pairs_of(placed: tuple) -> frozenset:
    top: dict[int, int] = {}
    pairs = set()
    for b, k in enumerate(placed):
        if k in top:
            pairs.add((top[k], b))
        top[k] = b
    return frozenset(pairs)


def test_x4_the_readme_says_how_much_distance_zero_leaves_out_of_distinct_pairs():
    """X4: the paper's "distinct start and goal states" is drawn as symbolic distance > 0,
    which the README did not say; of the pairs distinct as placed it leaves out 66 % at 3
    blocks. The README's figures are those an exact enumeration gives, and the sampler
    never draws a pair of distance 0."""
    import re
    from pathlib import Path

    from neurovm.blocks.distance import symbolic_distance

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    m = re.search(r"distinct as placed, it leaves out ([\d.]+) % at 3 blocks, ([\d.]+) % at 4, "
                  r"([\d.]+) % at 5", readme)
    assert m, "the README says what the distance > 0 condition leaves out"
    for blocks, quoted in zip((3, 4, 5), m.groups()):
        states = _placed_states(blocks)
        by_pairs: dict[frozenset, float] = {}
        for placed, p in states.items():
            by_pairs[_pairs_of(placed)] = by_pairs.get(_pairs_of(placed), 0.0) + p
        solved = sum(ps * sum(pg for g, pg in by_pairs.items() if g <= s)
                     for s, ps in by_pairs.items())  # start holds every goal pair
        same = sum(p * p for p in states.values())  # start and goal placed alike
        assert f"{100 * (solved - same) / (1 - same):.1f}" == quoted, blocks
    for i in range(300):
        p = trial_problem(0, 3, i)
        assert symbolic_distance(p.goal, p.start) > 0


def test_x6_a_run_two_levels_down_is_found_before_anything_is_written(tmp_path):
    """X6: `validate --out D` with a validate run in D/a/b was taken (only D's own
    subfolders were looked at); afterwards that run's --resume was refused, as lying in a
    validate folder. A run at any depth below --out is now refused first, as one level
    down was, and nothing is written."""
    from clihelp import invoke

    out = tmp_path / "d"
    inner = out / "a" / "b"
    inner.mkdir(parents=True)
    (inner / "trials.jsonl").write_text("")
    code, _, err = invoke("validate", "--blocks", "2", "--trials", "1", "--workers", "1",
                          "--out", str(out))
    assert code == 2, err[-500:]
    assert len(err.strip().splitlines()) == 1
    assert "holds a/b, a `neurovm validate` folder" in err
    assert sorted(p.name for p in out.iterdir()) == ["a"]
