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


def test_the_two_machines_traces_read_the_same_where_they_are_equal(tmp_path) -> None:
    """A2: the NVM's joint angles of -4e-9 rad showed as -0.00 where the RVM's 0 showed
    +0.00, so two tables of equal traces (compare: 'traces equal at every tick') differed."""
    path = _file(tmp_path, "one.json", {"bases": 2, "start": [["b0"], []], "goal": [[], ["b0"]]})
    code, out, err = invoke("compare", path)
    assert code == 0 and "traces equal at every tick" in err, err
    tables = {}
    for machine in ("rvm", "nvm"):
        code, out, err = invoke("trace", path, "--start", "0", "--ticks", "1000", "--machine",
                                machine, "--registers", "ipt,tar,jnt")
        assert code == 0, err
        tables[machine] = out
    assert "-0.00" not in tables["nvm"]
    assert tables["rvm"] == tables["nvm"]


def test_signed_keeps_the_sign_of_what_does_not_round_to_zero() -> None:
    from neurovm.trace import signed

    assert [signed(x) for x in (-4e-9, -0.0, 0.004, -0.004)] == ["+0.00"] * 4
    assert [signed(x) for x in (-0.006, 1.234, -1.5)] == ["-0.01", "+1.23", "-1.50"]
    assert signed(-3e-5, 4) == "+0.0000" and signed(-3e-4, 4) == "-0.0003"


def test_render_does_not_point_to_a_sim_flag_it_lacks(tmp_path) -> None:
    """A3: render refused these problems (valid13 F6: the rule of solve --sim pybullet) with
    solve's advice, "run it with --sim none": render has no --sim (its --sim is an error)."""
    for name, problem, needle in (("one_base.json", ONE_BASE, "at least 2 bases"),
                                  ("tall.json", TALL, "max_height 3")):
        path = _file(tmp_path, name, problem)
        png = tmp_path / (name + ".png")
        code, _, err = invoke("render", path, "--out", str(png))
        line = assert_one_line_error(code, err, path, needle, "`neurovm solve --sim none`")
        assert "with --sim none" not in line
        assert not png.exists()
        code, _, err = invoke("render", path, "--out", str(png), "--sim", "none")
        assert code == 2 and "No such option" in err, err


def test_float16_is_refused_where_its_recalled_keys_move_the_joint_angles() -> None:
    """A4: the precision check recalled the joint table from clean +-1 keys, but a key
    register recalled in float16 holds tanh(1) / tanh(1) = 1 + 2**-10: on 2, 4, 5 and 6
    bases (--sim none) it passed and the NVM's jnt came back [-0.300293, 0.300293, ...]
    against the RVM's [-0.3, 0.3, ...] (3e-4 past the traces' 1e-4) from tick 72 on."""
    import pytest
    import torch

    from neurovm.blocks.problem import Problem
    from neurovm.episode import run_machine
    from neurovm.nvm.capacity import CapacityError
    from neurovm.nvm.learning import sigma
    from neurovm.trace import first_divergence

    assert sigma(torch.ones(1, dtype=torch.float16)).item() == 1.0  # (the grad path's sigma)
    assert (torch.ones(1, dtype=torch.float16).tanh()
            * torch.tensor(1 / 0.7615941559557649, dtype=torch.float16)).item() == 1 + 2**-10
    for bases in (2, 4):
        p = Problem(bases=bases, start=[["b0", "b1"]] + [[]] * (bases - 1),
                    goal=[["b1", "b0"]] + [[]] * (bases - 1))
        with pytest.raises(CapacityError, match=r"'jnt' in float16 .* off its vector by "
                           r".*run in float32 or float64"):
            run_machine(p, "nvm", dtype="float16")
        rvm = run_machine(p, "rvm", trace=True)
        for dtype in ("float32", "float64"):  # (sigma(+-1) is +-1 there: nothing changes)
            nvm = run_machine(p, "nvm", trace=True, dtype=dtype)
            assert first_divergence(rvm.trace, nvm.trace) is None
