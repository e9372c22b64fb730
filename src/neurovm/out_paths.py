"""Result paths checked before a command's work starts: an ``--out`` folder that can be
made, a result file that can be written, a run folder's files and folders that are not in
each other's way (moved here from :mod:`neurovm.atomic`, which writes them)."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from neurovm.atomic import TEMP_MARK, refuse_special
from neurovm.errors import NeurovmError, show_path


def _stat(p: Path) -> os.stat_result | None:
    """``os.stat(p)``, None where nothing is there (or a file stands where a folder would)."""
    try:
        return os.stat(p)
    except (FileNotFoundError, NotADirectoryError):
        return None


def check_out_dir(path: str | os.PathLike[str], option: str = "--out") -> Path:
    """``path`` as a folder for results that exists or can be created, checked without
    creating anything; else a one-line NeurovmError (empty name, a file in the way, no
    permission, a name too long). The CLI checks ``--out`` with it while parsing flags."""
    text = os.fspath(path)
    where = f"{option} {show_path(text)}"
    if not str(text).strip():
        raise NeurovmError(f"{where}: name a folder (an empty name would write into the "
                           "current folder)")
    if "\0" in str(text):
        raise NeurovmError(f"{where}: not a valid path")
    bad = next((c for c in str(text) if "\udc80" <= c <= "\udcff"), None)
    if bad is not None:  # (fuzz21 A2: tensorboard's writer could not encode it, a traceback)
        raise NeurovmError(f"{where}: the name is not UTF-8 (byte 0x{ord(bad) - 0xdc00:02x}): rename it")
    p = Path(text)
    try:
        st = _stat(p)
        if st is not None:
            if not stat.S_ISDIR(st.st_mode):
                raise NeurovmError(f"{where}: exists and is not a folder")
            if not os.access(p, os.W_OK | os.X_OK):
                raise NeurovmError(f"{where}: the folder is not writable")
            return p
        if os.path.islink(p):  # a link to nothing: mkdir would fail on it later
            raise NeurovmError(f"{where}: a symbolic link to {show_path(os.readlink(p))}, "
                               "which does not exist: create that folder, or use another path")
        parent = p.absolute().parent
        while _stat(parent) is None and parent != parent.parent:
            parent = parent.parent
        st = _stat(parent)
    except OSError as e:  # a name too long, a loop of links, no permission to look
        raise NeurovmError(f"{where}: cannot create the folder: {e.strerror or e}") from None
    if st is None or not stat.S_ISDIR(st.st_mode):
        raise NeurovmError(f"{where}: cannot create the folder: {show_path(parent)} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise NeurovmError(f"{where}: cannot create the folder: {show_path(parent)} is not "
                           "writable")
    return p


def check_out_file(path: str | os.PathLike[str], suffixes: tuple[str, ...],
                   option: str = "--out") -> Path:
    """``path`` as a result file a command can write at its end, checked before its work
    starts: one of ``suffixes`` (lower case, with the dot), not a folder, in a folder that
    exists and is writable; else a one-line NeurovmError."""
    text = os.fspath(path)
    where = f"{option} {show_path(text)}"
    p = Path(text)
    if not str(text).strip() or "\0" in str(text) or p.suffix.lower() not in suffixes:
        raise NeurovmError(f"{where}: write a {' or '.join(suffixes)} file")
    if text.endswith(os.sep) or (os.altsep and text.endswith(os.altsep)):  # (fuzz16 C3)
        raise NeurovmError(f"{where}: a name ending in {os.sep} is a folder; name a file")
    try:
        if p.is_dir():
            raise NeurovmError(f"{where}: is a folder")
        if p.is_symlink():  # (rec33 X8: a loop of links, ELOOP here, was found after the
            with contextlib.suppress(FileNotFoundError):  # work; a dangling one is fine)
                os.stat(p)
        # a link's own folder is not where it is written (fuzz26 A5: a dangling one)
        parent = (Path(os.path.realpath(p)) if p.is_symlink() else p.absolute()).parent
        if not parent.is_dir():
            up = next((a for a in parent.parents if a.exists()), None)
            if parent.exists() or (up is not None and not up.is_dir()):
                raise NeurovmError(f"{where}: cannot write: {show_path(parent if parent.exists() else up)}"
                                   " is a file, not a folder")
            raise NeurovmError(f"{where}: cannot write: no folder {show_path(parent)}")
    except OSError as e:  # a name too long, a loop of links
        raise NeurovmError(f"{where}: cannot write: {e.strerror or e}") from None
    if not can_make_files(parent):
        raise NeurovmError(f"{where}: cannot write: {show_path(parent)} is not writable")
    if os.path.exists(p) and not os.path.isfile(p):  # (rec33 X1: a FIFO or a device, or a
        raise NeurovmError(f"{where}: is not a regular file (a FIFO, socket or device); "
                           "name a file")  # link to one, was replaced after the work)
    try:  # (rec33 X5: an immutable or read-only file there was found after the episode)
        refuse_unwritable(p, option)
    except NeurovmError as e:
        raise NeurovmError(f"{option} {e}") from None
    return p


def can_make_files(folder: Path) -> bool:
    """Whether a file can be made in ``folder``: a real temporary one, made and removed
    (fuzz26 A12: os.access says yes to root on a read-only or /proc folder, and the episode
    ran before the write failed)."""
    try:
        fd, name = tempfile.mkstemp(prefix=f".probe.{TEMP_MARK}", suffix=".tmp", dir=folder)
    except (OSError, ValueError):
        return False
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)
    return True


def check_written_files(out: Path, files: tuple[str, ...] = (),
                        folders: tuple[str, ...] = ()) -> None:
    """Before a run writes into ``out``: one line (NeurovmError) for a folder where it writes
    one of ``files``, a file where it writes one of ``folders``, or a ``folders`` it cannot
    write into; so nothing is written first."""
    for name, want_dir in [(f, False) for f in files] + [(f, True) for f in folders]:
        p = out / name
        if want_dir and p.is_symlink():  # (fuzz18 B3: another run's figures/ redrawn through it)
            raise NeurovmError(f"{show_path(p)} is a symbolic link; a run writes only into its "
                               "own folder: put a folder in its place, or use another --out")
        if p.exists() and p.is_dir() != want_dir:
            raise NeurovmError(f"{show_path(p)} is {'a file' if want_dir else 'a folder'} "
                               "where this run writes its own: move it away, or use another --out")
        if want_dir and p.is_dir() and not os.access(p, os.W_OK | os.X_OK):
            # (found here, not after the run's work: fuzz15 F1/F2, a read-only figures/)
            raise NeurovmError(f"{show_path(p)}: the folder is not writable, and this run "
                               "writes into it: make it writable, or use another --out")
        if not want_dir:
            refuse_special(p, "a file this run writes: move it away, or use another --out")
        for q in (sorted(p.iterdir()) if want_dir and p.is_dir() else [p]):
            refuse_unwritable(q)  # (fuzz16 B7: an immutable figure, found after the work)


def refuse_unwritable(path: Path, option: str = "--out") -> None:
    """One line (NeurovmError) where a file a run will replace cannot be written (immutable,
    or read-only for this user), or where its name is longer than the file system takes:
    found before the run's work, not after. ``option`` is the flag that named it."""
    limit = 255
    with contextlib.suppress(OSError, ValueError):
        limit = os.pathconf(path.parent if path.parent.exists() else ".", "PC_NAME_MAX")
    if len(os.fsencode(path.name)) > limit:
        raise NeurovmError(f"{show_path(path)}: the file name is longer than the {limit} bytes "
                           "a name may have here: give the folder a shorter name")
    if path.is_file() and not path.is_symlink():
        try:
            os.close(os.open(path, os.O_WRONLY | os.O_APPEND))
        except OSError as e:
            raise NeurovmError(f"{show_path(path)}: cannot write: {e.strerror or e} (a file this "
                               f"run replaces): make it writable, or use another {option}") from None
    real = Path(os.path.realpath(path)) if path.is_symlink() else None  # written through it
    if real is not None and not real.parent.is_dir():  # (fuzz26 A5: a dangling link)
        raise NeurovmError(f"{show_path(path)}: cannot write: a symbolic link to "
                           f"{show_path(os.readlink(path))}, whose folder does not exist")
    if real is not None and not can_make_files(real.parent):  # (fuzz27 D2: found after)
        raise NeurovmError(f"{show_path(path)}: cannot write: a symbolic link into "
                           f"{show_path(real.parent)}, where no file can be made")


def make_out_dir(path: str | os.PathLike[str], option: str = "--out") -> Path:
    """Create folder ``path`` (and its parents) for results, when a command starts its
    work; a one-line NeurovmError if it cannot be (see :func:`check_out_dir`)."""
    p = check_out_dir(path, option)
    where = f"{option} {show_path(path)}"
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise NeurovmError(f"{where}: exists and is not a folder") from None
    except OSError as e:
        raise NeurovmError(f"{where}: cannot create the folder: {e.strerror or e}") from None
    if not p.is_dir():
        raise NeurovmError(f"{where}: exists and is not a folder")
    return p
