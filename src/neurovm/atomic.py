"""Atomic result files: readers see the old file or the whole new one, never a part.

Every result file of the project is written through here (house rule 5): to a temporary
file in the same folder, flushed to disk, then renamed over the target.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

from neurovm.errors import NeurovmError, show_path

_UMASK_LOCK = threading.Lock()


def _umask() -> int:
    """The process's umask (reading it means setting it: done under a lock, put back)."""
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


def plain_write_mode(target: Path) -> int:
    """The mode ``open(target, "w")`` would leave: an existing file keeps its own, a new one
    gets 0666 less the umask. mkstemp's 0600 must not survive the rename: collaborators on
    a shared machine read the results."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except (OSError, ValueError):
        return 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to; it replaces ``path`` on success
    and is removed on failure. ``suffix`` lets writers that go by extension (PNG, GIF)
    recognise the temporary file. An OS error becomes a one-line NeurovmError."""
    target = Path(path)
    if not os.fspath(path) or target.name in ("", ".", ".."):
        raise NeurovmError(f"{show_path(path)}: name a file to write")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    except OSError as e:
        raise NeurovmError(f"{show_path(target)}: cannot write: {e.strerror or e}") from None
    except ValueError:  # an embedded NUL
        raise NeurovmError(f"{show_path(target)}: cannot write: not a valid path") from None
    os.close(fd)
    temp = Path(name)
    try:
        yield temp
        with open(temp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(temp, plain_write_mode(target))
        os.replace(temp, target)
    except OSError as e:
        raise NeurovmError(f"{show_path(target)}: cannot write: {e.strerror or e}") from None
    finally:
        if temp.exists():
            temp.unlink()
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(target.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike[str], text: str) -> None:
    write_bytes(path, text.encode("utf-8"))
