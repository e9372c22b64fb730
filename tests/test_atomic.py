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
    from neurovm.atomic import check_out_dir
    from neurovm.errors import NeurovmError

    link = tmp_path / "dang"
    link.symlink_to(tmp_path / "missing")
    with pytest.raises(NeurovmError, match="a symbolic link to .*missing.*, which does not exist"):
        check_out_dir(link)
    (tmp_path / "missing").mkdir()
    assert check_out_dir(link) == link
