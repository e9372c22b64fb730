"""bench32: the benchmark scripts under benchmarks/ refuse bad arguments in one line, exit 2.

Each case runs a script as its usage line does (``python benchmarks/X.py ...``, the source
tree on PYTHONPATH) with an argument that is missing, malformed, zero or unknown to the
library, and checks the exit status 2, no traceback and one line on stderr naming the
problem. Every case stops before any episode runs, so the file takes seconds a case.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from clihelp import ROOT

BENCH = ROOT / "benchmarks"


def run_script(name: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run([sys.executable, str(BENCH / name), *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout, check=False)


def error_lines(out: subprocess.CompletedProcess) -> list[str]:
    """stderr without argparse's usage lines and PyBullet's banner."""
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    return [ln for ln in lines if not ln.startswith(("usage:", " ", "pybullet build time"))]


def assert_one_line(out: subprocess.CompletedProcess, *words: str) -> str:
    assert "Traceback" not in out.stderr, out.stderr[-2000:]
    assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
    lines = error_lines(out)
    assert len(lines) == 1, lines
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# X1: positional arguments read as sys.argv[i] / int(sys.argv[i]): IndexError or ValueError
POSITIONAL = [
    ("grip_projection.py", (), "CHECKPOINT"),
    ("grip_projection.py", ("ck.pt", "many"), "PROBLEMS"),
    ("ik_group_attribution.py", (), "CHECKPOINT"),
    ("ik_group_attribution.py", ("ck.pt", "x"), "PROBLEMS"),
    ("ik_joint_attribution.py", (), "CHECKPOINT"),
    ("noisy_failures.py", ("ck.pt", "4"), "K"),
    ("squeeze_scan.py", (), "CHECKPOINT"),
    ("squeeze_scan.py", ("ck.pt", "4", "two"), "K"),
    ("maximal_coordinates.py", ("six",), "PROBLEMS"),
    ("wide_arc_outcomes.py", ("abc",), "N"),
    ("wide_arc_outcomes.py", ("2", "7,x"), "BASES"),
    ("compile_scaling.py", ("1k",), "LENGTH"),
    ("compile_scaling.py", ("0",), "LENGTH"),
    ("episode_outcomes_vs_commit.py", ("ten",), "N"),
    ("episode_outcomes_vs_commit.py", ("1", "default", "xvm"), "MACHINE"),
    ("outcome_table.py", (), "result files"),
    ("outcome_table.py", ("benchmarks/README.md",), "not a pose_outcomes.py result"),
    ("outcome_table.py", ("benchmarks/results/gradient_signal.json",), "not a pose_outcomes"),
]


@pytest.mark.parametrize(("script", "args", "word"), POSITIONAL,
                         ids=[f"{s}-{'-'.join(a) or 'none'}" for s, a, _ in POSITIONAL])
def test_positional_arguments_refused_in_one_line(script, args, word):
    assert_one_line(run_script(script, *args), word)


def test_outcome_table_prints_no_header_before_refusing_a_missing_file(tmp_path):
    out = run_script("outcome_table.py", str(tmp_path / "none.json"))
    assert_one_line(out, "none.json")
    assert out.stdout == ""


# X2: the library's own one-line refusals (NeurovmError) escaped as tracebacks
LIBRARY = [
    ("es_signal.py", ("--problems", "2", "--world", "bogus"), "unknown preset"),
    ("gradient_signal.py", ("--problems", "2", "--world", "bogus"), "unknown preset"),
    ("episode_outcomes_vs_commit.py", ("1", "bogus"), "unknown preset"),
    ("pose_outcomes.py", ("--problems", "5", "--before", "bogus", "--after", "short"),
     "unknown pose method"),
    ("penalty_split.py", ("no-such.pt",), "no such checkpoint"),
    ("tuned_attribution.py", ("no-such.pt",), "no such checkpoint"),
    ("grip_projection.py", ("no-such.pt", "2"), "no such checkpoint"),
    ("ik_group_attribution.py", ("no-such.pt", "2"), "no such checkpoint"),
    ("longer_training.py", ("no-such-a", "no-such-b"), "no such folder"),
    ("weight_average.py", ("no-such-a", "no-such-b"), "no such folder"),
]


@pytest.mark.parametrize(("script", "args", "word"), LIBRARY,
                         ids=[f"{s}-{a[-1]}" for s, a, _ in LIBRARY])
def test_library_refusals_reach_the_user_in_one_line(script, args, word):
    assert_one_line(run_script(script, *args), word)


# X3: a count of 0 (or less) ran into ZeroDivisionError or a refusal deep inside
ZERO = [
    ("pose_outcomes.py", ("--problems", "0")),
    ("fast_physics_outcomes.py", ("--problems", "0")),
    ("gradient_signal.py", ("--problems", "0")),
    ("es_signal.py", ("--problems", "0")),
    ("physics_step_cost.py", ("--problems", "0")),
    ("penalty_split.py", ("x.pt", "--problems", "-3")),
    ("calibrate_world.py", ("--problems", "0", "--out", "unused")),
    ("calibrate_world.py", ("--chunk", "0", "--out", "unused")),
]


@pytest.mark.parametrize(("script", "args"), ZERO, ids=[f"{s}-{'-'.join(a)}" for s, a in ZERO])
def test_counts_below_one_are_refused_before_running(script, args, tmp_path):
    assert_one_line(run_script(script, *args), "must be at least")  # 2 for the U-statistics
    assert not (ROOT / "unused").exists()


def test_motion_speed_refuses_arguments_it_does_not_take():
    # X4: it took none and silently ignored any, running the whole benchmark
    out = run_script("motion_speed.py", "--problems", "2", timeout=60)
    assert_one_line(out, "unrecognized arguments")
    assert out.stdout == ""


def load_benchmark(name: str, monkeypatch):
    import importlib

    monkeypatch.syspath_prepend(str(BENCH))
    monkeypatch.delitem(sys.modules, name, raising=False)
    return importlib.import_module(name)


def test_pose_outcomes_paired_interval_uses_the_t_table_for_few_problems(monkeypatch):
    # X5: the Cornish-Fisher series alone gave t(1) = 9.71 (12.71) and t(2) = 4.17 (4.30),
    # so the paired 95 % interval of a short run was too narrow
    po = load_benchmark("pose_outcomes", monkeypatch)
    two = po.paired([0.0, 0.0], [1.0, 3.0])  # d = 1, 3: mean 2, standard error 1
    assert two["ci95"] == pytest.approx([2 - 12.706, 2 + 12.706])
    three = po.paired([0.0, 0.0, 0.0], [1.0, 2.0, 3.0])  # mean 2, standard error 1/sqrt(3)
    assert three["ci95"][1] - 2 == pytest.approx(4.303 / 3**0.5)


def test_pose_outcomes_prints_strict_json_for_one_problem():
    # X6: one problem gave "stderr": NaN and "ci95": [-Infinity, Infinity] (not JSON)
    import json

    out = run_script("pose_outcomes.py", "--problems", "1", "--workers", "1", "--machines",
                     "rvm", "--before", "exact", "--after", "short")
    assert out.returncode == 0, out.stderr[-2000:]

    def refuse(constant):
        raise AssertionError(f"{constant} in the output")

    report = json.loads(out.stdout, parse_constant=refuse)
    assert report["rvm"]["exact"]["stderr"] is None
    assert report["rvm"]["vs_before_short"]["paired_penalty"]["ci95"] == [None, None]
    assert "RuntimeWarning" not in out.stderr


@pytest.mark.parametrize("repeats", ["0", "-2"])
def test_sim_bench_refuses_repeats_below_one_in_one_line(repeats):
    # X8: --repeats 0 built every scene and then failed in max() of nothing (a traceback)
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run([sys.executable, "-m", "neurovm.sim.bench", "--repeats", repeats],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
                         check=False)
    assert_one_line(out, "--repeats")


@pytest.mark.parametrize("repeats", [0, -1, 1.5, True, "3"])
def test_physics_figures_refuses_repeats_that_are_no_positive_whole_number(repeats):
    from neurovm.sim.bench import physics_figures

    with pytest.raises(ValueError, match="repeats must be a whole number of at least 1"):
        physics_figures(repeats)


CHECKPOINT = "benchmarks/results/tuning/vpg-fanin/repeat-0/checkpoint.pt"
RUNS = ("benchmarks/results/tuning/vpg-fanin", "benchmarks/results/tuning/vpg-fanin-128")


@pytest.mark.parametrize("script", ["tuned_attribution.py", "penalty_split.py"])
def test_out_in_a_missing_folder_is_refused_before_any_episode(script, tmp_path):
    # X9: the folder was found missing only when the result was written, after the whole run
    out = run_script(script, CHECKPOINT, "--problems", "2", "--out",
                     str(tmp_path / "missing" / "r.json"), timeout=300)
    assert_one_line(out, "no such folder")
    assert out.stdout == ""


def test_longer_training_out_is_written_whole_and_a_folder_refused(tmp_path):
    out = run_script("longer_training.py", *RUNS, "--out", str(tmp_path))
    assert_one_line(out, "is a folder")
    target = tmp_path / "longer.json"
    ok = run_script("longer_training.py", *RUNS, "--out", str(target))
    assert ok.returncode == 0, ok.stderr[-2000:]
    committed = (ROOT / "benchmarks/results/longer_training_vpg_fanin.json").read_text()
    import json

    assert json.loads(target.read_text()) == json.loads(committed)
    assert [p.name for p in tmp_path.iterdir()] == ["longer.json"]  # no temporary left


def test_every_committed_result_file_is_named_in_a_readme():
    # X7: twelve files under benchmarks/results/ were named in no README
    import fnmatch
    import re

    docs = (ROOT / "README.md").read_text(encoding="utf-8") + (
        BENCH / "README.md").read_text(encoding="utf-8")
    patterns = []
    for p in re.findall(r"([\w.*{},\-]+\.json)", docs):  # with or without results/
        m = re.fullmatch(r"(.*)\{([^}]*)\}(.*)", p)
        patterns += [m.group(1) + part + m.group(3) for part in m.group(2).split(",")] if m else [p]
    unnamed = [f.name for f in sorted((BENCH / "results").glob("*.json"))
               if not any(fnmatch.fnmatch(f.name, p) for p in patterns)]
    assert unnamed == []


def test_ik_group_attribution_of_one_problem_prints_null_intervals():
    # X10: one held-out problem has no interval, and round(None) ended the run in a TypeError
    import json

    out = run_script("ik_group_attribution.py", CHECKPOINT, "1", timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    report = json.loads(out.stdout)
    text = json.dumps(report)
    assert "null" in text and "NaN" not in text


@pytest.mark.parametrize("script", ["noisy_failures.py", "squeeze_scan.py"])
def test_noisy_scripts_refuse_zero_noisy_episodes(script):
    # X10: K = 0 left nothing to count (a ZeroDivisionError or NaN after the episodes)
    assert_one_line(run_script(script, CHECKPOINT, "1", "0", timeout=300), "K must be at least 1")


def test_fast_physics_outcomes_prints_strict_json_for_one_problem():
    # X6 too: one problem gave "stderr": NaN
    import json

    out = run_script("fast_physics_outcomes.py", "--problems", "1", "--workers", "1")
    assert out.returncode == 0, out.stderr[-2000:]

    def refuse(constant):
        raise AssertionError(f"{constant} in the output")

    report = json.loads(out.stdout, parse_constant=refuse)
    assert report["fast"]["stderr"] is None and report["problems"] == 1


@pytest.mark.parametrize("script", ["gradient_signal.py", "es_signal.py"])
def test_gradient_signal_scripts_need_two_problems(script):
    # X11: the U-statistics over pairs of problems divided by P (P - 1) = 0: NaN in the JSON
    out = run_script(script, "--problems", "1")
    assert_one_line(out, "--problems", "at least 2")
    assert out.stdout == ""


@pytest.mark.parametrize(("blocks", "word"), [("3-x", "integer"), ("3,5", "integer"),
                                              ("7-3", "range is empty")])
def test_calibrate_world_refuses_a_bad_blocks_range_before_making_out(blocks, word, tmp_path):
    # X12: 3-x and 3,5 were ValueError tracebacks; 7-3 ran no trial and printed
    # "all_nvm_within_50pct": true
    out = run_script("calibrate_world.py", "--blocks", blocks, "--problems", "1", "--machines",
                     "rvm", "--workers", "1", "--out", str(tmp_path / "cal"))
    assert_one_line(out, "--blocks", word)
    assert not (tmp_path / "cal").exists()


def test_calibrate_world_refuses_unknown_machines_with_status_2_and_no_folder(tmp_path):
    # X12: exit status 1, after --out had been made
    out = run_script("calibrate_world.py", "--machines", "foo", "--out", str(tmp_path / "cal"))
    assert_one_line(out, "--machines")
    assert not (tmp_path / "cal").exists()


def test_calibrate_world_refuses_another_seeds_folder_with_status_2(tmp_path):
    # X12: "holds trials of another --world or --seed" exited 1
    args = ("--problems", "1", "--blocks", "3", "--machines", "rvm", "--workers", "1",
            "--out", str(tmp_path / "cal"))
    first = run_script("calibrate_world.py", *args)
    assert first.returncode == 0, first.stderr[-2000:]
    assert_one_line(run_script("calibrate_world.py", *args, "--seed", "1"), "another --world")


X13 = [
    ("pose_outcomes.py", ("--problems", "1", "--machines", "foo"), "--machines"),
    ("pose_outcomes.py", ("--problems", "1", "--machines", "rvm", "--after", "exact+bogus"),
     "unknown option"),
    ("gradient_signal.py", ("--problems", "2", "--epsilon", "0"), "--epsilon"),
    ("es_signal.py", ("--problems", "2", "--sigma", "0"), "--sigma"),
    ("es_signal.py", ("--problems", "2", "--epsilon", "nan"), "--epsilon"),
    ("penalty_split.py", (CHECKPOINT, "--problems", "1", "--noisy", "-1"), "--noisy"),
    ("tuned_attribution.py", (CHECKPOINT, "--problems", "2", "--noisy", "-1"), "--noisy"),
    ("tuned_attribution.py", (CHECKPOINT, "--problems", "2", "--only", "bogus"),
     "unknown variant 'bogus'"),
    ("tuned_attribution.py", (CHECKPOINT, "--problems", "2", "--scales", "x"), "--scales"),
    ("weight_average.py", (*RUNS, "--seeds", "x"), "--seeds"),
]


@pytest.mark.parametrize(("script", "args", "word"), X13,
                         ids=[f"{s}-{'-'.join(a[-2:])}" for s, a, _ in X13])
def test_other_options_are_checked_before_running(script, args, word):
    # X13: exit 1 (pose_outcomes), a traceback (gradient_signal, tuned_attribution), NaN in
    # the JSON (es_signal --sigma 0, --noisy -1) or an empty result with exit 0 (weight_average)
    out = run_script(script, *args, timeout=300)
    assert_one_line(out, word)
    assert out.stdout == ""


@pytest.mark.parametrize(("script", "sets"), [("noisy_failures.py", "W0,bogus"),
                                              ("squeeze_scan.py", "-0.4,c-x")])
def test_squeeze_steps_are_checked_before_any_episode(script, sets):
    # X14: a step that is no number was a float() traceback in a worker, after W(0) had run
    out = run_script(script, CHECKPOINT, "1", "1", sets, "1", timeout=300)
    assert_one_line(out, "is not S, cS, zD or oS")
    assert out.stdout == ""


def test_squeeze_scan_prints_strict_json_when_w0_has_no_noisy_failure():
    # X14: noisy_distance_change divided by W(0)'s noisy distance, 0 here: NaN in the JSON
    import json

    out = run_script("squeeze_scan.py", CHECKPOINT, "1", "1", "-0.4", "1", timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]

    def refuse(constant):
        raise AssertionError(f"{constant} in the output")

    report = json.loads(out.stdout, parse_constant=refuse)
    assert report["W(0)"]["noisy_distance"] == 0
    assert "RuntimeWarning" not in out.stderr


def test_tuned_attribution_needs_two_problems():
    # X15: one problem has no paired interval; the table's format of None was a TypeError
    # after every variant's episodes had run
    out = run_script("tuned_attribution.py", CHECKPOINT, "--problems", "1", "--only", "only ik")
    assert_one_line(out, "--problems", "at least 2")
    assert out.stdout == ""
