"""The command line as a user meets it: outputs, JSON fields, one-line errors with exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from clihelp import countdown_program

ROOT = Path(__file__).resolve().parents[1]
PAPER_CASE = {
    "bases": 7,
    "start": [["b0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []],
    "goal": [["b0", "b4"], ["b1"], [], ["b2", "b3"], [], [], []],
}


def neurovm(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "neurovm.cli", *args], check=False, capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def one_line_error(p: subprocess.CompletedProcess) -> str:
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr
    return lines[0]


@pytest.fixture
def problem_file(tmp_path: Path) -> Path:
    f = tmp_path / "p.json"
    f.write_text(json.dumps(PAPER_CASE))
    return f


def test_compare_json_fields(problem_file):
    p = neurovm("compare", str(problem_file), "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["traces_equal"] is True and out["first_divergence"] is None
    assert out["rvm_ticks"] == out["nvm_ticks"] > 100


@pytest.mark.parametrize("machine", ["rvm", "nvm"])
def test_solve_symbolic_json(problem_file, machine):
    p = neurovm("solve", str(problem_file), "--machine", machine, "--sim", "none", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    for key in ("ticks", "symbolic_distance", "final", "motions", "seconds"):
        assert key in out
    assert out["symbolic_distance"] == 0
    assert len(out["final"]) == 7


def test_trace_table_has_requested_ticks(problem_file):
    p = neurovm("trace", str(problem_file), "--start", "40", "--ticks", "5",
                "--registers", "ipt,spt,jmp")
    assert p.returncode == 0, p.stderr
    rows = p.stdout.strip().splitlines()
    assert rows[0].split()[:4] == ["tick", "ipt", "spt", "jmp"]
    assert [r.split()[0] for r in rows[2:]] == ["40", "41", "42", "43", "44"]
    # the JSON rows say their tick too, with the same values as the table's
    j = neurovm("trace", str(problem_file), "--start", "40", "--ticks", "5",
                "--registers", "ipt,spt,jmp", "--json")
    got = json.loads(j.stdout)
    assert [r["tick"] for r in got["rows"]] == [40, 41, 42, 43, 44]
    assert [r["values"] for r in got["rows"]] == [r.split()[1:4] for r in rows[2:]]
    at = rows[0].index("source")  # and the table's source column, line by line
    assert [r["source"] for r in got["rows"]] == [r[at:].strip() for r in rows[2:]]
    assert all(r["source"] for r in got["rows"])


@pytest.mark.parametrize("bad, needle", [
    ("not json", "not JSON"),
    ('{"bases": 7}', "start"),
    (json.dumps({**PAPER_CASE, "extra": 1}), "unknown key"),
    (json.dumps({**PAPER_CASE, "start": PAPER_CASE["start"][:-1]}), "tower"),
    (json.dumps({**PAPER_CASE, "goal": [["b0", "b4", "b1", "b2"], ["b3"], [], [], [], [], []]}),
     "max_height"),
    (json.dumps({**PAPER_CASE, "goal": [["b0", "b4"], ["b1"], [], ["b2", "b2"], [], [], []]}),
     "b2"),
    ("[]", "empty"),
])
def test_bad_problem_files_one_line_exit_2(tmp_path, bad, needle):
    f = tmp_path / "bad.json"
    f.write_text(bad)
    line = one_line_error(neurovm("solve", str(f), "--sim", "none"))
    assert needle.lower() in line.lower(), line
    assert str(f) in line or "bad.json" in line


def test_missing_problem_file(tmp_path):
    line = one_line_error(neurovm("compare", str(tmp_path / "nope.json")))
    assert "nope.json" in line


@pytest.mark.parametrize("args", [
    ["solve", "x.json", "--machine", "quantum"],
    ["trace", "x.json", "--ticks", "0"],
    ["demo", "--blocks", "9"],
    ["nosuchcommand"],
])
def test_bad_flags_exit_2(args):
    one_line_error(neurovm(*args))


@pytest.mark.parametrize("args,name", [
    (["run", "examples/echo.nasm", "--input", "a", "--input", "eof"], "--input"),
    (["run", "examples/two_programs.nasm", "--program", "swap", "--program=twice"], "--program"),
    (["validate", "--trials", "3", "--trials=4"], "--trials"),
])
def test_an_option_given_twice_is_refused(args, name):
    """valid15 C3: click keeps the last of a repeated option without a word (`--input a
    --input eof` dropped `a`); the command line now refuses it. Flags may repeat."""
    line = one_line_error(neurovm(*args, cwd=ROOT))
    assert f"{name} given twice: it takes one value" in line, line
    ok = neurovm("run", "examples/echo.nasm", "--input", "--not-an-option", "--machine", "rvm",
                 "--json", "--json", cwd=ROOT)  # a value like an option is a value
    assert "given twice" not in ok.stderr
    helped = neurovm("run", "examples/echo.nasm", "--input", "a", "-h", "--input", "b", cwd=ROOT)
    assert helped.returncode == 0 and "Usage:" in helped.stdout  # check15 K2: help first
    # fuzz21 C5: both halves of a --x/--no-x pair (the last won); one half twice is a flag
    line = one_line_error(neurovm("bench", "--physics", "--quick", "--no-physics", cwd=ROOT))
    assert "--physics and --no-physics: give one" in line, line


def test_asm_error_has_file_line_col(tmp_path):
    f = tmp_path / "bad.nasm"
    f.write_text(".register a x y nil\nmain:\n    put a z\n")
    line = one_line_error(neurovm("asm", str(f)))
    assert line.endswith("3:11: literal 'z' is not a symbol of register 'a'"), line


#: Examples that read input (`in`) get it on the command line.
EXAMPLE_ARGS = {"echo.nasm": ("--input", "a b c eof")}


@pytest.mark.parametrize("example", sorted(p.name for p in (ROOT / "examples").glob("*.nasm")))
def test_examples_run_on_both_machines(example):
    outs = {}
    for m in ("rvm", "nvm"):
        p = neurovm("run", str(ROOT / "examples" / example), "--machine", m, "--json",
                    *EXAMPLE_ARGS.get(example, ()))
        assert p.returncode == 0, p.stderr
        outs[m] = json.loads(p.stdout)
    assert outs["rvm"]["ticks"] == outs["nvm"]["ticks"]
    p = neurovm("run", str(ROOT / "examples" / example), "--machine", "both", "--json",
                *EXAMPLE_ARGS.get(example, ()))
    assert p.returncode == 0, p.stderr
    both = json.loads(p.stdout)
    assert both["traces_equal"] is True and both["first_divergence"] is None
    for m in ("rvm", "nvm"):  # the same runs as one machine at a time (but for the clock)
        assert {k: v for k, v in both[m].items() if k != "seconds"} == \
            {k: v for k, v in outs[m].items() if k != "seconds"}
    rf, nf = outs["rvm"]["final"], outs["nvm"]["final"]
    assert rf.keys() == nf.keys()
    for k in rf:
        if isinstance(rf[k], list):  # real-valued register
            assert rf[k] == pytest.approx(nf[k], abs=1e-4), k
        else:
            assert rf[k] == nf[k], k


def test_run_trace_json_holds_both_traces_with_their_ticks():
    """`run --trace --json` carried no trace; now each machine's, a row per tick from 0,
    equal between the machines (symbols and gates) as `traces_equal` says, and the last
    row's registers the final ones."""
    p = neurovm("run", str(ROOT / "examples" / "countdown.nasm"), "--machine", "both",
                "--trace", "--json")
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    rvm, nvm = got["rvm"]["trace"], got["nvm"]["trace"]
    assert got["traces_equal"] is True and rvm["registers"] == nvm["registers"]
    assert [r["tick"] for r in rvm["rows"]] == list(range(got["rvm"]["ticks"] + 1))
    assert [(r["values"], r["gates"]) for r in rvm["rows"]] == \
        [(r["values"], r["gates"]) for r in nvm["rows"]]
    assert dict(zip(rvm["registers"], rvm["rows"][-1]["values"])) == {
        k: v for k, v in got["rvm"]["final"].items() if k in rvm["registers"]}
    # each row names the source line whose gates act at its tick (countdown.nasm's own text)
    lines = (ROOT / "examples" / "countdown.nasm").read_text().splitlines()
    assert rvm["rows"][0]["source"] == "boot"
    assert rvm["rows"][1]["source"] == "11: put num n3" == f"11: {lines[10].strip()}"
    for r in rvm["rows"][1:]:
        if r["source"][:1].isdigit():
            n, text = r["source"].split(": ", 1)
            assert lines[int(n) - 1].strip() == text
    assert [r["source"] for r in rvm["rows"]] == [r["source"] for r in nvm["rows"]]


#: Random codes of 24 neurons for 11 symbols: every clean recall names its own value (so
#: the program compiles, with a thin-margin warning), but the patterns drift along the loop.
DRIFTING = countdown_program(24)


def test_run_both_finds_where_the_machines_part(tmp_path):
    prog = tmp_path / "drift.nasm"
    prog.write_text(DRIFTING)
    alone = {m: neurovm("run", str(prog), "--machine", m, "--json") for m in ("rvm", "nvm")}
    rvm, nvm = (json.loads(alone[m].stdout) for m in ("rvm", "nvm"))
    assert rvm["outcome"] == "halt" and rvm["ticks"] == 109
    assert nvm["outcome"] == "fault" and nvm["ticks"] < rvm["ticks"]
    p = neurovm("run", str(prog), "--machine", "both", "--json")
    assert p.returncode == 1
    both = json.loads(p.stdout)
    assert both["traces_equal"] is False
    assert both["first_divergence"] == {"tick": nvm["ticks"] + 1, "register": "ticks",
                                        "expected": 109, "got": nvm["ticks"]}
    text = neurovm("run", str(prog), "--machine", "both")
    assert text.returncode == 1
    assert (f"traces diverge at tick {nvm['ticks'] + 1}: the RVM's trace has 109 ticks, the "
            f"NVM's {nvm['ticks']}") in text.stderr
    assert f"NVM: fault after {nvm['ticks']} ticks" in text.stderr


def test_asm_listing_shows_pads():
    p = neurovm("asm", str(ROOT / "examples" / "countdown.nasm"))
    assert p.returncode == 0
    assert "pad" in p.stdout and "call down" in p.stdout


def test_demo_symbolic():
    p = neurovm("demo", "--sim", "none", "--blocks", "3", "--seed", "1")
    assert p.returncode == 0, p.stderr
    assert "NVM trace == RVM trace at every tick: yes" in p.stdout
    assert "symbolic distance 0" in p.stdout
    j = neurovm("demo", "--sim", "none", "--blocks", "3", "--seed", "1", "--json")  # valid16 C2
    assert j.returncode == 0, j.stderr
    got = json.loads(j.stdout)
    assert got["traces_equal"] is True and got["symbolic_distance"] == len(got["missing_pairs"]) == 0
    assert sorted(b for t in got["final"] for b in t) == ["b0", "b1", "b2"]
    assert "NVM trace == RVM trace at every tick: yes" in j.stderr  # the text goes to stderr


@pytest.mark.sim
def test_demo_default_pybullet():
    p = neurovm("demo", "--blocks", "3", "--seed", "0")
    assert p.returncode == 0, p.stderr
    assert "simulated Poppy Ergo Jr" in p.stdout
    assert "NVM trace == RVM trace at every tick: yes" in p.stdout


def test_a_progress_bar_warning_is_one_line():
    """fuzz18 C3: TQDM_COLOUR=notacolour printed tqdm's warning in Python's two-line format,
    with a source line of tqdm's, once per progress bar."""
    import warnings

    from tqdm import TqdmWarning

    from neurovm.cli import _one_line_warnings

    saved = warnings.formatwarning, warnings.filters[:]
    try:
        _one_line_warnings()
        text = warnings.formatwarning(TqdmWarning("Unknown colour (x)"), TqdmWarning, "std.py", 1)
        assert text == "neurovm: warning: progress bar: Unknown colour (x)\n"
        other = warnings.formatwarning(UserWarning("u"), UserWarning, "lib.py", 3, "x = 1")
        assert other.startswith("lib.py:3: UserWarning: u")  # other libraries: Python's
    finally:
        warnings.formatwarning = saved[0]
        warnings.filters[:] = saved[1]

