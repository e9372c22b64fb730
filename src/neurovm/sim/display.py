"""Whether a PyBullet GUI client can start: it needs an X display that answers (PyBullet's
GUI connect otherwise prints "cannot connect to X server" and never returns)."""

from __future__ import annotations

import os
import sys

from neurovm.errors import NeurovmError


def x_display_reachable(display: str, timeout: float = 2.0) -> bool:
    """Whether an X server answers at ``display`` (``[host]:N[.S]``): :func:`x_display_problem`
    finds nothing wrong."""
    return x_display_problem(display, timeout) is None


def _cookie(number: str) -> tuple[bytes, bytes]:
    """The MIT-MAGIC-COOKIE-1 of display ``number`` in $XAUTHORITY (else ~/.Xauthority), as
    (name, data), or two empty strings: what Xlib would send, so a server that wants it
    answers the probe as it will answer PyBullet."""
    import struct

    path = os.environ.get("XAUTHORITY") or os.path.join(os.path.expanduser("~"), ".Xauthority")
    try:
        with open(path, "rb") as f:
            data = f.read(1 << 20)
    except OSError:
        return b"", b""
    i = 0
    try:
        while i + 2 <= len(data):
            i += 2  # (the family)
            fields = []
            for _ in range(4):  # address, number, name, data: each a length and its bytes
                (n,) = struct.unpack(">H", data[i:i + 2])
                fields.append(data[i + 2:i + 2 + n])
                i += 2 + n
            if fields[1].decode("ascii", "replace") == number and fields[2] == b"MIT-MAGIC-COOKIE-1":
                return fields[2], fields[3]
    except struct.error:  # (a torn file: no cookie)
        pass
    return b"", b""


def _setup_request(number: str) -> bytes:
    """X11's connection setup (little-endian, protocol 11.0), with the display's cookie."""
    import struct

    name, data = _cookie(number)

    def pad(b: bytes) -> bytes:
        return b + b"\0" * (-len(b) % 4)

    return struct.pack("<BxHHHHxx", 0x6C, 11, 0, len(name), len(data)) + pad(name) + pad(data)


def x_display_problem(display: str, timeout: float = 2.0) -> str | None:
    """What keeps a GUI client from ``display`` (``[host]:N[.S]``), or None: the local socket
    ``/tmp/.X11-unix/XN`` (Linux's abstract one first) for no host or ``unix``, else TCP port
    6000 + N of ``host``, must accept a connection and answer X11's connection setup (with
    the display's MIT-MAGIC-COOKIE-1, where the X authority file has one) with success
    (fuzz26 A1: a listener that accepted and closed, a stale ``ssh -X`` forward, let
    PyBullet's GUI connect spin for ever, deaf to SIGTERM)."""
    import socket

    host, sep, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not sep or not number.isdigit() or len(number) > 5:
        return "no X server answers"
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
                sock.sendall(_setup_request(number))
                reply = sock.recv(8)
        except (OSError, ValueError, OverflowError):
            continue
        if reply[:1] == b"\1":
            return None
        if reply[:1] in (b"\0", b"\2"):
            return "the X server refuses the connection (no authorisation?)"
        return "no X server answers"  # (closed, or not X11)
    return "no X server answers"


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
    problem = x_display_problem(display)
    if problem is not None:
        raise NeurovmError(f"--gui needs an X display, and {problem} at "
                           f"DISPLAY={display!r}: run without --gui (or under xvfb-run)")
