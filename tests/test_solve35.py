"""Held-out campaign solve35: `neurovm solve`, `demo` and `compare` as a user runs them on
problem files of their own (one family per section, X1, X2, ...)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from clihelp import ROOT

# ------------------------------------------------------------- X1: Ctrl-C in torch's import
# `solve`, `compare`, `trace` and `run` import torch while their flags are parsed (--device),
# and torch's C start-up imports numpy, catching whatever that import raises ("Failed to
# initialize NumPy"): a Ctrl-C (or kill) landing there, about 0.7-1 s into the command, was
# swallowed with numpy half imported. The command then went on: a traceback (AttributeError:
# module 'numpy' has no attribute 'matrix'), exit 1, or the whole run done and exit 0, the
# Ctrl-C lost (`run --machine rvm`). A stop signal inside an import is now taken when the
# import is done: "aborted", exit 130, as anywhere else.

_STOP_IN_NUMPY = """
import os, signal, sys
SIG = getattr(signal, sys.argv[1])
class Stop:
    hit = False
    def find_spec(self, name, path=None, target=None):
        if name == "numpy._globals" and not Stop.hit:
            Stop.hit = True
            os.kill(os.getpid(), SIG)
        return None
from neurovm.cli import main
sys.meta_path.insert(0, Stop())
sys.argv = ["neurovm", *sys.argv[2:]]
main()
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("command", [
    ("solve", "{p}", "--json"),
    ("solve", "{p}", "--machine", "rvm"),
    ("compare", "{p}"),
    ("trace", "{p}"),
    ("run", str(ROOT / "examples" / "countdown.nasm"), "--machine", "rvm"),
    ("demo", "--sim", "none", "--blocks", "2", "--bases", "3"),
])
def test_x1_a_stop_while_torch_imports_numpy_aborts(problem_file, tmp_path, sig, command):
    args = [a.format(p=problem_file) for a in command]
    got = subprocess.run([sys.executable, "-c", _STOP_IN_NUMPY, sig, *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120, check=False)
    assert (got.returncode, got.stderr.strip()) == (130, "aborted"), got.stderr[-1500:]
    assert got.stdout == "" or command[0] == "demo" and "Final" not in got.stdout


def test_x1_main_leaves_no_hook_behind(problem_file):
    """A caller's own process: main() leaves no profile hook or handler behind."""
    import signal

    from clihelp import invoke

    before = signal.getsignal(signal.SIGINT), sys.getprofile()
    code, _, err = invoke("compare", str(problem_file))
    assert code == 0, err
    assert (signal.getsignal(signal.SIGINT), sys.getprofile()) == before


# ------------------------------------------------------------- X2: the README's recording
# README's "The demo" shows docs/solve.gif as what `neurovm solve docs/example.json --machine
# nvm --sim pybullet --record docs/solve.gif` writes, and says a recording has 1 + ceil(steps
# / 8) frames (fewer in a GIF, where still frames merge), played in real time with delays of
# 30 and 40 ms. The picture was an older recorder's: 312 frames, every one 30 ms, 9.36 s for
# an episode of 1,794 physics steps (7.475 s). It is now the command's own output.

def test_x2_the_readme_recording_is_what_the_command_writes():
    from PIL import Image, ImageSequence

    from neurovm.blocks.problem import load_problem
    from neurovm.episode import solve

    ep, _ = solve(load_problem(ROOT / "docs" / "example.json"), "nvm", "pybullet")
    assert ep.final == [[], ["b2", "b1", "b0"], [], [], [], [], []]  # as the README says
    with Image.open(ROOT / "docs" / "solve.gif") as im:
        delays = [f.info["duration"] for f in ImageSequence.Iterator(im)]
    assert len(delays) <= 1 + -(-ep.physics_steps // 8)
    assert all(d % 10 == 0 and d >= 30 for d in delays)  # 30 and 40, or merged frames
    assert abs(sum(delays) - (1 + -(-ep.physics_steps // 8)) * 1000 * 8 / 240) <= 10


_HANG_IN_NUMPY = """
import os, signal, sys, time
class Hang:
    def find_spec(self, name, path=None, target=None):
        if name == "numpy._globals":
            os.kill(os.getpid(), signal.SIGINT)
            print("hanging", file=sys.stderr, flush=True)
            while True:  # an import that never ends
                time.sleep(0.05)
        return None
from neurovm.cli import main
sys.meta_path.insert(0, Hang())
main(["demo", "--sim", "none", "--blocks", "2", "--bases", "2"])
"""


def test_x1_a_second_stop_ends_an_import_that_hangs(tmp_path):
    """The first stop is kept while the import runs; one more, a while later, is raised
    where it lands (before X1 the first one was: an import that hangs must stay stoppable)."""
    import signal
    import time

    p = subprocess.Popen([sys.executable, "-c", _HANG_IN_NUMPY], cwd=tmp_path, text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert p.stderr.readline() == "hanging\n"
        time.sleep(1.5)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert (p.returncode, err.strip()) == (130, "aborted"), err[-1500:]


# ------------------------------------------------------------- X3: a kill while it loads
# A Ctrl-C in the command line's first few tenths of a second (its imports, before main())
# is "aborted", exit 130 (fuzz20 C1, resume31 R5), but a kill (SIGTERM) or a closed terminal
# (SIGHUP) there killed it: exit 143 (-15 from Python) with nothing said, where the README has
# "Ctrl-C or `kill` (SIGTERM) prints `aborted`, exits 130" (probe: 2 of 60 random stops of
# solve/compare/demo/trace, both SIGTERM at 0.3 s). Now all three are taken while it loads.

_KILL_AT_IMPORT = """
import os, signal, sys
class Stop:
    def find_spec(self, name, path=None, target=None):
        if name == sys.argv[1]:
            os.kill(os.getpid(), getattr(signal, sys.argv[2]))
        return None
sys.meta_path.insert(0, Stop())
from neurovm.cli import main
main(["solve", sys.argv[3], "--json"])
"""


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGHUP", "SIGINT"])
@pytest.mark.parametrize("module", ["click", "neurovm.cli.problems"])
def test_x3_a_kill_while_the_command_line_loads_is_aborted(problem_file, sig, module):
    got = subprocess.run([sys.executable, "-c", _KILL_AT_IMPORT, module, sig, str(problem_file)],
                         capture_output=True, text=True, timeout=120, check=False)
    assert (got.returncode, got.stdout, got.stderr) == (130, "", "aborted\n"), got.stderr[-800:]


_HANDLERS_AFTER_IMPORT = """
import signal, sys
def own(signum, frame):
    pass
if sys.argv[1] == "own":
    signal.signal(signal.SIGTERM, own)
    signal.signal(signal.SIGHUP, own)
import neurovm.cli
want = own if sys.argv[1] == "own" else signal.SIG_DFL
print(signal.getsignal(signal.SIGTERM) is want, signal.getsignal(signal.SIGHUP) is want)
"""


@pytest.mark.parametrize("before", ["default", "own"])
def test_x3_after_loading_a_kill_is_main_s_again(before):
    """In a caller's process the handlers are put back once neurovm.cli is loaded: the
    default ones, or the caller's own. In a fresh process each time (CI: in the suite's own
    process a test that started Ray had left Ray's SIGTERM handler there, and neurovm.cli
    was loaded long before)."""
    got = subprocess.run([sys.executable, "-c", _HANDLERS_AFTER_IMPORT, before],
                         capture_output=True, text=True, timeout=120, check=False)
    assert (got.returncode, got.stdout) == (0, "True True\n"), got.stderr[-800:]
