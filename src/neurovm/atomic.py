"""Atomic result files: readers see the old file or the whole new one, never a part.

Every result file of the project is written through here (house rule 5): to a temporary
file in the same folder, flushed to disk, then renamed over the target.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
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
        os.umask(mask := os.umask(0o022))
    return mask


def plain_write_mode(target: Path) -> int:
    """The mode ``open(target, "w")`` would leave: an existing file keeps its own, a new one
    gets 0666 less the umask. mkstemp's 0600 must not survive the rename: collaborators on
    a shared machine read the results."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except (OSError, ValueError):
        return 0o666 & ~_umask()


def checked_path(path: object, what: str = "path") -> str | os.PathLike[str]:
    """``path`` as a file name (bytes decoded as os.fsdecode does), else a TypeError naming
    it (api35 X7: None or 5 said pathlib's or open's "expected str, bytes or os.PathLike")."""
    if isinstance(path, bytes):
        return os.fsdecode(path)
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{what} must be a file name (a str or os.PathLike), got "
                        f"{type(path).__name__}")
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to; it replaces ``path`` on success
    and is removed on failure. ``suffix`` lets writers that go by extension (PNG, GIF)
    recognise the temporary file. An OS error becomes a one-line NeurovmError."""
    path = checked_path(path)
    target = Path(path)
    if not os.fspath(path) or target.name in ("", ".", ".."):
        raise NeurovmError(f"{show_path(path)}: name a file to write")
    try:
        # through a link, to the file it names (fuzz26 A5: the rename replaced the link itself)
        real = Path(os.path.realpath(target)) if target.is_symlink() else target
        _refuse_replacing_special(real, target)
        # the target's name cut to 96 bytes: a temporary name longer than the target made
        # names near the file system's 255-byte limit unwritable
        stem = real.name.encode("utf-8", "surrogateescape")[:96].decode("utf-8", "ignore")
        fd, name = tempfile.mkstemp(prefix=f".{stem}.{TEMP_MARK}", suffix=suffix,
                                    dir=real.parent)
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
        os.chmod(temp, plain_write_mode(real))
        os.replace(temp, real)
    except OSError as e:
        raise NeurovmError(f"{show_path(target)}: cannot write: {e.strerror or e}") from None
    finally:
        if temp.exists():
            temp.unlink()
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(real.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def _refuse_replacing_special(real: Path, target: Path) -> None:
    """rec33 X1: a FIFO, socket or device (``out.gif -> /dev/full``) was replaced by the
    rename with a regular file (as root, /dev/full itself), and the write said it succeeded."""
    with contextlib.suppress(FileNotFoundError, NotADirectoryError):
        mode = os.stat(real).st_mode
        if not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
            via = f" (a link to {show_path(real)})" if real != target else ""
            raise NeurovmError(f"{show_path(target)}{via}: is not a regular file (a FIFO, "
                               "socket or device); a result is written only to a file")


def open_records(path: str | os.PathLike[str]):
    """``path`` opened to append records with :func:`append_record` (unbuffered, binary); a
    symbolic or hard link is refused (:func:`refuse_shared_records`; fuzz16 B4: a resume
    appended through one to another run's trials.jsonl, outside the folder it had locked)."""
    refuse_shared_records(path)
    try:
        return open(path, "ab", buffering=0)
    except OSError as e:
        raise NeurovmError(f"{show_path(path)}: cannot write: {e.strerror or e}") from None


def refuse_shared_records(path: str | os.PathLike[str]) -> None:
    """A record file a run would append to (or cut a torn line from) that is another
    file's too: a symbolic link (fuzz16 B4), or a hard link, whose other name is in another
    run's folder (fuzz17 B3): a one-line NeurovmError, before anything is written."""
    how = None
    if os.path.islink(path):
        how = "is a symbolic link"
    else:
        with contextlib.suppress(OSError):
            if os.stat(path).st_nlink > 1:
                how = "has other names (a hard link)"
    if how is not None:
        raise NeurovmError(f"{show_path(path)}: {how}; a run appends only to its own folder's "
                           "records: copy the file in its place, or use another --out")


def append_record(f, path: str | os.PathLike[str], data: bytes) -> None:
    """Append one whole record ``data`` (a line) to ``f`` (from :func:`open_records`) and make
    it durable. On failure (a full disk) the file is cut back to where it was, so no torn
    line is left behind, and the error is one NeurovmError line naming ``path``."""
    fd = f.fileno()
    at = os.lseek(fd, 0, os.SEEK_END)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    except OSError as e:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, at)
        raise NeurovmError(f"{show_path(path)}: cannot write: {e.strerror or e}") from None


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """``text`` as UTF-8, a file name's undecodable bytes in it as those bytes (fuzz21 A2)."""
    write_bytes(path, text.encode("utf-8", "surrogateescape"))


def refuse_special(path: str | os.PathLike[str], what: str) -> None:
    """A one-line NeurovmError where ``path`` is a FIFO, a socket or a device, which a read
    of a result file or checkpoint would block on or never finish."""
    if os.path.exists(path) and not os.path.isfile(path) and not os.path.isdir(path):
        raise NeurovmError(f"{show_path(path)}: is not a regular file, not {what}")


def read_at_most(path: str | os.PathLike[str], limit: int) -> bytes:
    """At most ``limit + 1`` bytes of an input file (a program, a problem file), so that an
    endless one (``/dev/zero``) is seen as too large. A named pipe is opened without waiting
    for a writer: one that has none reads as empty at once instead of hanging, and one being
    written (``<(cat prog.nasm)``) is read as usual. OSError and ValueError (an embedded NUL)
    are the caller's to word."""
    fd = os.open(checked_path(path), os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    try:
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)  # a pipe with no writer reads as end of file
        with os.fdopen(fd, "rb", closefd=False) as f:
            return f.read(limit + 1)
    finally:
        os.close(fd)


class KeyGivenTwice(ValueError):
    """A record line's JSON object names one key twice (:func:`loads_record`)."""


def loads_record(line: str) -> object:
    """One record line as JSON; a key given twice is a KeyGivenTwice (a ValueError), as in
    a problem file: two readers must not read one line two ways (fuzz17 C6: last-wins)."""
    def pairs(items: list) -> dict:
        out = dict(items)
        if len(out) != len(items):
            raise KeyGivenTwice("a key given twice")
        return out

    return json.loads(line, object_pairs_hook=pairs)


def read_complete_lines(path: Path, what: str, *, repair: bool = False) -> list[str]:
    """The complete lines of an appended record file (``trials.jsonl``, ``problems.jsonl``):
    a torn last line (a run stopped while writing it) is left out, and ``repair`` truncates
    it away. Nothing there: no lines. A folder in its place, an unreadable file, one that is
    not UTF-8 text or a line longer than MAX_RECORD_LINE_BYTES: a one-line NeurovmError
    naming it as ``what``. Read line by line: a torn tail of gigabytes (fuzz17 B1: a 6 GB
    one took 6.5 GB of memory) is passed over, not held."""
    from neurovm.limits import MAX_RECORD_LINE_BYTES

    name = show_path(path)
    lines: list[bytes] = []
    try:
        if not path.exists():
            return []
        if path.is_dir():
            raise NeurovmError(f"{name}: is a folder, not {what}")
        refuse_special(path, what)
        with open(path, "rb") as f:
            end = 0  # where the complete lines end
            while raw := f.readline(MAX_RECORD_LINE_BYTES + 1):
                if raw.endswith(b"\n"):
                    lines.append(raw)
                    end += len(raw)
                elif len(raw) > MAX_RECORD_LINE_BYTES and _newline_follows(f):
                    raise NeurovmError(f"{name}:{len(lines) + 1}: not {what}: a line of more "
                                       f"than {MAX_RECORD_LINE_BYTES:,} bytes")
                else:  # the torn last line
                    break
            torn = f.seek(0, os.SEEK_END) > end
        if torn and repair:
            refuse_shared_records(path)
            with open(path, "r+b") as f:
                f.truncate(end)
                f.flush()
                os.fsync(f.fileno())
    except OSError as e:
        raise NeurovmError(f"{name}: cannot read: {e.strerror or e}") from None
    try:
        return [part for raw in lines for part in raw.decode("utf-8").splitlines()]
    except UnicodeDecodeError:
        raise NeurovmError(f"{name}: not {what}: the file is not UTF-8 text") from None


def _newline_follows(f, chunk: int = 2**20) -> bool:
    """Whether a line break lies between ``f``'s position and its end (read in chunks)."""
    while block := f.read(chunk):
        if b"\n" in block:
            return True
    return False


#: The file a running validate, train or survey holds locked in its result folder.
LOCK_FILE = ".neurovm.lock"


@contextlib.contextmanager
def folder_lock(out: Path, option: str = "--out") -> Iterator[None]:
    """Hold ``out`` for one run: an exclusive lock on ``out/.neurovm.lock`` (removed at the
    end; the system drops it if the process dies). A second run on the folder gets one line
    before it reads or writes anything (two at once mixed records). No ``flock``: no lock."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not on Linux or macOS
        yield
        return
    path = out / LOCK_FILE
    try:
        # never through a link: a dangling one would create its target outside ``out``
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError as e:
        why = f"{LOCK_FILE} is a symbolic link" if path.is_symlink() else e.strerror or e
        raise NeurovmError(f"{option} {show_path(out)}: cannot lock: {why}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise NeurovmError(f"{option} {show_path(out)} is in use by another neurovm run (it "
                           f"holds {LOCK_FILE}): wait for it to end, or use another {option}") from None
    except OSError:  # a file system without locks (some network mounts): run unlocked
        pass
    _sweep_temporaries(out)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


#: A temporary file of :func:`atomic_path`: ``.NAME.neurovm-`` + mkstemp's 8 characters +
#: a suffix; the mark keeps a user's own ``.env.20240101.bak`` from the sweep (fuzz20 A2).
TEMP_MARK = "neurovm-"
TEMPORARY = re.compile(r"\..+\.neurovm-[a-z0-9_]{8}\.[A-Za-z0-9]{1,4}")


def _sweep_temporaries(out: Path) -> None:
    """Remove what a run killed mid-write (``kill -9``, a power cut) left of atomic writes in
    the folder it now holds, and in its subfolders (fuzz16 C7: never cleaned up)."""
    subfolders = (d for d in out.iterdir() if d.is_dir() and not d.is_symlink()
                  and not (d / LOCK_FILE).exists())  # (not another run's folder, maybe live)
    for folder in (out, *subfolders):
        remove_temporaries(folder)


def remove_temporaries(folder: Path, names: list[str] | None = None) -> None:
    """Remove the temporaries of atomic writes in ``folder`` (of ``names`` only, if given)."""
    for f in folder.iterdir():
        if (TEMPORARY.fullmatch(f.name) and f.is_file() and not f.is_symlink()
                and (names is None or any(f.name.startswith(f".{n}.") for n in names))):
            with contextlib.suppress(OSError):
                f.unlink()
