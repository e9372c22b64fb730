"""Held-out campaign cli33: the command line's consistency across commands and its
behaviour as a Unix tool (one family per section, X1, X2, ...)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from clihelp import assert_one_line_error, countdown_program, invoke

ROOT = Path(__file__).resolve().parents[1]
# ------------------------------------------------------------- X1: integer flags, one rule
# demo --blocks/--bases, render --width/--height and explain --top were click.IntRange, which
# takes what int() takes: `1_0` as 10 and other scripts' digits (`--top ١٠`), where --seed,
# --trials and every other integer flag refuse them (README: ASCII decimals only).

@pytest.mark.parametrize("flag,args", [
    ("--blocks", ["demo", "--sim", "none", "--bases", "3"]),
    ("--bases", ["demo", "--sim", "none", "--blocks", "2"]),
    ("--top", ["explain", "nowhere.pt"]),
    ("--width", ["render", "nowhere.json", "--out", "x.png"]),
    ("--height", ["render", "nowhere.json", "--out", "x.png"]),
])
@pytest.mark.parametrize("value", ["0_3", "\u0663", "\u0661\u0660\u0660"])
def test_x1_integer_flags_take_ascii_digits_only(flag, args, value):
    code, out, err = invoke(*args, flag, value)
    line = assert_one_line_error(code, err, f"'{flag}'", "is not an integer")
    assert out == "", line


@pytest.mark.parametrize("args,shown", [
    (["demo", "--blocks", "11"], "'--blocks': 11 is not in the range 2..10"),
    (["demo", "--bases", "1"], "'--bases': 1 is not in the range 2..10"),
    (["explain", "nowhere.pt", "--top", "101"], "'--top': 101 is not in the range 1..100"),
])
def test_x1_integer_range_messages_as_every_flag_words_them(args, shown):
    code, _, err = invoke(*args)
    assert_one_line_error(code, err, shown)


# ------------------------------------------------------------- X2: `-` is not standard input
# `neurovm run -` (a Unix tool's "read standard input") said "-: cannot read program: No such
# file or directory", as if the user had mistyped a name.

@pytest.mark.parametrize("args,what", [
    (["run", "-"], "program"),
    (["asm", "-"], "program"),
    (["solve", "-"], "problem"),
    (["compare", "-"], "problem"),
    (["trace", "-"], "problem"),
    (["render", "-", "--out", "x.png"], "problem"),
    (["evaluate", "-"], "checkpoint"),
    (["explain", "-"], "checkpoint"),
    (["survey", "--checkpoint", "-", "--out", "s"], "checkpoint"),
])
def test_x2_dash_is_named_as_standard_input(tmp_path, monkeypatch, args, what):
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke(*args)
    assert_one_line_error(code, err, "standard input", f"{what} file")
    assert "No such file" not in err
    assert list(tmp_path.iterdir()) == []  # (no --out folder made)


def test_x2_a_file_named_dash_is_still_read(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "-").write_text(countdown_program(64))
    code, out, err = invoke("run", "-", "--machine", "rvm", "--json")
    assert code == 0, err
    assert json.loads(out)["outcome"] == "halt"


# ------------------------------------------------------------- X3: an empty list, refused
# `train --trainable ''`, `evaluate --blocks ''` and `--world ''` are refused, but
# `--lr-per-connection ''` and `--freeze-keys ''` (an unset shell variable) started a whole
# training run with the defaults.

@pytest.mark.parametrize("flag,form", [("--lr-per-connection", "CONNECTION=RATE"),
                                       ("--freeze-keys", "CONNECTION=PATTERN")])
@pytest.mark.parametrize("value", ["", "  "])
def test_x3_an_empty_value_is_refused_as_trainables_is(tmp_path, flag, form, value):
    out = tmp_path / "run"
    code, _, err = invoke("train", "--iterations", "1", "--problems", "1", "--episodes", "3",
                          "--blocks", "2", "--bases", "2", "--heldout-problems", "0",
                          "--workers", "1", flag, value, "--out", str(out))
    assert_one_line_error(code, err, flag, f"name at least one {form}")
    assert not out.exists()


# ------------------------------------------------------------- X4: which command said it
# A flag left without its value (`solve p.json --seed`) or given one it does not take
# (`--json=1`) was "neurovm: error: ...", where every other usage error names the command.

@pytest.mark.parametrize("args,said", [
    (["solve", "p.json", "--seed"], "neurovm solve: error: Option '--seed' requires an argument"),
    (["run", "x.nasm", "--input"], "neurovm run: error: Option '--input' requires an argument"),
    (["validate", "--out"], "neurovm validate: error: Option '--out' requires an argument"),
    (["tune-table", "d", "--json=1"], "neurovm tune-table: error: Option '--json' does not take"),
    (["bench", "--no-physics=yes"], "neurovm bench: error: Option '--no-physics' does not take"),
])
def test_x4_a_missing_value_names_the_command(args, said):
    code, _, err = invoke(*args)
    line = assert_one_line_error(code, err)
    assert line.startswith(said), line


# ------------------------------------------------------------- X5: "this machine's cores"
# --workers' default (validate, train, evaluate, survey) was os.cpu_count(): under
# `taskset -c 0`, a cpuset or a container limited to some CPUs, as many workers as the
# host has, all on the CPUs the run may use.

def test_x5_default_workers_are_the_cpus_this_process_may_use(monkeypatch):
    import os

    from neurovm import parallel

    monkeypatch.setattr(os, "cpu_count", lambda: 64)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3}, raising=False)
    assert parallel.default_workers() == 1
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 5}, raising=False)
    assert parallel.default_workers() == 3


def test_x5_without_an_affinity_call_the_cpu_count(monkeypatch):
    import os

    from neurovm import parallel

    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    assert parallel.default_workers() == 6
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert parallel.default_workers() == 1


# ------------------------------------------------------------- X6: --resume on every long run
# validate and train continue a run with --resume; survey, which continues a rerun on its
# own, refused the flag ("No such option '--resume'"): a script written for the others
# could not resume a survey.

def test_x6_survey_takes_resume_and_continues(tmp_path):
    out = tmp_path / "s"
    args = ("survey", "--problems", "1", "--blocks", "2", "--gallery", "0", "--workers", "1",
            "--out", str(out), "--json")
    code, first, err = invoke(*args, "--resume")  # (a new folder: a new survey, as validate's)
    assert code == 0, err
    code, again, err = invoke(*args, "--resume")
    assert code == 0, err
    assert json.loads(again)["totals"] == json.loads(first)["totals"]
    assert len((out / "problems.jsonl").read_text().splitlines()) == 1


# ------------------------------------------------------------- X7: an unknown command
# `neurovm help` or a name nothing resembles was "No such command 'help'." and no more: no
# suggestion, no way to the list (a near miss keeps click's "Did you mean 'solve'?").

@pytest.mark.parametrize("name", ["help", "frobnicate", "--"])
def test_x7_an_unknown_command_points_to_the_list(name):
    code, out, err = invoke(name) if name != "--" else invoke("--", "x")
    line = assert_one_line_error(code, err, "No such command", "`neurovm --help` lists")
    assert out == "", line


def test_x7_a_near_miss_keeps_its_suggestion():
    code, _, err = invoke("solv")
    line = assert_one_line_error(code, err, "Did you mean 'solve'?")
    assert "lists the commands" not in line


# ------------------------------------------------------------- X8: --blocks in its own form
# validate said "got [3, 4, 5, 6, 7, 8, 9]" (a Python list) for `--blocks 3-9`, where survey
# and evaluate show the counts as the flag writes them.

@pytest.mark.parametrize("given,shown", [("3-9", "3,4,5,6,7,8,9"), ("2,8", "2,8")])
def test_x8_validate_shows_block_counts_as_the_flag_writes_them(tmp_path, given, shown):
    code, _, err = invoke("validate", "--blocks", given, "--out", str(tmp_path / "v"))
    # (world35 X2: in the one wording of every command, "--blocks 2,8 does not fit 7 bases")
    line = assert_one_line_error(code, err, f"--blocks {shown} does not fit 7 bases")
    assert "[" not in line
    assert not (tmp_path / "v").exists()


# ------------------------------------------------------------- X9: a closed pipe keeps the verdict
# `run` of a program that faults exits 1, and `compare` of parting machines too; with stdout a
# pipe whose reader is gone (`neurovm run p.nasm | true`, `| head -c 1` done early) the
# command ended at its write as a closed pipe does, exit 0: `set -o pipefail` saw success.

def _into_closed_pipe(*args: str) -> subprocess.CompletedProcess:
    read, write = os.pipe()
    os.close(read)  # (no reader: the first write fails with EPIPE)
    try:
        return subprocess.run([sys.executable, "-m", "neurovm.cli", *args], stdout=write,
                              stderr=subprocess.PIPE, text=True, timeout=120, check=False)
    finally:
        os.close(write)


ECHO = ROOT / "examples" / "echo.nasm"


@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_x9_a_faulting_run_exits_1_into_a_closed_pipe(json_flag):
    p = _into_closed_pipe("run", str(ECHO), "--machine", "rvm", "--input", "a b", *json_flag)
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr


def test_x9_a_run_that_halts_still_exits_0_into_a_closed_pipe():
    p = _into_closed_pipe("run", str(ECHO), "--machine", "rvm", "--input", "a b eof")
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "BrokenPipe" not in p.stderr, p.stderr


def test_x9_a_verdict_is_read_once():
    from neurovm.cli.common import pending_status, verdict

    verdict(True)
    assert pending_status() == 1
    assert pending_status() == 0  # (the next command in this process starts from 0)


# ------------------------------------------------------------- X10: explain names its file
# explain's first line printed the checkpoint's name raw: a line break (or a space) in it was
# not quoted as every other command quotes a path (wrote 'a b.png', recorded ..., written to).

def _checkpoint(path: Path) -> Path:
    import torch

    from neurovm.experiments.checkpoint import new_state, save_checkpoint
    from neurovm.experiments.train import TrainConfig, network

    cfg = TrainConfig(iterations=1, problems=1, episodes=3, blocks=(2,), bases=2)
    state = new_state(cfg, network(2, "float32"))
    for p in state.params.values():
        p.grad = torch.zeros_like(p)
    state.optimizer.step()
    state.iteration = 1
    save_checkpoint(path, state)
    return path


def test_x10_explain_quotes_an_odd_checkpoint_name(tmp_path):
    ck = _checkpoint(tmp_path / "new\nline.pt")
    code, out, err = invoke("explain", str(ck))
    assert code == 0, err
    first = out.splitlines()[0]
    assert first == f"{str(ck)!r}: 1 iteration of training", first


def test_x10_a_plain_name_is_shown_as_it_is(tmp_path):
    ck = _checkpoint(tmp_path / "ck.pt")
    code, out, err = invoke("explain", str(ck))
    assert code == 0, err
    assert out.splitlines()[0] == f"{ck}: 1 iteration of training"


# ------------------------------------------------------------- X11: a symbolic link loop
# `tune-table LOOP` (LOOP -> LOOP2 -> LOOP) was a traceback: pathlib's RuntimeError "Symlink
# loop" (Python before 3.13), and so was run_validation / run_survey / train with such a
# folder from Python. The CLI's other inputs already said "Too many levels of symbolic links".

@pytest.fixture
def loop(tmp_path: Path) -> Path:
    (tmp_path / "loop_a").symlink_to(tmp_path / "loop_b")
    (tmp_path / "loop_b").symlink_to(tmp_path / "loop_a")
    return tmp_path / "loop_a"


@pytest.mark.parametrize("below", ["", "x"])
def test_x11_tune_table_of_a_link_loop_is_one_line(loop, below):
    code, out, err = invoke("tune-table", str(loop / below) if below else str(loop))
    assert_one_line_error(code, err, "loop_a", "loop")
    assert out == ""


def test_x11_a_result_folder_in_a_link_loop_is_a_neurovm_error(loop):
    from neurovm.errors import NeurovmError
    from neurovm.experiments.run_folders import check_result_folder

    for out in (loop, loop / "sub"):
        with pytest.raises(NeurovmError, match="cannot follow"):
            check_result_folder(out, "validate")


# ------------------------------------------------------------- X12: no home folder
# The pose cache is ~/.cache/neurovm unless NEUROVM_CACHE or XDG_CACHE_HOME says otherwise:
# `NEUROVM_CACHE='~nobody_here/x'`, or a user with no home (HOME unset, no password entry:
# a container's arbitrary uid) was pathlib's RuntimeError "Could not determine home
# directory", a traceback of every --sim pybullet command.

def test_x12_a_cache_under_an_unknown_users_home_is_one_line(problem_file, monkeypatch):
    from clihelp import run_subprocess

    monkeypatch.setenv("NEUROVM_CACHE", "~no_such_user_cli33/poses")  # (the child's)
    p = run_subprocess("solve", str(problem_file), "--machine", "rvm", "--sim", "pybullet")
    assert_one_line_error(p.returncode, p.stderr, "NEUROVM_CACHE", "no_such_user_cli33",
                          "has no home folder")


def test_x12_no_home_at_all_names_the_variables_to_set(monkeypatch):
    import pwd

    from neurovm.errors import NeurovmError
    from neurovm.sim.ik import cache_dir

    for k in ("HOME", "NEUROVM_CACHE", "XDG_CACHE_HOME"):
        monkeypatch.delenv(k, raising=False)

    def no_entry(uid):
        raise KeyError(uid)

    monkeypatch.setattr(pwd, "getpwuid", no_entry)
    with pytest.raises(NeurovmError, match="no home folder.*NEUROVM_CACHE or XDG_CACHE_HOME"):
        cache_dir()
    monkeypatch.setenv("XDG_CACHE_HOME", "/var/cache/x")  # (either variable is enough)
    assert cache_dir() == Path("/var/cache/x/neurovm")


def test_x12_a_home_folder_is_used_as_before(monkeypatch):
    from neurovm.sim.ik import cache_dir

    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.delenv("NEUROVM_CACHE", raising=False)
    monkeypatch.setenv("HOME", "/home/someone")
    assert cache_dir() == Path("/home/someone/.cache/neurovm")
    monkeypatch.setenv("NEUROVM_CACHE", "~/poses")
    assert cache_dir() == Path("/home/someone/poses")


def test_x12_no_home_makes_no_tilde_folder_for_matplotlib(tmp_path, monkeypatch):
    """Without a home folder matplotlib's config folder was made as ./~/.config/matplotlib
    in the working folder (expanduser leaves "~" as it is)."""
    import pwd

    import neurovm.cli as cli_module

    monkeypatch.chdir(tmp_path)
    for k in ("HOME", "XDG_CONFIG_HOME", "MPLCONFIGDIR"):
        monkeypatch.delenv(k, raising=False)

    def no_entry(uid):
        raise KeyError(uid)

    monkeypatch.setattr(pwd, "getpwuid", no_entry)
    cli_module._usable_folders()
    assert not (tmp_path / "~").exists()
    assert os.path.isabs(os.environ["MPLCONFIGDIR"]), os.environ["MPLCONFIGDIR"]


# ------------------------------------------------------------- X13: the limits table's commands
# README's "Limits of inputs" named `--world` for validate, train and evaluate and `--out DIR`
# for validate and train: survey takes both, tune-table --out DIR too, checked alike; and
# survey's, demo's, explain's, render's and trace's bounds were in no row.

def _commands_taking(option: str, dir_only: bool = False) -> set[str]:
    from neurovm.cli import cli
    from neurovm.cli.params import OutDir

    return {name for name, c in cli.commands.items() for p in c.params
            if option in getattr(p, "opts", ()) and (not dir_only or isinstance(p.type, OutDir))}


def test_x13_each_limits_row_names_every_command_taking_its_flag():
    import re

    text = (ROOT / "README.md").read_text()
    rows = re.findall(r"^\| `(--[a-z-]+)( DIR| FILE)?` \(((?:`[a-z-]+`(?:, )?)+)\)", text,
                      re.MULTILINE)
    assert {r[0] for r in rows} >= {"--world", "--out", "--record"}, rows
    for option, form, listed in rows:
        named = set(re.findall(r"`([a-z-]+)`", listed))
        assert named == _commands_taking(option, form == " DIR"), (option, named)


@pytest.mark.parametrize("flag", ["survey --problems", "--gallery", "explain --top",
                                  "render --width", "trace --start"])
def test_x13_the_bounds_of_every_command_are_in_the_table(flag):
    limits = (ROOT / "README.md").read_text().split("## Limits of inputs")[1].split("\n## ")[0]
    assert f"`{flag}`" in limits


# ------------------------------------------------------------- X14: Ctrl-C during the exit
# After the command's work, neurovm's own process keeps Ctrl-C taken through the exit
# (README "stopping a run"); it was a Python handler, which the interpreter's finalization
# sets back to the default before torch's and the other modules' teardown: a Ctrl-C then
# killed a finished command (`trace` died of SIGINT, its table already out).

LATE_CTRL_C = """
import os, signal, sys, time
import neurovm.cli


class Late:  # cleared with neurovm.cli's globals, after the signal handlers are reset
    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.3)


neurovm.cli.late_ctrl_c = Late()
sys.argv = ["neurovm", "asm", sys.argv[1]]
neurovm.cli.main()
"""


def test_x14_a_ctrl_c_in_the_interpreters_exit_does_not_kill_the_finished_command():
    import signal

    p = subprocess.run([sys.executable, "-c", LATE_CTRL_C, str(ROOT / "examples" / "echo.nasm")],
                       capture_output=True, text=True, timeout=120, check=False,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert p.returncode == 0, (p.returncode, p.stderr[-500:])
    assert "halt" in p.stdout and "Traceback" not in p.stderr


def test_x14_in_a_callers_process_ctrl_c_is_pythons_again():
    import signal

    from neurovm.cli import main

    before = signal.getsignal(signal.SIGINT)  # (no regression: a caller's own, after main)
    main(["asm", "--help"])
    assert signal.getsignal(signal.SIGINT) is before


# ------------------------------------------------------------- X15: demo's verdict
# `compare` and `run --machine both` exit 1 where NVM and RVM part; `demo` printed "NVM trace
# == RVM trace at every tick: no, ..." (or "traces_equal": false) and exited 0, so `make demo`
# passed on a broken machine.

@pytest.fixture
def parting(monkeypatch):
    import neurovm.trace

    monkeypatch.setattr(neurovm.trace, "first_divergence", lambda a, b: {
        "tick": 7, "register": "obj", "expected": "b0", "got": "b1"})


@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_x15_demo_exits_1_where_the_machines_part(parting, json_flag):
    code, out, err = invoke("demo", "--sim", "none", "--blocks", "2", "--bases", "2", *json_flag)
    assert code == 1, err
    text = out + err
    assert "no, traces diverge at tick 7: obj holds b0 on the RVM, b1 on the NVM" in text
    if json_flag:
        assert json.loads(out)["traces_equal"] is False


def test_x15_demo_exits_0_where_they_agree():
    code, out, err = invoke("demo", "--sim", "none", "--blocks", "2", "--bases", "2")
    assert code == 0, err
    assert "NVM trace == RVM trace at every tick: yes" in out


# ------------------------------------------------------------- X16: python -m neurovm
# `python -m neurovm --help` was "No module named neurovm.__main__; 'neurovm' is a package
# and cannot be directly executed" (only `python -m neurovm.cli` ran the command line).

def test_x16_python_dash_m_neurovm_is_the_command_line():
    run = [sys.executable, "-m", "neurovm"]
    ok = subprocess.run([*run, "asm", str(ROOT / "examples" / "echo.nasm")], capture_output=True,
                        text=True, timeout=120, check=False)
    assert ok.returncode == 0 and "halt" in ok.stdout, ok.stderr
    bad = subprocess.run([*run, "solv"], capture_output=True, text=True, timeout=120, check=False)
    assert_one_line_error(bad.returncode, bad.stderr, "Did you mean 'solve'?")


@pytest.mark.parametrize("command", ["validate", "train", "evaluate", "survey"])
def test_x5_every_workers_help_words_the_default_alike(command):
    from neurovm.cli import cli

    (p,) = [p for p in cli.commands[command].params if "--workers" in p.opts]
    assert "[default: one per CPU this process may use" in " ".join(p.help.split()), p.help
