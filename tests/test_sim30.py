"""Held-out campaign sim30: the Gymnasium env and the World API from Python."""

from __future__ import annotations

import pytest

from neurovm.errors import NeurovmError
from neurovm.sim.world import World


def test_s30_a1_movement_penalty_of_a_closed_world_says_closed():
    # S30-A1: PyBullet's "Not connected to physics server." came out of a closed World
    world = World(3)
    world.close()
    with pytest.raises(NeurovmError, match="this World is closed"):
        world.movement_penalty()


@pytest.mark.parametrize("on_step", [5, "print"])
def test_s30_a2_move_to_refuses_an_on_step_that_is_not_a_function(on_step):
    # S30-A2: "'int' object is not callable", raised after the first step had been simulated
    with World(3) as world:
        world.reset([["b0", "b1"], [], []])
        with pytest.raises(TypeError, match="on_step must be a function of the step or None"):
            world.move_to([0.3] * 6, on_step=on_step)
        assert world.physics_steps == 0
        assert world.move_to([0.3] * 6).steps > 0


@pytest.mark.parametrize("towers", [None, 5, [None, [], []], [["b0"], 7, []], [{"b0"}, [], []]])
def test_s30_a3_world_reset_names_towers_that_are_not_lists(towers):
    # S30-A3: None or 5 (or a tower of them) said "object of type 'NoneType' has no len()";
    # a set (no order) was placed in whatever order it iterated
    with World(3) as world, pytest.raises(NeurovmError, match="must be a list of"):
        world.reset(towers)


def _problem(blocks: int, bases: int):
    import numpy as np

    from neurovm.blocks.problem import sample_problem

    return sample_problem(np.random.default_rng(1), blocks, bases)


def test_s30_a4_rollout_on_a_world_of_other_bases_names_both():
    # S30-A4: "towers must be a list of 5 towers (one per base), got [[], ['b0'], ...]"
    import numpy as np

    from neurovm.episode import rollout, solve

    problem = _problem(4, 7)
    with World(5) as world:
        with pytest.raises(ValueError, match="world has 5 bases, the problem 7"):
            rollout(world, problem, np.zeros((2, 6)))
        with pytest.raises(ValueError, match="world has 5 bases, the problem 7"):
            solve(problem, "rvm", "pybullet", world=world)


def test_s30_a5_solve_checks_its_setting_whatever_the_world():
    # S30-A5: setting="hard" (a string) was taken silently with a world given, and a
    # perturbed setting went unread with sim="none"
    from neurovm.episode import solve
    from neurovm.sim.perturb import HARD_WORLD

    problem = _problem(3, 5)
    with World(5) as world, pytest.raises(TypeError, match="setting must be a WorldSetting"):
        solve(problem, "rvm", "pybullet", world=world, setting="hard")
    with pytest.raises(ValueError, match="setting is for sim='pybullet'"):
        solve(problem, "rvm", "none", setting=HARD_WORLD)
    assert solve(problem, "rvm", "none")[0].symbolic_distance == 0


@pytest.mark.parametrize(("k", "num_bases", "err", "needle"), [
    (7, 7, ValueError, "base k must be from 0 to 6, got 7"),
    (-1, 7, ValueError, "base k must be from 0 to 6, got -1"),
    (1.5, 7, TypeError, "base k must be an integer"),
    ("0", 7, TypeError, "base k must be an integer"),
    (0, 7.0, TypeError, "num_bases must be an integer"),
    (0, None, TypeError, "num_bases must be an integer"),
])
def test_s30_a6_base_geometry_refuses_a_base_that_is_not_on_the_arc(k, num_bases, err, needle):
    # S30-A6: base 7 of 7, base -1 and base 1.5 were placed off the arc; "0" and None
    # failed in arithmetic
    from neurovm.sim import base_position, base_yaw

    for function in (base_position, base_yaw):
        with pytest.raises(err, match=needle):
            function(k, num_bases)


@pytest.mark.parametrize("num_bases", [0, 7.0, None])
def test_s30_a6_base_positions_names_a_bad_number_of_bases(num_bases):
    from neurovm.sim import base_positions

    with pytest.raises((TypeError, NeurovmError), match="num_bases must be"):
        base_positions(num_bases)


@pytest.mark.parametrize(("positions", "err", "needle"), [
    (None, TypeError, "positions must be a dict of block name"),
    ([1, 2], TypeError, "positions must be a dict of block name"),
    ({"b0": [0.1, 0.1]}, ValueError, "every centre must be \\[x, y, z\\]"),
    ({"b0": "abc"}, ValueError, "every centre must be \\[x, y, z\\]"),
    ({"b0": [float("nan"), 0.1, 0.01]}, ValueError, "a centre is not finite"),
])
def test_s30_a7_position_readings_refuse_bad_centres(positions, err, needle):
    # S30-A7: numpy's reshape / iteration errors, and a NaN cube read as standing on base 0
    from neurovm.sim import on_top_relation, towers_from_positions

    with pytest.raises(err, match=needle):
        on_top_relation(positions)
    with pytest.raises(err, match=needle):
        towers_from_positions(positions, 5)


def test_s30_a8_process_world_replaces_a_world_its_caller_closed():
    # S30-A8: the cached world, once closed, was handed out closed for the rest of the
    # process: every rollouts() after it said "this World is closed"
    import numpy as np

    from neurovm.episode import process_world, rollouts

    problem = _problem(3, 5)
    first = process_world(5)
    first.close()
    assert first.closed
    again = process_world(5)
    assert again is not first and not again.closed
    assert process_world(5) is again
    assert rollouts(problem, np.zeros((2, 6)), np.zeros((0, 2, 6))).steps.shape == (1,)


def test_s30_a9_rollouts_check_their_setting():
    # S30-A9: rollouts(..., world=w, setting="hard") ran, the setting unread; run_rollouts
    # said "'str' object has no attribute 'is_default'"
    import numpy as np

    from neurovm.episode import rollouts, run_rollouts

    problem = _problem(3, 5)
    with World(5) as world, pytest.raises(TypeError, match="setting must be a WorldSetting"):
        rollouts(problem, np.zeros((2, 6)), np.zeros((0, 2, 6)), world=world, setting="hard")
    with pytest.raises(TypeError, match="setting must be a WorldSetting"):
        run_rollouts([problem], [np.zeros((2, 6))], [np.zeros((0, 2, 6))], setting="hard")


@pytest.mark.parametrize("method", ["paper", "bogus"])
def test_s30_a10_pose_method_is_refused_in_the_symbolic_world(method):
    # S30-A10: machine_commands(..., sim="none", pose_method="bogus") ran, the method unread
    from neurovm.episode import machine_commands

    with pytest.raises(ValueError, match="pose_method is for sim='pybullet'"):
        machine_commands([_problem(3, 5)], "rvm", sim="none", pose_method=method)
    assert machine_commands([_problem(3, 5)], "rvm", sim="none").result(0).outcome == "halt"


def test_s30_a11_encode_towers_refuses_a_block_given_twice():
    # S30-A11: [["b0"], ["b0"]] was encoded as two cubes b0
    from neurovm.sim.env import encode_towers

    with pytest.raises(ValueError, match="block b0 appears twice"):
        encode_towers([["b0"], ["b0"]], 3, 3)
    with pytest.raises(ValueError, match="block b1 appears twice"):
        encode_towers([["b0", "b1"], ["b1"]], 3, 1)  # (the second b1 past the levels kept)
    assert encode_towers([["b0", "b2"], ["b1"]], 3, 1).tolist() == [[1], [2], [0]]


def test_s30_a12_numpy_integer_bases_are_integers():
    # S30-A12: World(np.int64(5)) and PoppyBlocksEnv(num_bases=np.int64(5)) said "num_bases
    # must be an integer from 2 to 10, got np.int64(5)"
    import numpy as np

    from neurovm.sim.env import PoppyBlocksEnv

    with World(np.int64(5)) as world:
        assert world.num_bases == 5 and type(world.num_bases) is int
    env = PoppyBlocksEnv(num_bases=np.int64(5), num_blocks=np.int64(3))
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
    finally:
        env.close()
    with pytest.raises(NeurovmError, match="num_bases must be an integer from 2 to 10"):
        World(np.int64(11))


@pytest.mark.parametrize(("k", "h"), [(-1, 0), ("a", 0), (0, -2), (1.0, 0), (True, 0)])
def test_s30_a13_place_symbols_refuse_a_place_that_is_not_one(k, h):
    # S30-A13: location_symbol(-1, 0) was 'l-1_0' and location_symbol("a", 0) 'la_0'
    from neurovm.blocks.vocabulary import location_symbol, pose_symbol

    with pytest.raises(ValueError, match="must be an integer >= 0"):
        location_symbol(k, h)
    with pytest.raises(ValueError, match="must be an integer >= 0"):
        pose_symbol(k, h, True)
    assert location_symbol(2, 1) == "l2_1" and pose_symbol(2, 1, False) == "to2_1"
