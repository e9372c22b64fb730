"""Result files are replaced whole or not at all."""

from __future__ import annotations

import pytest

from neurovm.atomic import atomic_path, write_text
from neurovm.errors import NeurovmError


def test_success_replaces_and_leaves_no_temporary(tmp_path):
    f = tmp_path / "out.json"
    f.write_text("old")
    write_text(f, "new")
    assert f.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_failure_keeps_the_old_file(tmp_path):
    f = tmp_path / "out.png"
    f.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(f, suffix=".png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_text("half")
        raise RuntimeError("writer died")
    assert f.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]


def test_unwritable_folder_is_a_user_error(tmp_path):
    with pytest.raises(NeurovmError, match="cannot write"):
        write_text(tmp_path / "missing" / "x.json", "{}")


def test_a_name_at_the_file_systems_limit_can_be_written(tmp_path):
    """The temporary file beside the target was named after the whole target, so a valid
    255-byte name could not be written ("File name too long")."""
    from neurovm.atomic import write_text

    target = tmp_path / ("z" * 251 + ".png")
    write_text(target, "x")
    assert target.read_text() == "x"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


def test_a_dangling_symlink_as_an_output_folder_is_named_as_such(tmp_path):
    """It was refused only when the run started, as "exists and is not a folder"."""
    from neurovm.errors import NeurovmError
    from neurovm.out_paths import check_out_dir

    link = tmp_path / "dang"
    link.symlink_to(tmp_path / "missing")
    with pytest.raises(NeurovmError, match="a symbolic link to .*missing.*, which does not exist"):
        check_out_dir(link)
    (tmp_path / "missing").mkdir()
    assert check_out_dir(link) == link


def test_a_record_that_does_not_fit_leaves_no_torn_line(tmp_path, monkeypatch):
    """fuzz15 F11: a full disk during validate's append left half a trial line and the
    message named no file. append_record writes a line whole or not at all."""
    import errno
    import os
    import types

    from neurovm import atomic
    from neurovm.atomic import append_record, open_records

    path = tmp_path / "trials.jsonl"
    with open_records(path) as f:
        append_record(f, path, b'{"a":1}\n')
        room = [5]  # bytes the disk takes before it is full

        def write(fd, data):
            if not room[0]:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            n = min(len(data), room[0])
            room[0] -= n
            return os.write(fd, bytes(data[:n]))

        fake = types.SimpleNamespace(**{k: getattr(os, k) for k in dir(os)
                                        if not k.startswith("__")})
        fake.write = write
        monkeypatch.setattr(atomic, "os", fake)
        with pytest.raises(NeurovmError, match=r"trials.jsonl: cannot write: No space left"):
            append_record(f, path, b'{"b":2222222}\n')
        monkeypatch.undo()
        assert path.read_bytes() == b'{"a":1}\n'
        append_record(f, path, b'{"c":3}\n')  # appends after the whole lines
    assert path.read_bytes() == b'{"a":1}\n{"c":3}\n'


def test_record_files_are_read_line_by_line_and_a_torn_tail_is_passed_over(tmp_path, monkeypatch):
    """fuzz17 B1: trials.jsonl was read whole, so a torn tail of 6 GB took 6.5 GB of memory
    (and a larger one the machine's). Lines are read one at a time up to
    MAX_RECORD_LINE_BYTES: a longer torn tail is skipped unread and cut by ``repair``; a
    longer line followed by more lines is no record file."""
    from neurovm import limits
    from neurovm.atomic import read_complete_lines

    monkeypatch.setattr(limits, "MAX_RECORD_LINE_BYTES", 64)
    f = tmp_path / "trials.jsonl"
    f.write_bytes(b'{"a": 1}\n\n{"b": "\xc3\xa9"}\r\n' + b"\0" * 10_000)
    assert read_complete_lines(f, "a trials file") == ['{"a": 1}', "", '{"b": "\u00e9"}']
    assert f.stat().st_size > 10_000  # not repaired unless asked
    assert read_complete_lines(f, "a trials file", repair=True) == ['{"a": 1}', "", '{"b": "\u00e9"}']
    assert f.read_bytes() == b'{"a": 1}\n\n{"b": "\xc3\xa9"}\r\n'
    f.write_bytes(b'{"a": 1}\n' + b"x" * 65 + b'\n{"c": 2}\n')
    with pytest.raises(NeurovmError, match=r"trials.jsonl:2: not a trials file: a line of more than 64 bytes"):
        read_complete_lines(f, "a trials file", repair=True)
    f.write_bytes(b'{"a": 1}\n' + b"x" * 64 + b"\n")  # at the limit: a line like any other
    assert read_complete_lines(f, "a trials file") == ['{"a": 1}', "x" * 64]
