"""A stop signal (Ctrl-C, kill) that lands inside an import is taken once the import is done.

torch's C start-up imports numpy and swallows whatever that import raises: a
KeyboardInterrupt raised there was lost, numpy left half imported, and the command went on
to a traceback or to its end (camp solve35 X1). Python code called by a module's import is
no place to stop either: the stop is kept until the outermost import returns (a profile
hook watches for it), and raised there, in the code that asked for the import.
"""

from __future__ import annotations

import sys
import time

#: "top": the outermost import frame; "profile": the hook before; "since": when kept
_kept: dict[str, object] = {}
INSIST_AFTER_S = 1.0  # a stop signal this long after the one kept is raised where it lands


def _outermost_import(frame):
    """The import-machinery frame farthest up the stack from ``frame``, or None."""
    top = None
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            top = frame
        frame = frame.f_back
    return top


def interrupt(frame) -> None:
    """KeyboardInterrupt now, or, inside an import, when the outermost import returns."""
    top = _outermost_import(frame)
    if top is None:
        cancel()
        raise KeyboardInterrupt
    if "top" not in _kept:
        _kept["profile"] = sys.getprofile()
        _kept["since"] = time.monotonic()
    _kept["top"] = top
    sys.setprofile(_watch)


def _watch(frame, event, arg) -> None:
    if event == "return" and frame is _kept.get("top"):
        cancel()
        raise KeyboardInterrupt  # (raised from the import statement, its module loaded)


def insist() -> None:
    """Another stop signal: raised at once where a stop has been kept through an import for
    over INSIST_AFTER_S (an import that hangs must not make Ctrl-C useless; the second
    signal `timeout` sends at once is still just taken)."""
    if "top" in _kept and time.monotonic() - _kept["since"] > INSIST_AFTER_S:  # type: ignore[operator]
        cancel()
        raise KeyboardInterrupt


def cancel() -> bool:
    """No stop kept (the profile hook as it was); whether one was: a command that ended
    with one kept is aborted by main, one whose results are written drops it."""
    if "top" not in _kept:
        return False
    del _kept["top"], _kept["since"]
    sys.setprofile(_kept.pop("profile"))  # type: ignore[arg-type]
    return True
