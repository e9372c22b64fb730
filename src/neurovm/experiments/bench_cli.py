"""What every script under benchmarks/ does with a bad argument: one line on stderr, exit status 2.

A script's ``main`` runs under :func:`guard`; positional arguments are read with
:func:`arg` and counts with :func:`count` (or ``type=positive`` for argparse options), so a
missing or malformed argument, and the library's own refusals (:class:`NeurovmError`: an
unknown world preset, a missing checkpoint, ...), end the run in one line, not a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys

from neurovm.errors import NeurovmError


class UsageError(Exception):
    """A benchmark's argument is missing or malformed."""


def arg(argv: list[str], i: int, name: str, default: str | None = None) -> str:
    """Positional argument ``i`` (1-based, as in ``sys.argv``), or ``default`` when absent."""
    if i < len(argv):
        return argv[i]
    if default is None:
        raise UsageError(f"missing argument {name}")
    return default


def count(text: str, name: str, minimum: int = 1) -> int:
    """``text`` as an integer of at least ``minimum``."""
    try:
        value = int(text)
    except ValueError:
        raise UsageError(f"{name} must be an integer, not {text!r}") from None
    if value < minimum:
        raise UsageError(f"{name} must be at least {minimum}, not {value}")
    return value


def positive(text: str) -> int:
    """An argparse ``type``: an integer of at least 1."""
    try:
        return count(text, "the value")
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def at_least_two(text: str) -> int:
    """An argparse ``type``: an integer of at least 2 (a statistic over pairs of problems)."""
    try:
        return count(text, "the value", 2)
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def non_negative(text: str) -> int:
    """An argparse ``type``: an integer of at least 0 (a count of noisy episodes)."""
    try:
        return count(text, "the value", 0)
    except UsageError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def positive_float(text: str) -> float:
    """An argparse ``type``: a finite number above 0 (a noise scale)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number above 0, not {text}")
    return value


def guard(main, *args, help_text: str | None = None):
    """Run ``main(*args)``; a usage error or a NeurovmError exits 2 with one line on stderr.

    ``help_text`` (a script that reads its arguments by hand passes its docstring, which
    shows its usage): ``-h`` or ``--help`` prints it and exits 0 instead of running (bench35:
    ``compile_scaling.py --help`` said "LENGTH must be an integer, not '--help'")."""
    if help_text is not None and any(a in ("-h", "--help") for a in sys.argv[1:]):
        print(help_text.strip())
        raise SystemExit(0)
    try:
        return main(*args)
    except (UsageError, NeurovmError, FileNotFoundError, IsADirectoryError) as e:
        text = " ".join(str(e).split()) or type(e).__name__
        print(f"{os.path.basename(sys.argv[0])}: error: {text}", file=sys.stderr)
        raise SystemExit(2) from None


def out_path(path: str | None) -> str | None:
    """An ``--out`` file checked before the run (a missing folder used to surface after it)."""
    if path is None:
        return None
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise UsageError(f"--out {path!r} is a folder, not a file")
    if not os.path.isdir(folder):
        raise UsageError(f"--out {path!r}: no such folder {folder!r}")
    return path
