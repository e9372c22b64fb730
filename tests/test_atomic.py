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
