"""The failure classifier on scripted PyBullet episodes whose physical outcome is known.

Each scripted episode is one move of the restacking program's shape (``po to tc pc`` at
the source, ``pc tc to po`` at the destination, then rest) with the exact joint poses of
the ik table, except for the one motion a test perturbs: it swings the arm into the
neighbour tower while closing (a push), releases the cube off-centre over the tower
(it tips off) or opens the gripper mid-carry (the cube falls).
"""

from __future__ import annotations

import numpy as np
import pybullet  # noqa: F401  (a dependency: without it these tests fail, not skip)

from neurovm.blocks.distance import on_top_pairs
from neurovm.blocks.problem import Problem
from neurovm.episode import ik_table, machine_commands, process_world, rollout
from neurovm.experiments.failures import (
    FAILURE_TYPES,
    failures_of,
    held_blocks,
    motion_phases,
)

BASES = 7
MOVE = ["to3_3", "to3_1", "tc3_1", "tc3_3"]  # pick the top of t3 (level 1)


def towers(**kw: list[str]) -> list[list[str]]:
    out: list[list[str]] = [[] for _ in range(BASES)]
    for name, tower in kw.items():
        out[int(name[1:])] = tower
    return out


def episode(goal: list[list[str]], poses: list[str], shift: dict[int, float] | None = None,
            replace: dict[int, str] | None = None):
    """The scripted episode from t2 = [b0, b1], t3 = [b2, b3]: the ik poses of ``poses``,
    ``shift`` adding radians to m1 of some motions, ``replace`` using another pose's joints."""
    problem = Problem(bases=BASES, max_height=3, start=towers(t2=["b0", "b1"], t3=["b2", "b3"]),
                      goal=goal)
    ik = ik_table("pybullet", BASES)
    joints = np.array([ik[(replace or {}).get(i, p)] for i, p in enumerate(poses)])
    for i, d in (shift or {}).items():
        joints[i, 0] += d
    ro = rollout(process_world(BASES), problem, joints, cubes=True, trajectory=True)
    failures, events = failures_of(problem, poses, ro)
    assert len(failures) == ro.symbolic_distance(problem.goal)  # one per missing goal pair
    return problem, ro, failures, events


def test_rollout_records_cubes_and_motion_boundaries():
    poses = [*MOVE, "tc4_3", "tc4_0", "to4_0", "to4_3", "rest"]
    _, ro, failures, events = episode(towers(t2=["b0", "b1"], t3=["b2"], t4=["b3"]), poses)
    assert ro.cube_path.shape == (ro.physics_steps + 1, 4, 3)
    assert ro.cube_names == ("b0", "b1", "b2", "b3")
    assert ro.motion_steps[0] == 0 and ro.motion_steps[-1] == ro.physics_steps
    assert np.all(np.diff(ro.motion_steps) > 0) and len(ro.motion_steps) == len(poses) + 1
    # b3 went from t3 level 1 to the ground at t4; the others never moved
    moved = np.linalg.norm(ro.cube_path[-1] - ro.cube_path[0], axis=1)
    assert moved[3] > 0.03 and np.all(moved[:3] < 0.001)
    # the clean move: no failure and nothing physical to report
    assert failures == [] and events == []


def test_phases_and_held_blocks_of_one_move():
    poses = [*MOVE, "tc4_3", "tc4_0", "to4_0", "to4_3", "rest"]
    assert motion_phases(poses, BASES) == ["approach", "descend", "close", "lift", "carry",
                                           "lower", "release", "retreat", "rest"]
    problem = Problem(bases=BASES, max_height=3, start=towers(t3=["b0", "b1"]),
                      goal=towers(t3=["b0"], t4=["b1"]))
    assert held_blocks(problem, poses) == [None, None, "b1", "b1", "b1", "b1", "b1", None, None]
    assert motion_phases(["?", "to1_3"], BASES) == ["unknown", "approach"]


def test_pushing_the_neighbour_while_closing_is_displaced():
    # closing on b3 while swinging m1 by -0.25 rad drives the fingers into t2's top cube b1
    goal = towers(t2=["b0", "b1"], t3=["b2"], t4=["b3"])
    poses = [*MOVE, "tc4_3", "tc4_0", "to4_0", "to4_3", "rest"]
    _, ro, failures, _ = episode(goal, poses, shift={2: -0.25})
    assert ("b0", "b1") not in ro.pairs  # the push knocked b1 off b0
    pushed = [f for f in failures if (f.below, f.above) == ("b0", "b1")]
    assert len(pushed) == 1
    f = pushed[0]
    assert f.type == "displaced" and f.phase == "close" and f.motion == 2
    assert ro.motion_steps[2] <= f.step < ro.motion_steps[3]  # during the closing motion
    assert f.cube in ("b0", "b1")


def test_a_release_over_the_tower_edge_is_an_unstable_release():
    # b3 lowered onto b1 (t2 level 2) 0.08 rad (13 mm) off-centre, then let go: it tips off
    goal = towers(t2=["b0", "b1", "b3"], t3=["b2"])
    poses = [*MOVE, "tc2_3", "tc2_2", "to2_2", "to2_3", "rest"]
    _, ro, failures, _ = episode(goal, poses, shift={5: 0.08, 6: 0.08})
    assert ("b1", "b3") not in ro.pairs and ("b0", "b1") in ro.pairs
    assert [(f.below, f.above, f.type, f.cube) for f in failures] == [
        ("b1", "b3", "unstable-release", "b3")]
    assert ro.motion_steps[6] <= failures[0].step < ro.motion_steps[8]  # release or retreat
    # the same placement centred holds
    _, ro, failures, events = episode(goal, poses)
    assert ("b1", "b3") in ro.pairs and failures == [] and events == []


def test_opening_during_the_carry_is_dropped():
    # the carry to t4's perch is commanded with the gripper open (to4_3's joints) although
    # the program says closed (tc4_3): b3 falls out between the towers
    goal = towers(t2=["b0", "b1", "b3"], t3=["b2"])
    poses = [*MOVE, "tc4_3", "tc2_3", "tc2_2", "to2_2", "to2_3", "rest"]
    _, ro, failures, _ = episode(goal, poses, replace={4: "to4_3"})
    assert ("b1", "b3") not in ro.pairs
    assert [(f.type, f.cube, f.phase) for f in failures] == [("dropped", "b3", "carry")]
    assert ro.motion_steps[4] <= failures[0].step < ro.motion_steps[5]


def test_clean_solves_of_the_program_have_no_failures():
    from neurovm.experiments.validate import trial_problem

    problems = [trial_problem(3, 4, i) for i in range(3)]
    run = machine_commands(problems, "rvm", sim="pybullet")
    world = process_world(BASES)
    clean = 0
    for problem, commands in zip(problems, run.commands):
        ro = rollout(world, problem, commands.joints, cubes=True, trajectory=True)
        failures, events = failures_of(problem, commands.poses, ro)
        missing = on_top_pairs(problem.goal) - ro.pairs
        assert {(f.below, f.above) for f in failures} == missing
        assert all(f.type in FAILURE_TYPES for f in failures)
        if not missing:
            clean += 1
            assert failures == [] and events == []  # nothing physical went wrong either
    assert clean >= 1
