"""survey31: the failure classifier against episodes whose failure is known (paper §4.2).

The episodes here are scripted arrays (cube centres and the gripper point after every
physics step), not PyBullet runs: the classifier is a pure function of them, and the arrays
say exactly what happened.
"""

from __future__ import annotations

import numpy as np

from neurovm.blocks.problem import Problem
from neurovm.experiments.failures import classify, find_events

BASES = 7
NAMES = ("b0", "b1", "b2", "b3")
STEPS = 10  # physics steps per motion


def _point(pose: str) -> np.ndarray:
    """Where a pose puts the gripper point: bases 5 cm apart along x, levels 25 mm apart."""
    base, level = int(pose[2]), int(pose[4])
    return np.array([0.05 * base, 0.0, 0.0125 + 0.025 * level])


def _towers(**kw: list[str]) -> list[list[str]]:
    out: list[list[str]] = [[] for _ in range(BASES)]
    for name, tower in kw.items():
        out[int(name[1:])] = tower
    return out


def _scripted(poses: list[str], carried: dict[int, str], lost: dict[int, np.ndarray]):
    """The arrays of an episode of ``poses``: the gripper goes straight to each pose in
    STEPS steps; a cube in ``carried`` (motion -> cube, from the end of that close motion)
    moves with it until a motion in ``lost`` (motion -> where the cube lands), where it
    falls there at once, or until the gripper opens; other cubes stay where the start put
    them."""
    start = {"b0": (2, 0), "b1": (2, 1), "b2": (3, 0), "b3": (3, 1)}
    cubes = np.array([[0.05 * b, 0.0, 0.0125 + 0.025 * lv] for b, lv in start.values()])
    grip = np.array([0.05 * 3, 0.0, 0.2])
    cube_path, gripper, holding = [cubes.copy()], [], None
    for i, pose in enumerate(poses):
        aim = np.array([0.05 * 3, 0.0, 0.2]) if pose == "rest" else _point(pose)
        begin = grip
        if pose.startswith("to"):  # an open gripper lets go of what it held
            holding = None
        for k in range(1, STEPS + 1):
            grip = begin + (aim - begin) * k / STEPS
            if holding is not None:
                cubes[NAMES.index(holding)] = grip
            gripper.append(grip.copy())
            cube_path.append(cubes.copy())
        if i in carried:
            holding = carried[i]
        if i + 1 in lost:
            cubes[NAMES.index(holding)] = lost[i + 1]
            holding = None
    motion_steps = np.arange(len(poses) + 1) * STEPS
    return motion_steps, np.array(cube_path), np.array(gripper)


def test_a_phantom_carry_does_not_hide_the_drop_that_caused_the_failure():
    # S1: b3 falls out of the gripper far away during its first carry; the program then
    # "picks it up" at t5 where it thinks it is: the fingers close on nothing, b3 never
    # rises while the gripper lifts. That carry put nothing right, so the missing pair
    # (b1, b3) is the drop's, not "no event of either cube explains the missing pair".
    problem = Problem(bases=BASES, max_height=3, start=_towers(t2=["b0", "b1"], t3=["b2", "b3"]),
                      goal=_towers(t2=["b0", "b1", "b3"], t3=["b2"]))
    poses = ["to3_3", "to3_1", "tc3_1", "tc3_3", "tc5_3", "tc5_0", "to5_0", "to5_3",
             "to5_0", "tc5_0", "tc5_3", "tc2_3", "tc2_2", "to2_2", "to2_3", "rest"]
    far_away = np.array([-0.1, 0.0, 0.0125])
    steps, path, grip = _scripted(poses, carried={2: "b3"}, lost={4: far_away})
    events = find_events(problem, poses, steps, path, NAMES, grip)
    assert [(e.type, e.cube, e.motion) for e in events] == [
        ("dropped", "b3", 4), ("other", "b3", 10)]  # the drop, then the grasp of nothing
    pairs = frozenset({("b0", "b1")})
    failures = classify(problem, poses, pairs, events, steps)
    assert [(f.below, f.above, f.type, f.cube, f.motion) for f in failures] == [
        ("b1", "b3", "dropped", "b3", 4)]
    assert steps[4] <= failures[0].step < steps[5]


def test_a_cube_sliding_off_over_release_and_retreat_is_an_unstable_release():
    # S2: b3, put on b1 at t2 level 2, slides 4 mm while the gripper opens and 4 mm more
    # while it goes up (8 mm from where the gripper opened on it: over SETTLE_M), then
    # falls off as the arm leaves. Each motion measured from its own start saw 4 mm twice,
    # and the fall was taken for the arm knocking the cube ("knocked", approach).
    problem = Problem(bases=BASES, max_height=3, start=_towers(t2=["b0", "b1"], t3=["b2", "b3"]),
                      goal=_towers(t2=["b0", "b1", "b3"], t3=["b2"]))
    poses = ["to3_3", "to3_1", "tc3_1", "tc3_3", "tc2_3", "tc2_2", "to2_2", "to2_3",
             "to4_3", "rest"]
    steps, path, grip = _scripted(poses, carried={2: "b3"}, lost={})
    j = NAMES.index("b3")
    ramp = np.linspace(0.0, 0.004, STEPS)
    path[steps[6] + 1:steps[7] + 1, j, 0] += ramp  # during the release
    path[steps[7] + 1:, j, 0] += 0.004
    path[steps[7] + 1:steps[8] + 1, j, 0] += ramp  # during the retreat
    path[steps[8] + 1:, j, 0] += 0.004
    path[steps[8] + 3:, j] += [0.03, 0.0, -0.025]  # off the tower as the arm leaves
    events = find_events(problem, poses, steps, path, NAMES, grip)
    failures = classify(problem, poses, frozenset({("b0", "b1")}), events, steps)
    assert [(f.below, f.above, f.type, f.cube, f.phase) for f in failures] == [
        ("b1", "b3", "unstable-release", "b3", "retreat")]
    assert steps[7] <= failures[0].step < steps[8]


def test_the_classifier_refuses_arguments_of_the_wrong_kind():
    # S3: a pose string was classified as one pose per character, a missing rollout or
    # problem was an AttributeError, arrays of the wrong length an IndexError deep inside
    import pytest

    from neurovm.experiments.failures import failures_of, held_blocks, motion_phases

    problem = Problem(bases=BASES, max_height=3, start=_towers(t2=["b0", "b1"], t3=["b2", "b3"]),
                      goal=_towers(t2=["b0", "b1", "b3"], t3=["b2"]))
    poses = ["to3_3", "to3_1"]
    steps, path, grip = _scripted(poses, carried={}, lost={})
    with pytest.raises(TypeError, match="poses must be a sequence of pose names"):
        motion_phases("to3_3", BASES)
    with pytest.raises(TypeError, match="bases must be a whole number"):
        motion_phases(poses, "7")
    with pytest.raises(TypeError, match="problem must be a Problem"):
        held_blocks(None, poses)
    with pytest.raises(TypeError, match="ro must be a Rollout"):
        failures_of(problem, poses, None)
    with pytest.raises(ValueError, match="motion_steps must be 3 rising whole numbers"):
        find_events(problem, poses, steps[:2], path, NAMES, grip)
    with pytest.raises(ValueError, match="cube_names must name the problem's blocks"):
        find_events(problem, poses, steps, path, ("w", "x", "y", "z"), grip)
    with pytest.raises(ValueError, match="cube_path must be"):
        find_events(problem, poses, steps, path[:-1], NAMES, grip)
    with pytest.raises(TypeError, match="pairs must be a set"):
        classify(problem, poses, "b0b1", [], steps)
    assert find_events(problem, poses, steps, path, NAMES, grip) == []  # (well formed: none)


def test_the_tower_moving_after_its_released_cube_fell_off_is_an_unstable_release():
    # S4: b3, let go on b1, falls off beside the tower at once; then, as the gripper goes
    # up, b1 under it shifts 5 mm. The tower the cube was put on moved after the gripper
    # opened: unstable-release, not "knocked" for b1 being far from where b3 fell to.
    problem = Problem(bases=BASES, max_height=3, start=_towers(t2=["b0", "b1"], t3=["b2", "b3"]),
                      goal=_towers(t2=["b0", "b1", "b3"], t3=["b2"]))
    poses = ["to3_3", "to3_1", "tc3_1", "tc3_3", "tc2_3", "tc2_2", "to2_2", "to2_3", "rest"]
    steps, path, grip = _scripted(poses, carried={2: "b3"}, lost={})
    path[steps[6] + 2:, NAMES.index("b3")] += [0.04, 0.0, -0.05]  # off the tower, released
    path[steps[7] + 2:, NAMES.index("b1"), 0] += 0.005  # the tower, during the retreat
    events = find_events(problem, poses, steps, path, NAMES, grip)
    failures = classify(problem, poses, frozenset(), events, steps)
    assert [(f.below, f.above, f.type, f.cube, f.phase) for f in failures] == [
        ("b0", "b1", "unstable-release", "b1", "retreat"),
        ("b1", "b3", "unstable-release", "b3", "release")]


def test_the_table_of_a_perturbed_world_says_which_world():
    # S5: table.md of `survey --world hard` read exactly as the default world's
    from neurovm.experiments.survey import SurveyConfig, summarize
    from neurovm.experiments.survey_figures import survey_table

    spec = "servo_bias=0.04,grip_bias=0.025"
    hard = survey_table(summarize(SurveyConfig(problems=1, blocks=(3,), world=spec), []))
    assert hard.splitlines()[0].endswith(f"(seed 0, noise 0.0 rad, world {spec})")
    plain = survey_table(summarize(SurveyConfig(problems=1, blocks=(3,), world="default"), []))
    assert plain.splitlines()[0].endswith("(seed 0, noise 0.0 rad)")
    assert "| compiled | 3 | 0 | 0 | - |" in plain  # no problem recorded yet: no mean
