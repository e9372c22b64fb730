"""Atomic result files: readers see the old file or the whole new one, never a part.

Every result file of the project is written through here (house rule 5): to a temporary
file in the same folder, flushed to disk, then renamed over the target.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from neurovm.errors import NeurovmError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to; it replaces ``path`` on success
    and is removed on failure. ``suffix`` lets writers that go by extension (PNG, GIF)
    recognise the temporary file. An OS error becomes a one-line NeurovmError."""
    target = Path(path)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    except OSError as e:
        raise NeurovmError(f"{target}: cannot write: {e.strerror or e}") from None
    os.close(fd)
    temp = Path(name)
    try:
        yield temp
        with open(temp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(temp, target)
    except OSError as e:
        raise NeurovmError(f"{target}: cannot write: {e.strerror or e}") from None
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
