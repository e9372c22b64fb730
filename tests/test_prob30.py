"""prob30: valid but unusual problem files given to solve, render and trace."""

from __future__ import annotations

import json

from clihelp import assert_one_line_error, invoke

ONE_BASE = {"bases": 1, "start": [["b0"]], "goal": [["b0"]]}
TALL = {"bases": 10, "max_height": 6,
        "start": [["b0", "b1", "b2", "b3", "b4", "b5"], ["b6"]] + [[]] * 8,
        "goal": [[]] * 8 + [["b5", "b4", "b3", "b2", "b1", "b0"], ["b6"]]}


def _file(tmp_path, name: str, problem: dict) -> str:
    path = tmp_path / name
    path.write_text(json.dumps(problem))
    return str(path)


def test_solve_in_pybullet_names_the_problem_file_that_does_not_fit(tmp_path) -> None:
    """A1: every other problem error of solve names the file (prob29 F5, and render names it
    for these very two); the PyBullet world's two did not: 'neurovm: error: the PyBullet
    world needs at least 2 bases ...'."""
    for name, problem, needle in (("one_base.json", ONE_BASE, "at least 2 bases"),
                                  ("tall.json", TALL, "max_height 3")):
        path = _file(tmp_path, name, problem)
        code, out, err = invoke("solve", path, "--sim", "pybullet", "--machine", "rvm")
        line = assert_one_line_error(code, err, needle)
        assert line.startswith(f"neurovm: error: {path}: "), line
        assert out == ""
        # the symbolic world takes both
        code, _, err = invoke("solve", path, "--machine", "rvm", "--json")
        assert code == 0, err
