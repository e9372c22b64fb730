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


def _entries(path: str) -> list[tuple[int, bytes, str, bytes, bytes]]:
    """An X authority file's entries (family, address, display number, name, data); none
    where it is not a regular file (fuzz27 D4: a FIFO blocked) or is torn."""
    import stat
    import struct

    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError:
        return []
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return []
        data = os.read(fd, 1 << 20)
    except OSError:
        return []
    finally:
        os.close(fd)
    out, i = [], 0
    try:
        while i + 2 <= len(data):
            (family,) = struct.unpack(">H", data[i:i + 2])
            i += 2
            fields = []
            for _ in range(4):  # address, number, name, data: each a length and its bytes
                (n,) = struct.unpack(">H", data[i:i + 2])
                fields.append(data[i + 2:i + 2 + n])
                i += 2 + n
            out.append((family, fields[0], fields[1].decode("ascii", "replace"), *fields[2:]))
    except struct.error:  # (a torn file: the entries before the tear)
        pass
    return out


def _cookie(host: str, number: str) -> tuple[bytes, bytes]:
    """The MIT-MAGIC-COOKIE-1 Xlib would send to display ``number`` of ``host``, as (name,
    data), or two empty strings: from $XAUTHORITY (else ~/.Xauthority), the entry of this
    machine (a local display, or localhost) or of the host's IPv4 address, else a wildcard
    one (fuzz27 D1: the first entry of the number was another machine's)."""
    import socket

    path = os.environ.get("XAUTHORITY") or os.path.join(os.path.expanduser("~"), ".Xauthority")
    local = host in ("", "unix", "localhost", "::1") or host.startswith("127.")
    want = []
    if local:
        want.append((256, socket.gethostname().encode()))  # FamilyLocal
    else:
        try:
            want.append((0, socket.inet_aton(host)))  # FamilyInternet
        except OSError:
            pass
    entries = [e for e in _entries(path) if e[3] == b"MIT-MAGIC-COOKIE-1"
               and e[2] in (number, "")]
    for family, address in want:
        for e in entries:
            if e[0] == family and e[1] == address:
                return e[3], e[4]
    wild = next((e for e in entries if e[0] == 65535), None)  # FamilyWild
    return (wild[3], wild[4]) if wild else (b"", b"")


def _setup_request(host: str, number: str) -> bytes:
    """X11's connection setup (little-endian, protocol 11.0), with the display's cookie."""
    import struct

    name, data = _cookie(host, number)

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
                sock.sendall(_setup_request(host.strip("[]"), number))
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
