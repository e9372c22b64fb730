"""limits36: bounds the CLI enforces that the README's "Limits of inputs" table left out
(docs36's report: train's held-out sizes and --penalty-discount). Each range the table now
states is checked against the command's own refusal just past it and its acceptance at it."""

from __future__ import annotations

import re

import pytest

from clihelp import ROOT, assert_one_line_error, invoke

README = (ROOT / "README.md").read_text(encoding="utf-8")
FLAGS = ("--heldout-problems", "--heldout-noisy", "--heldout-every", "--penalty-discount")


def limits_row(flag: str) -> str:
    section = README.split("## Limits of inputs", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in section.splitlines() if ln.startswith("| `train") and f"`{flag}`" in ln
            or ln.startswith(f"| `train {flag}`")]
    assert len(rows) == 1, (flag, rows)
    return rows[0]


def stated_range(flag: str) -> str:
    """The range the row gives this flag: its flags and ranges are listed in one order."""
    row = limits_row(flag)
    names, accepted = row.strip("|").split("|")[:2]
    flags = re.findall(r"--[a-z-]+", names)
    ranges = [r.strip() for r in accepted.split(";")[0].split(" / ")]
    assert len(flags) == len(ranges), (flags, ranges)
    return ranges[flags.index(flag)]


@pytest.mark.parametrize("flag", FLAGS)
def test_the_limits_table_states_each_train_bound(flag):
    assert stated_range(flag)  # the table names the flag with a range


@pytest.mark.parametrize(("flag", "past"), [("--heldout-problems", "257"),
                                            ("--heldout-noisy", "129"),
                                            ("--heldout-every", "1000001"),
                                            ("--penalty-discount", "0")])
def test_the_stated_bound_is_the_one_train_refuses_past(flag, past, tmp_path):
    code, _, err = invoke("train", flag, past, "--out", str(tmp_path / "run"))
    line = assert_one_line_error(code, err, flag)
    said = stated_range(flag)
    if flag == "--penalty-discount":
        assert said == "(0, 1]" and "(0, 1]" in line, (said, line)
    else:
        lo, hi = (s.strip() for s in said.split("–"))
        assert f"{lo}..{hi}" in line, (said, line)  # click writes the range lo..hi
    assert not (tmp_path / "run").exists()


def test_the_stated_upper_bounds_are_accepted_by_the_parser(tmp_path):
    """At the bound the flags parse (the run then stops at a later check, a --trainable that
    names no connection, so nothing is trained here)."""
    code, _, err = invoke("train", "--heldout-problems", "256", "--heldout-noisy", "128",
                          "--heldout-every", "1000000", "--penalty-discount", "1",
                          "--trainable", "nope", "--out", str(tmp_path / "run"))
    assert_one_line_error(code, err, "--trainable")
    assert not (tmp_path / "run").exists()
