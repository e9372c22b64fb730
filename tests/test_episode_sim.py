"""Machine and world in closed loop (issue 4): both machines solve a 3-block problem in PyBullet."""

from __future__ import annotations

import numpy as np
import pytest

from neurovm.blocks.problem import Problem
from neurovm.episode import solve

pytestmark = pytest.mark.sim

THREE_BLOCKS = Problem.from_json({
    "bases": 7,
    "start": [["b0", "b1"], [], [], ["b2"], [], [], []],
    "goal": [[], ["b2", "b0", "b1"], [], [], [], [], []],
})


@pytest.fixture(scope="module")
def episodes():
    from neurovm.sim.world import World

    out = {}
    with World(7) as world:
        for m in ("rvm", "nvm"):
            ep, res = solve(THREE_BLOCKS, m, "pybullet", world=world)
            out[m] = (ep, res, world.block_positions())
    return out


@pytest.mark.parametrize("machine", ["rvm", "nvm"])
def test_three_block_problem_solved_in_pybullet(episodes, machine):
    ep, _, _ = episodes[machine]
    assert ep.outcome == "halt"
    assert ep.symbolic_distance == 0, ep.final
    assert ep.agrees, (ep.final, ep.program_final)
    assert ep.missing_pairs == []
    assert ep.movement_penalty is not None and ep.movement_penalty >= 0
    assert ep.physics_steps > 0 and len(ep.penalties) == ep.motions


TEN_ON_THE_GROUND = Problem.from_json({
    "bases": 10, "start": [[f"b{9 - k}"] for k in range(10)],
    "goal": [["b3", "b1", "b0"], ["b9", "b2", "b8"], ["b5", "b6", "b4"], ["b7"], [], [], [], [], [],
             []]})


def test_a_cube_slid_off_its_tower_is_named_and_the_world_disagrees():
    """valid13 F1: 10 blocks on 10 bases, the RVM's commands in PyBullet: b0 ends beside b1,
    not on it (the eq. 10 pairs lack (b1, b0): distance 1). The towers drawn from the cube
    positions may still stack it, so the result names the missing pair, and `agrees` (world
    and program) compares the on-top pairs too: it is false here. Independently: the missing
    pairs are the goal's pairs the rollout's own pair set lacks."""
    from neurovm.blocks.distance import on_top_pairs
    from neurovm.episode import machine_commands, rollout
    from neurovm.sim.world import World

    ep, _ = solve(TEN_ON_THE_GROUND, "rvm", "pybullet")
    assert ep.symbolic_distance == len(ep.missing_pairs) == 1
    assert ep.missing_pairs == [["b1", "b0"]] and not ep.agrees
    cmd = machine_commands([TEN_ON_THE_GROUND], "rvm", sim="pybullet").commands[0]
    with World(10) as world:
        ro = rollout(world, TEN_ON_THE_GROUND, cmd.joints)
    assert sorted(map(list, on_top_pairs(TEN_ON_THE_GROUND.goal) - set(ro.pairs))) == \
        ep.missing_pairs


def test_both_machines_send_the_same_joint_commands(episodes):
    r = episodes["rvm"][1].outputs["jnt"]
    n = episodes["nvm"][1].outputs["jnt"]
    assert [t for t, _ in r] == [t for t, _ in n]
    np.testing.assert_allclose([v for _, v in n], [v for _, v in r], atol=1e-5)
    # ... so the world ends in (almost) the same place
    pr, pn = episodes["rvm"][2], episodes["nvm"][2]
    for b in pr:
        np.testing.assert_allclose(pn[b], pr[b], atol=2e-3)


def _move_cube(world, name: str, xyz) -> None:
    import pybullet as pb

    body = world.cube_ids[name]
    _, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
    pb.resetBasePositionAndOrientation(body, list(xyz), orientation,
                                       physicsClientId=world.client)


def test_symbolic_distance_is_eq10_pairs_not_the_towers_reading():
    """A cube knocked off its tower, lying beside it, is on top of nothing (eq. 10)."""
    from neurovm.blocks.problem import symbolic_distance, symbolic_distance_of_pairs
    from neurovm.episode import final_pairs
    from neurovm.sim.world import CUBE_SIDE, World

    goal = [["b0", "b1"], [], []]
    with World(3) as world:
        world.reset(goal)
        bottom = world.block_positions()["b0"]
        top = world.block_positions()["b1"]
        assert symbolic_distance_of_pairs(goal, final_pairs(world)) == 0
        # 15 mm off the top, onto the ground beside the tower
        _move_cube(world, "b1", (bottom[0] + 0.015, bottom[1], CUBE_SIDE / 2))
        assert symbolic_distance_of_pairs(goal, final_pairs(world)) == 1
        # the towers reading no longer stacks the stray cube back onto its neighbour (the
        # old error; metric36 X1: it still did in `final`): it lies on a base of its own
        assert symbolic_distance(goal, world.towers()) == 1
        # put back on top, off centre but within s/2 in x and y
        _move_cube(world, "b1", (bottom[0] + 0.009, bottom[1] - 0.009, top[2]))
        assert symbolic_distance_of_pairs(goal, final_pairs(world)) == 0


def test_rollouts_of_problems_come_back_in_problem_order_whatever_runs_first():
    """run_rollouts hands the longest problem out first (expected_steps) and still returns
    each problem's episodes at its index: the same numbers as each problem rolled out alone."""
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, rollouts, run_rollouts
    from neurovm.episode.rollout import expected_steps

    rng = np.random.default_rng(3)
    problems = [sample_problem(rng, n, 4) for n in (2, 4, 3)]
    joints = [c.joints for c in machine_commands(problems, "rvm", sim="pybullet").commands]
    noise = [0.0174 * rng.standard_normal((1, *j.shape)) for j in joints]
    expected = [expected_steps(j) for j in joints]
    assert sorted(expected, reverse=True) != expected  # the order is exercised
    together = run_rollouts(problems, joints, noise, workers=2)
    for p, j, z, e, got in zip(problems, joints, noise, expected, together):
        alone = rollouts(p, j, z)
        np.testing.assert_array_equal(got.penalties, alone.penalties)
        np.testing.assert_array_equal(got.distance, alone.distance)
        np.testing.assert_array_equal(got.steps, alone.steps)
        # the estimate the order comes from: within 2 % of the noiseless episode's steps
        assert abs(int(alone.steps[0]) - e) <= 0.02 * e
    # fuzz22 B3: one episode's noise [T, 6] ran T episodes, each a constant row; a list of
    # fewer joints than problems gave fewer results
    with pytest.raises(ValueError, match=r"noise must be \[K, T, 6\]"):
        rollouts(problems[0], joints[0], noise[0][0])
    with pytest.raises(ValueError, match="3 problems need as many joints and noise arrays"):
        run_rollouts(problems, joints[:1], noise, workers=1)
    assert len(rollouts(problems[0], joints[0], noise[0][:0]).distance) == 1  # K = 0


def test_the_episode_calls_name_a_bad_argument():
    """fuzz22 C2: rollout with world None or joints "abc", and machine_commands given one
    Problem, failed deep in numpy or Python."""
    from neurovm.episode import machine_commands, rollout
    from neurovm.sim.world import World

    with pytest.raises(TypeError, match="one problem as \\[problem\\]"):
        machine_commands(THREE_BLOCKS, "rvm")
    import torch

    for kw, needle in (({"dtype": torch.float32}, "dtype must be 'float16'"),  # (fuzz23 C2)
                       ({"weights": [1]}, "weights must be a dict"),
                       ({"grad": "no"}, "grad must be True or False"),
                       ({"trace": "no"}, "trace must be True or False")):
        with pytest.raises(TypeError, match=needle):
            machine_commands([THREE_BLOCKS], "nvm", **kw)
    from neurovm.episode import rollouts, run_rollouts

    for kw, kind, needle in (({"max_ticks": 0}, ValueError, "max_ticks must be at least 1"),
                             ({"device": "meta"}, ValueError, "'meta' cannot run the NVM"),
                             ({"weights": {"nope": torch.zeros(1)}}, ValueError,
                              "weights: 'nope' is not a connection of the program")):
        with pytest.raises(kind, match=needle):  # (fuzz23 C2: accepted, or torch's KeyError)
            machine_commands([THREE_BLOCKS], "nvm", **kw)
    z = np.zeros((1, 2, 6))
    with pytest.raises(TypeError, match="one problem as \\[problem\\]"):
        run_rollouts(THREE_BLOCKS, [z[0]], [z], workers=1)
    with pytest.raises(TypeError, match="problem must be a Problem .*got NoneType"):
        rollouts(None, z[0], z)
    # fuzz23 C3: int(s) took 1.7 as 1, "12" as the seeds 1 and 2, and 2**70
    for seeds, kind, needle in (([1.7, 2.2], TypeError,
                                 "each of world_seeds must be an integer from 0 to 2.*, got 1.7"),
                                (["1", "2"], TypeError, "must be an integer .*, got '1'"),
                                ("12", TypeError, "world_seeds must be a list of integers"),
                                ([2**70, 1], ValueError, "from 0 to 2\\*\\*63 - 1"),
                                ([-1, 2], ValueError, "from 0 to 2\\*\\*63 - 1, got -1")):
        with pytest.raises(kind, match=needle):
            rollouts(THREE_BLOCKS, z[0], z, world_seeds=seeds)
        with pytest.raises(kind, match=needle):  # (before any worker starts)
            run_rollouts([THREE_BLOCKS], [z[0]], [z], workers=1, world_seeds=[seeds])
    with pytest.raises(TypeError, match="world must be a World, got NoneType"):
        rollout(None, THREE_BLOCKS, np.zeros((1, 6)))
    with World(7) as world:
        for joints, noise in (("abc", None), (0.5, None), ([[0.0] * 6, [0.0] * 5], None),
                              (np.zeros((2, 6)), np.zeros((3, 6)))):
            with pytest.raises(ValueError, match="joints must be \\[T, 6\\] angles"):
                rollout(world, THREE_BLOCKS, joints, noise=noise)


def test_an_episode_without_a_single_command_is_a_result():
    """fuzz17 B4: tuned weights whose NVM faults before its first joint command (every weight
    3e38, a checkpoint the checker accepts) made `evaluate`, `survey` and `train --resume`
    stop on "cannot reshape array of size 0". No motion is an episode: the world stays at
    the start, its distance the goal pairs the start lacks, its penalty nothing."""
    from neurovm.episode import rollout
    from neurovm.sim.world import World

    with World(7) as world:
        for none, noise in ((np.zeros((0, 6)), np.zeros((0, 6))), ([], None), (np.zeros(0), None)):
            ro = rollout(world, THREE_BLOCKS, none, noise=noise)
            assert ro.physics_steps == 0 and len(ro.penalties) == 0 and list(ro.motion_steps) == [0]
            assert ro.final == [list(t) for t in THREE_BLOCKS.start]
            assert ro.pairs == {("b0", "b1")}  # b1 on b0; the goal's b0 on b2 is missing
            assert ro.symbolic_distance(THREE_BLOCKS.goal) == 1
