"""Whether a PyBullet GUI client can start: it needs an X display that answers (PyBullet's
GUI connect otherwise prints "cannot connect to X server" and never returns)."""

from __future__ import annotations

import os
import sys

from neurovm.errors import NeurovmError


def x_display_reachable(display: str, timeout: float = 2.0) -> bool:
    """Whether an X server accepts a connection at ``display`` (``[host]:N[.S]``): the
    local socket ``/tmp/.X11-unix/XN`` (Linux's abstract one first) for no host or
    ``unix``, else TCP port 6000 + N of ``host``. Authorisation is not tried."""
    import socket

    host, sep, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not sep or not number.isdigit() or len(number) > 5:
        return False
    host = host.split("/")[-1]
    if host in ("", "unix"):
        path = f"/tmp/.X11-unix/X{number}"
        addresses = (["\0" + path] if sys.platform.startswith("linux") else []) + [path]
        family, targets = socket.AF_UNIX, addresses
    else:
        family, targets = socket.AF_INET6 if ":" in host else socket.AF_INET, [
            (host.strip("[]"), 6000 + int(number))]
    for target in targets:
        try:
            with socket.socket(family, socket.SOCK_STREAM) as sock:
                sock.settimeout(timeout)
                sock.connect(target)
                return True
        except (OSError, ValueError, OverflowError):
            continue
    return False


def check_display() -> None:
    """A GUI client needs an X display (PyBullet's GUI is X/GLX; under Wayland, XWayland
    sets DISPLAY): on Linux without one, or with a DISPLAY no server answers at (a closed
    ``ssh -X`` session, a stopped Xvfb), PyBullet's GUI connect prints "cannot connect to X
    server" and never returns, so it is refused before (a NeurovmError)."""
    if not sys.platform.startswith("linux"):
        return
    display = os.environ.get("DISPLAY", "")
    if not display:
        raise NeurovmError("--gui needs an X display, and DISPLAY is not set: run without "
                           "--gui (or under xvfb-run)")
    if not x_display_reachable(display):
        raise NeurovmError(f"--gui needs an X display, and no X server answers at "
                           f"DISPLAY={display!r}: run without --gui (or under xvfb-run)")
