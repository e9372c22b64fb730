"""Driving ``neurovm.cli.main`` in process (click's CliRunner streams) and by subprocess.

``invoke`` lets any exception other than ``SystemExit`` escape: an input that makes the CLI
raise anything but a clean exit fails the test that fed it, with the traceback to read.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from neurovm.limits import MESSAGE_LIMIT

ROOT = Path(__file__).resolve().parents[1]


def invoke(*args: str) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``neurovm ARGS`` run in this process."""
    from neurovm.cli import main

    runner = CliRunner()
    with runner.isolation() as streams:
        try:
            main(list(args))
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        out = streams[0].getvalue().decode("utf-8", "replace")
        err = streams[1].getvalue().decode("utf-8", "replace")
    return code, out, err


def run_subprocess(*args: str, timeout: float = 120, cwd: Path | None = None
                   ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "neurovm.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, check=False)


def error_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.strip() and "pybullet build time" not in ln]


def assert_one_line_error(code: int, err: str, *needles: str) -> str:
    """Exit 2, exactly one short line on stderr, no traceback; returns the line."""
    lines = error_lines(err)
    assert code == 2, (code, err[-2000:])
    assert "Traceback" not in err, err[-2000:]
    assert len(lines) == 1, err[-2000:]
    line = lines[0]
    assert "error:" in line, line
    assert len(line) <= MESSAGE_LIMIT + 80, line[:300]
    for n in needles:
        assert n in line, (n, line)
    return line
