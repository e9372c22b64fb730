"""`neurovm validate` end to end: files, summary figures, kill + --resume, bad flags."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from clihelp import assert_one_line_error, invoke, local_ray
from neurovm.experiments.plots import FIGURES
from neurovm.experiments.validate import TRIAL_FIELDS, trial_problem

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def neurovm(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "neurovm.cli", *args], check=False, capture_output=True,
                          text=True, timeout=timeout, env=ENV)


def lines(path: Path) -> list[dict]:
    data = path.read_text()
    assert data.endswith("\n")
    return [json.loads(line) for line in data.splitlines()]


def key(r: dict) -> tuple[int, int]:
    return r["blocks"], r["index"]


def essentials(r: dict) -> tuple:
    return (key(r), json.dumps(r["problem"], sort_keys=True), r["rvm_ticks"], r["nvm_ticks"],
            r["rvm_symbolic_distance"], r["nvm_symbolic_distance"], r["traces_equal"])


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("validate") / "run"
    p = neurovm("validate", "--blocks", "3-4", "--trials", "2", "--workers", "2", "--seed", "5",
                "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    return out, p


def test_tiny_run_files(tiny_run):
    out, p = tiny_run
    recs = lines(out / "trials.jsonl")
    assert len(recs) == 4
    assert sorted(key(r) for r in recs) == [(3, 0), (3, 1), (4, 0), (4, 1)]
    for r in recs:
        assert set(TRIAL_FIELDS) <= set(r), set(TRIAL_FIELDS) - set(r)
        assert r["error"] is None
        assert r["seed"] == 5
        assert r["problem"] == trial_problem(5, r["blocks"], r["index"]).to_json()
        assert r["ticks_equal"] is True and r["rvm_ticks"] == r["nvm_ticks"] > 0
        assert r["traces_equal"] is True and r["trace_divergence"] is None
        assert r["rvm_physics_steps"] > 0 and r["nvm_physics_steps"] > 0
        assert r["nvm_network_seconds"] <= r["nvm_seconds"]
        assert len(r["nvm_penalties"]) > 0
        assert math.isclose(sum(r["nvm_penalties"]), r["nvm_movement_penalty"], rel_tol=1e-2,
                            abs_tol=1e-6)
    # the summary on stdout is summary.json
    summary = json.loads((out / "summary.json").read_text())
    assert json.loads(p.stdout) == summary
    assert "trials" in p.stderr  # the human paragraph goes to stderr
    for name in FIGURES:
        png = out / "figures" / f"{name}.png"
        assert png.read_bytes()[:8] == PNG_MAGIC, name
        assert png.stat().st_size > 1000
    assert not [f for f in os.listdir(out) if f.endswith(".tmp")]


def test_a_ray_cluster_runs_the_same_trials(tiny_run, tmp_path):
    """--backend ray --address: a Ray cluster this test starts, reached by its address from
    another process; each trial's record is the local backend's (ticks, traces, distances)."""
    out = tmp_path / "ray"
    with local_ray(num_cpus=1) as address:
        p = neurovm("validate", "--blocks", "3-4", "--trials", "1", "--seed", "5",
                    "--backend", "ray", "--address", address, "--out", str(out), "--json",
                    timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    local = {key(r): r for r in lines(tiny_run[0] / "trials.jsonl")}
    recs = lines(out / "trials.jsonl")
    assert sorted(key(r) for r in recs) == [(3, 0), (4, 0)]
    for r in recs:
        assert r["error"] is None
        assert essentials(r) == essentials(local[key(r)])
        for f in ("rvm_physics_steps", "nvm_physics_steps", "nvm_movement_penalty"):
            assert r[f] == local[key(r)][f], f
    summary = json.loads(p.stdout)
    assert summary["overall"]["ticks_equal"] == 2
    # no --workers on Ray: one job per cluster CPU, not one per CPU of this machine
    assert summary["backend"] == "ray" and summary["workers"] is None
    assert "Ray, one job per cluster CPU" in p.stderr


def _se(xs):
    m = sum(xs) / len(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1) / len(xs))


def test_tiny_run_summary_recomputed(tiny_run):
    out, _ = tiny_run
    recs = lines(out / "trials.jsonl")
    s = json.loads((out / "summary.json").read_text())
    assert s["seed"] == 5 and s["workers"] == 2 and s["blocks"] == [3, 4]
    assert s["backend"] == "local" and "2 workers" in tiny_run[1].stderr
    assert s["wall_seconds"] > 0 and s["missing"] == 0
    groups = {"3": [r for r in recs if r["blocks"] == 3], "4": [r for r in recs if r["blocks"] == 4],
              "overall": recs}
    for name, rs in groups.items():
        g = s["overall"] if name == "overall" else s["by_blocks"][name]
        assert g["trials"] == g["completed"] == len(rs)
        assert g["errors"] == 0
        assert g["ticks_equal"] == g["traces_equal"] == len(rs)
        for m in ("rvm", "nvm"):
            ticks = [r[f"{m}_ticks"] for r in rs]
            dist = [r[f"{m}_symbolic_distance"] for r in rs]
            gm = g[m]
            assert gm["ticks_mean"] == pytest.approx(sum(ticks) / len(ticks))
            assert (gm["ticks_min"], gm["ticks_max"]) == (min(ticks), max(ticks))
            assert gm["clock_rate_hz"] == pytest.approx(
                sum(ticks) / sum(r[f"{m}_seconds"] for r in rs))
            assert gm["network_clock_rate_hz"] == pytest.approx(
                sum(ticks) / sum(r[f"{m}_network_seconds"] for r in rs))
            assert gm["symbolic_distance_mean"] == pytest.approx(sum(dist) / len(dist))
            assert gm["symbolic_distance_se"] == pytest.approx(_se(dist), abs=1e-12)
            assert gm["symbolic_error_fraction"] == pytest.approx(
                sum(d > 0 for d in dist) / len(dist))
            pen = [r[f"{m}_movement_penalty"] for r in rs]
            assert gm["movement_penalty_mean"] == pytest.approx(sum(pen) / len(pen))


def test_existing_run_needs_resume(tiny_run, capsys):
    from neurovm.cli import main

    out, _ = tiny_run
    before = (out / "trials.jsonl").read_bytes()
    with pytest.raises(SystemExit) as e:
        main(["validate", "--blocks", "3-4", "--trials", "2", "--seed", "5", "--out", str(out)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0], err
    assert (out / "trials.jsonl").read_bytes() == before


def test_kill_then_resume_equals_uninterrupted(tiny_run, tmp_path):
    """Kill a one-worker run after its first line, tear a line, resume with more trials:
    the trials equal those of the uninterrupted two-worker run with the same seed."""
    full, _ = tiny_run
    killed = tmp_path / "killed"
    trials = killed / "trials.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "neurovm.cli", "validate", "--blocks", "3-4",
                             "--trials", "1", "--workers", "1", "--seed", "5",
                             "--out", str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=ENV)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if trials.exists() and trials.read_bytes().count(b"\n") >= 1:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(30)
    assert trials.read_bytes().count(b"\n") >= 1
    with open(trials, "ab") as f:  # a torn write
        f.write(b'{"blocks": 4, "index": 0, "seed": 5, "probl')
    # a larger --trials on resume adds only the missing trials
    p = neurovm("validate", "--blocks", "3-4", "--trials", "2", "--workers", "1", "--seed", "5",
                "--out", str(killed), "--resume")
    assert p.returncode == 0, p.stderr
    resumed = lines(trials)
    assert sorted(key(r) for r in resumed) == [(3, 0), (3, 1), (4, 0), (4, 1)]  # no duplicates
    uninterrupted = lines(full / "trials.jsonl")
    assert sorted(map(essentials, resumed)) == sorted(map(essentials, uninterrupted))
    a = json.loads((killed / "summary.json").read_text())
    b = json.loads((full / "summary.json").read_text())
    assert a["overall"]["trials"] == b["overall"]["trials"] == 4
    for g in ("3", "4"):
        for m in ("rvm", "nvm"):
            for k in ("ticks_mean", "symbolic_distance_mean", "symbolic_distance_se"):
                assert a["by_blocks"][g][m][k] == b["by_blocks"][g][m][k]


# --------------------------------------------------------------------------- edited trials.jsonl


def _first(**fields):
    """An edit of a trials file's lines: ``fields`` set in its first record."""
    return lambda recs: [{**recs[0], **fields}, *recs[1:]]


def _without(name):
    return lambda recs: [{k: v for k, v in recs[0].items() if k != name}, *recs[1:]]


def _edited_copy(tiny_run, tmp_path: Path, edit) -> tuple[Path, list[str]]:
    """A copy of the tiny run whose trials.jsonl lines ``edit`` rewrote, and the arguments
    that resume it."""
    out = tmp_path / "edited"
    shutil.copytree(tiny_run[0], out)
    trials = out / "trials.jsonl"
    trials.write_text("".join(json.dumps(r) + "\n" for r in edit(lines(trials))))
    return out, ["validate", "--blocks", "3-4", "--trials", "2", "--seed", "5", "--workers", "1",
                 "--out", str(out), "--resume", "--json"]


def _strict_json(text: str):
    def refuse(name):
        raise AssertionError(f"{name} in a JSON file")
    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("edit, needle", [
    (lambda recs: [{**recs[0], "nvm_ticks": 999, "ticks_equal": False, "traces_equal": False,
                    "trace_divergence": {"tick": 1, "register": "ipt", "expected": "a",
                                         "got": "b"}}, *recs],
     (":2: trial (", "is recorded differently on line 1")),  # a conflicting copy, first
    # fuzz14 A1: fields that contradict each other or the trial's problem
    (lambda recs: [{**recs[0], "nvm_ticks": recs[0]["rvm_ticks"] + 1, "ticks_equal": False},
                   *recs[1:]], ":1: traces_equal is true for runs of different lengths"),
    (_first(nvm_symbolic_distance=7), ":1: nvm_symbolic_distance 7 exceeds the"),
    (_first(nvm_outcome="fault"), ":1: traces_equal is true for runs of different outcomes"),
    (_first(rvm_final=[["zz"], [], [], [], [], [], []]), "rvm_final is not a placement"),
    (_first(nvm_final=[]), "nvm_final is not a placement of the problem's blocks on its bases"),
    (_first(nvm_penalties=[9.0, 9.0]), "nvm_penalties add up to 18, not nvm_movement_penalty"),
    (_first(problem={"bases": 7}), ":1: problem must be a problem of"),
    (_first(nvm_symbolic_distance=math.nan), ":1: nvm_symbolic_distance must be an integer"),
    (_first(nvm_symbolic_distance=-5), ":1: nvm_symbolic_distance must be an integer from 0 to 7"),
    (_first(rvm_ticks=math.inf), ":1: rvm_ticks must be an integer from 0 to 100000, got inf"),
    (_first(rvm_ticks=None), "rvm_ticks must be an integer"),
    (_first(rvm_ticks=10**400), "rvm_ticks must be an integer"),
    (_first(blocks=3.9), "blocks must be an integer from 2 to 7, got 3.9"),
    (_first(index=True), "index must be an integer from 0 to 999999999999, got True"),
    (_first(seed="5"), "seed must be an integer"),
    (_first(ticks_equal="no"), "ticks_equal must be true or false, got 'no'"),
    (_first(ticks_equal=False), "ticks_equal contradicts rvm_ticks and nvm_ticks"),
    (_first(traces_equal=False), "traces_equal contradicts trace_divergence"),
    (_first(traces_equal=False, trace_divergence={"tick": 1}), "trace_divergence must be null"),
    (_first(traces_equal=False, trace_divergence={"tick": 10**6, "register": "ipt",
                                                  "expected": "a", "got": "b"}),
     "trace_divergence must be null or {tick, register, expected, got} with a tick of the runs"),
    (_first(nvm_final="garbage"), "nvm_final must be a list of towers, got 'garbage'"),
    (_first(nvm_outcome="won"), "nvm_outcome must be halt, fault or limit"),
    (_first(rvm_seconds=-1.0), "rvm_seconds must be a number from 0 to 1e12, got -1.0"),
    (_first(nvm_movement_penalty=math.nan), "nvm_movement_penalty must be a number"),
    # check14: every trial runs in PyBullet, so null beside a penalty list is an edit
    (_first(nvm_movement_penalty=None), "nvm_movement_penalty must be a number from 0 to"),
    (_first(rvm_movement_penalty=None), "rvm_movement_penalty must be a number from 0 to"),
    (_first(nvm_penalties=[0.1, "x"]), "nvm_penalties must be numbers from 0 to 1e12"),
    (_first(zzz=1), ":1: unknown field 'zzz'"),
    (_first(error="boom"), "unknown field 'nvm_final' (a failed trial's line holds no results)"),
    (_without("ticks_equal"), ":1: no field 'ticks_equal'"),
    # the goal pairs missed: each a goal pair of the problem, as many as the distance
    (_first(nvm_missing_pairs=[["b9", "b8"]]), ":1: nvm_missing_pairs must be goal pairs"),
    (_first(rvm_missing_pairs="b0"), ":1: rvm_missing_pairs must be goal pairs [below, above]"),
    (lambda recs: [{**recs[0], "nvm_missing_pairs": [_goal_pair(recs[0])]}, *recs[1:]],
     ":1: nvm_missing_pairs must be 0 distinct pairs (nvm_symbolic_distance), got 1"),
    (_without("rvm_missing_pairs"), ":1: no field 'rvm_missing_pairs'"),  # both or neither
    # fuzz16 A5: times and steps that contradict the episode they describe
    (lambda recs: [{**recs[0], "nvm_network_seconds": recs[0]["nvm_seconds"] + 1}, *recs[1:]],
     ":1: nvm_network_seconds exceed nvm_seconds"),
    (_first(nvm_physics_steps=1), ":1: nvm_physics_steps are fewer than its motions"),
])
def test_resume_refuses_an_edited_trial_record(tiny_run, tmp_path, edit, needle):
    """fuzz12 A3/B1: every field of a trial line is checked as this version writes it; a
    line that is not, or two different lines for one trial, is one line naming the file,
    line and field, exit 2, nothing rewritten."""
    out, args = _edited_copy(tiny_run, tmp_path, edit)
    before = {f: (out / f).read_bytes() for f in ("trials.jsonl", "summary.json")}
    needles = needle if isinstance(needle, tuple) else (needle,)
    assert_one_line_error(*_code_err(invoke(*args)), "trials.jsonl:", *needles)
    assert {f: (out / f).read_bytes() for f in before} == before


def _goal_pair(rec: dict) -> list[str]:
    return next([t[i], t[i + 1]] for t in rec["problem"]["goal"] for i in range(len(t) - 1))


def test_missing_pairs_give_the_distance_and_older_lines_resume(tiny_run, tmp_path):
    """Each episode's record names the goal pairs it missed (eq. 10), so its distance can be
    recomputed; a line written before these fields resumes as it is."""
    for r in lines(tiny_run[0] / "trials.jsonl"):
        for m in ("rvm", "nvm"):
            assert len(r[f"{m}_missing_pairs"]) == r[f"{m}_symbolic_distance"]
    older = lambda recs: [{k: v for k, v in r.items() if not k.endswith("_missing_pairs")}
                          for r in recs]
    missed = lambda recs: [{**recs[0], "nvm_symbolic_distance": 1,
                            "nvm_missing_pairs": [_goal_pair(recs[0])]}, *recs[1:]]
    for i, edit in enumerate((older, missed)):
        _, args = _edited_copy(tiny_run, tmp_path / str(i), edit)
        code, stdout, err = invoke(*args)
        assert code == 0, err
        assert json.loads(stdout)["trials_run"] == 0


def test_resume_keeps_an_exact_repeat_and_writes_strict_json(tiny_run, tmp_path):
    """A valid file resumes (an exact repeat of a line counts once); a figure that overflows
    (clock rates over 5e-324 s, a valid time) is null in summary.json, never Infinity."""
    out, args = _edited_copy(tiny_run, tmp_path, lambda recs: [*recs, recs[0]])
    code, stdout, err = invoke(*args)
    assert code == 0, err
    summary = _strict_json((out / "summary.json").read_text())
    assert _strict_json(stdout) == summary
    assert summary["overall"]["trials"] == summary["overall"]["ticks_equal"] == 4
    assert summary["trials_run"] == 0
    out, args = _edited_copy(tiny_run, tmp_path / "tiny",
                             lambda recs: [{**r, "rvm_network_seconds": 5e-324} for r in recs])
    code, stdout, err = invoke(*args)
    assert code == 0, err
    summary = _strict_json((out / "summary.json").read_text())
    assert _strict_json(stdout) == summary
    assert summary["overall"]["rvm"]["network_clock_rate_hz"] is None
    assert "Clock rates: RVM n/a ticks/s alone" in err


def _code_err(result):
    code, _, err = result
    return code, err


@pytest.mark.parametrize("flags, words", [
    (["--trials", "0"], "--trials"),
    (["--workers", "0"], "--workers"),
    (["--blocks", "1-3"], "--blocks"),
    (["--blocks", "3-8"], "--blocks"),
    (["--blocks", "x"], "--blocks"),
])
def test_bad_flags_exit_2_with_one_line(tmp_path, capsys, flags, words):
    from neurovm.cli import main

    with pytest.raises(SystemExit) as e:
        main(["validate", "--out", str(tmp_path / "o"), *flags])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
    assert not (tmp_path / "o" / "trials.jsonl").exists()


def test_problems_do_not_depend_on_run_size():
    assert trial_problem(0, 5, 3).to_json() == trial_problem(0, 5, 3).to_json()
    assert trial_problem(0, 5, 3).to_json() != trial_problem(1, 5, 3).to_json()
    assert trial_problem(0, 5, 3).num_blocks == 5


def test_a_resume_asking_for_fewer_trials_says_what_the_file_holds_besides(tiny_run, tmp_path):
    """fuzz14 B4: resumed with --blocks 3 --trials 1, the summary is of that one trial, and
    says (summary.json's `not_asked`, the printed line) that the file holds 3 trials more."""
    out, args = _edited_copy(tiny_run, tmp_path, lambda recs: recs)
    args[args.index("--blocks") + 1], args[args.index("--trials") + 1] = "3", "1"
    code, stdout, err = invoke(*args)
    assert code == 0, err
    s = json.loads(stdout)
    assert s["overall"]["trials"] == 1 and s["not_asked"] == 3 and s["trials_run"] == 0
    assert "1 trial (3 blocks, seed 5, 1 worker," in err and "0 new trials" in err
    assert "also holds 3 trials of other --blocks or --trials, not counted here" in err
    assert len(lines(out / "trials.jsonl")) == 4  # nothing dropped from the file


def test_a_symlinked_trials_file_is_not_appended_through(tiny_run, tmp_path):
    """fuzz16 B4: a trials.jsonl linking to another run's was appended to by --resume (the
    other folder's summary then stale, and its lock never taken): refused, nothing written."""
    out = tmp_path / "linked"
    out.mkdir()
    (out / "trials.jsonl").symlink_to(tiny_run[0] / "trials.jsonl")
    before = (tiny_run[0] / "trials.jsonl").read_bytes()
    assert_one_line_error(*_code_err(invoke(
        "validate", "--blocks", "3-4", "--trials", "3", "--seed", "5", "--workers", "1",
        "--out", str(out), "--resume")), "trials.jsonl: is a symbolic link")
    assert (tiny_run[0] / "trials.jsonl").read_bytes() == before


def test_a_symlinked_figures_folder_is_not_drawn_through(tiny_run, tmp_path):
    """fuzz18 B3: a figures/ that links to another run's was redrawn through by --resume (the
    other run's figures then of two trials, its summary of one). Refused, nothing changed."""
    other = tmp_path / "other"
    shutil.copytree(tiny_run[0], other)
    out = tmp_path / "linked"
    shutil.copytree(tiny_run[0], out)
    shutil.rmtree(out / "figures")
    (out / "figures").symlink_to(other / "figures")
    before = {p.name: p.read_bytes() for p in (other / "figures").iterdir()}
    assert_one_line_error(*_code_err(invoke(
        "validate", "--blocks", "3-4", "--trials", "3", "--seed", "5", "--workers", "1",
        "--out", str(out), "--resume")), "figures is a symbolic link")
    assert {p.name: p.read_bytes() for p in (other / "figures").iterdir()} == before


def test_a_hard_linked_trials_file_is_not_appended_to_or_cut(tiny_run, tmp_path):
    """fuzz17 B3: the fuzz16 B4 refusal held for symbolic links only; a hard link of another
    run's trials.jsonl was appended to (that run's file grew behind its summary, its lock
    never taken). Refused, and a torn last line there is not cut either."""
    other = tmp_path / "other"
    shutil.copytree(tiny_run[0], other)
    (other / "trials.jsonl").open("ab").write(b'{"torn')
    before = (other / "trials.jsonl").read_bytes()
    out = tmp_path / "linked"
    out.mkdir()
    os.link(other / "trials.jsonl", out / "trials.jsonl")
    assert_one_line_error(*_code_err(invoke(
        "validate", "--blocks", "3-4", "--trials", "3", "--seed", "5", "--workers", "1",
        "--out", str(out), "--resume")), "trials.jsonl: has other names (a hard link)")
    assert (other / "trials.jsonl").read_bytes() == before


def test_a_resume_sweeps_what_a_killed_write_left(tiny_run, tmp_path):
    """fuzz16 C7: `kill -9` during a figure's write left `.fig8a_ticks.png.<8>.png` behind,
    and no later run removed it. The run that holds the folder now does; other files stay."""
    out, args = _edited_copy(tiny_run, tmp_path, lambda recs: recs)
    stale = [out / "figures" / ".fig8a_ticks.png.neurovm-ab12cd_x.png",
             out / ".summary.json.neurovm-zz9yy8xx.tmp"]
    keep = [out / "figures" / "notes.txt", out / ".hidden",  # fuzz20 A2: a user's own, of the
            out / ".env.20240101.bak", out / "figures" / ".todo.20261224.md"]  # same shape
    for f in stale + keep:
        f.write_text("x")
    code, _, err = invoke(*args)
    assert code == 0, err
    assert not any(f.exists() for f in stale) and all(f.exists() for f in keep)


def test_a_trial_that_failed_to_run_is_run_again_on_resume(tiny_run, tmp_path):
    """fuzz17 B6: a trial recorded as failed to run (its job kept dying: a crash, a kill) was
    final: every --resume counted it as failed. It is run again now, its new line appended
    and counted; a failed line after a trial's complete one is still refused."""
    def failed(recs):
        r = recs[0]
        return [{k: r[k] for k in ("blocks", "index", "seed", "problem")} | {"error": "job 0: boom"},
                *recs[1:]]

    out, args = _edited_copy(tiny_run, tmp_path, failed)
    want = lines(tiny_run[0] / "trials.jsonl")
    code, stdout, err = invoke(*args)
    assert code == 0, err
    s = json.loads(stdout)
    assert s["overall"]["errors"] == 0 and s["trials_run"] == 1 and "1 new trial" in err
    got = lines(out / "trials.jsonl")
    def same(a, b):  # (but for the clocks)
        return {k: v for k, v in a.items() if "seconds" not in k} == {
            k: v for k, v in b.items() if "seconds" not in k}
    assert len(got) == len(want) + 1 and same(got[-1], want[0]) and got[0]["error"] == "job 0: boom"
    code, stdout, err = invoke(*args)  # nothing left to run
    assert code == 0 and json.loads(stdout)["trials_run"] == 0 and "0 new trials" in err
    (out / "trials.jsonl").open("a").write(json.dumps(failed(want)[0]) + "\n")
    assert_one_line_error(*_code_err(invoke(*args)), "is recorded differently on line")
