"""fuzz36: held-out bad-input fuzz of the command line (see each test's family)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from clihelp import assert_one_line_error

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_full_standard_output_is_named_in_the_error():
    """fuzz36 X1: with standard output on a full device (`> /dev/full`, a full disk under a
    redirect) the one line was the OS's "No space left on device", naming no file: not which
    one could not be written. Now it says standard output (and a real pipe reader that
    closes early is still no error)."""
    prog = str(ROOT / "examples" / "countdown.nasm")
    full = os.strerror(errno.ENOSPC)
    for args in (["asm", prog], ["run", prog, "--machine", "rvm", "--json"]):
        with open("/dev/full", "w") as out:
            p = subprocess.run([sys.executable, "-m", "neurovm.cli", *args], stdout=out,
                               stderr=subprocess.PIPE, text=True, timeout=120, check=False)
        assert_one_line_error(p.returncode, p.stderr, "standard output", full)
    ok = subprocess.run([sys.executable, "-m", "neurovm.cli", "asm", prog],
                        capture_output=True, text=True, timeout=120, check=False)
    assert ok.returncode == 0 and "halt" in ok.stdout and not ok.stderr.strip()
