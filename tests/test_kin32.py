"""Held-out campaign kin32: the robot side checked against independent computations.

X1: the geometry's public functions took any level, finger offset and number of bases.
X2: a World took any number of solver iterations (2**31: PyBullet's OverflowError).
X3: on_top_relation took text, booleans and nested lists as centres, and
    towers_from_positions then failed on them in numpy.
X4: the world's bounds let base_jitter topple start towers at reset and size_spread
    draw cubes the closed jaws cannot hold.
X5: pose_targets read pose symbols with int()'s leniency.
X6: the "paper" poses' error range was documented as 1-4 mm (it is 0.5-5.7 mm).
X7: "the fastest joint turns at 1.5 rad/s": with the feed-forward it starts faster.
X8: set_joint_angles and fingertip_kinematics took any number of angles, and NaN.
X9: WorldSetting called numpy's float32 and int64 "not a number", and 10**400 a traceback;
    world_seed and fixed_offset said numpy's errors (or took True as a seed).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from neurovm.errors import NeurovmError
from neurovm.sim import geometry, ik

# --------------------------------------------------------------------------- X1


def test_x1_fingertip_targets_hold_to_the_formula_on_the_levels_there_are():
    """The targets of reference-facts §1, computed here from the formula itself, on levels
    0..3; level 4 (a target 9 cm up, between nothing) was given too."""
    for bases in (2, 7, 9, 10):
        alpha = 1.57 if bases <= 8 else 1.57 * (bases - 1) / 6
        for k in range(bases):
            theta = (math.pi - alpha) / 2 + alpha * k / (bases - 1)
            for h in range(4):
                for delta in (0.01, 0.02):
                    centre = np.array([-0.16 * math.cos(theta), -0.16 * math.sin(theta),
                                       0.01 + 0.02 * h])
                    side = np.array([-math.sin(theta), math.cos(theta), 0.0])
                    want = np.stack([centre - delta * side, centre + delta * side])
                    got = geometry.fingertip_targets(k, h, delta, bases)
                    assert np.allclose(got, want, atol=1e-12, rtol=0)
            with pytest.raises(ValueError, match="level h must be from 0 to 3"):
                geometry.fingertip_targets(k, 4, 0.01, bases)


@pytest.mark.parametrize("h, error", [
    (4, ValueError), (99, ValueError), (-1, ValueError),
    (1.5, TypeError), ("1", TypeError), (None, TypeError), (True, TypeError),
])
def test_x1_fingertip_targets_refuse_a_level_off_the_table(h, error):
    with pytest.raises(error, match="level h must be"):
        geometry.fingertip_targets(0, h, 0.02, 7)


@pytest.mark.parametrize("delta, error", [
    (float("nan"), ValueError), (float("inf"), ValueError), (-0.02, ValueError),
    (0.0, ValueError), ("0.02", TypeError), (None, TypeError), (True, TypeError),
])
def test_x1_fingertip_targets_refuse_a_bad_finger_offset(delta, error):
    with pytest.raises(error, match="delta must be"):
        geometry.fingertip_targets(0, 0, delta, 7)


@pytest.mark.parametrize("h, error", [(3, ValueError), (-5, ValueError), ("1", TypeError),
                                      (None, TypeError)])
def test_x1_cube_position_refuses_a_level_no_cube_stands_on(h, error):
    with pytest.raises(error, match="level h must be"):
        geometry.cube_position(0, h, 7)
    assert geometry.cube_position(2, 2, 7)[2] == pytest.approx(0.01 + 2 * 0.0201)


_BASES_CALLS = {
    "base_positions": lambda n: geometry.base_positions(n),
    "base_yaw": lambda n: geometry.base_yaw(0, n),
    "base_position": lambda n: geometry.base_position(0, n),
    "arc_angle": lambda n: geometry.arc_angle(n),
    "pose_symbols": lambda n: ik.pose_symbols(n),
}


@pytest.mark.parametrize("name, bases", [
    *((name, bases) for name in _BASES_CALLS for bases in (11, 10**5)),
    ("arc_angle", 0), ("arc_angle", -3), ("pose_symbols", 0), ("pose_symbols", 1),
    ("pose_symbols", -3),
])
def test_x1_bases_out_of_the_worlds_range_are_refused(name, bases):
    """2 to 10 bases, as a World's and a pose table's (10**9 ran out of memory; pose_symbols
    of 0 bases was ``[rest]``)."""
    with pytest.raises(NeurovmError, match="num_bases must be"):
        _BASES_CALLS[name](bases)


def test_x1_arc_angle_and_pose_symbols_name_a_bad_type():
    with pytest.raises(TypeError, match="num_bases must be an integer"):
        geometry.arc_angle("9")
    for bad in ("7", 7.0, True, None):
        with pytest.raises(NeurovmError, match="num_bases must be an integer"):
            ik.pose_symbols(bad)
    assert len(ik.pose_symbols(np.int64(7))) == 7 * 4 * 2 + 1
    assert geometry.arc_angle(10) == pytest.approx(1.57 * 9 / 6)


# --------------------------------------------------------------------------- X2


@pytest.mark.parametrize("iterations", [2**31, 10**9, 10_001])
def test_x2_a_world_refuses_solver_iterations_past_the_bound(iterations):
    """2**31 was PyBullet's OverflowError (a traceback) and 10**9 a reset that never ended
    (with solver_residual=0): refused in one line before PyBullet starts."""
    from neurovm.sim.world import World

    with pytest.raises(ValueError, match="solver_iterations must be at most 10000"):
        World(7, solver_iterations=iterations, solver_residual=0.0)


# --------------------------------------------------------------------------- X3


@pytest.mark.parametrize("centre", [
    ["0", "-0.16", "0.01"], [0.0, -0.16, True], [[0.0], [-0.16], [0.01]],
    np.zeros((1, 3)), np.zeros((3, 1)), np.array([True, False, True]),
    np.array(["0", "0", "0"]),
])
def test_x3_readings_refuse_what_is_not_three_numbers(centre):
    """"0" was read as 0.0 and True as 1.0 (a cube 1 m up), [[x], [y], [z]] was flattened;
    towers_from_positions then failed in numpy (UFuncTypeError, IndexError, float())."""
    from neurovm.sim import on_top_relation, towers_from_positions

    positions = {"b0": [0.0, -0.16, 0.01], "b1": centre}
    for read in (on_top_relation, lambda p: towers_from_positions(p, 7)):
        with pytest.raises(ValueError, match=r"every centre must be \[x, y, z\].*got b1: "):
            read(positions)


def test_x3_towers_are_read_from_the_checked_centres():
    """Centres as tuples, lists of ints and float32 arrays read as the same towers, and
    eq. 10 by hand agrees (a cube 9 mm off in x is on top, 10.5 mm off beside; the reading
    puts the one beside on a free base, not on top: metric36 X1)."""
    from neurovm.sim import on_top_relation, towers_from_positions

    x, y = geometry.base_position(3, 7)[:2]
    positions = {"b0": (x, y, 0.01), "b1": np.array([x + 0.009, y, 0.0301], np.float32),
                 "b2": [x + 0.0195, y, 0.0502], "b3": np.array([1, 1, 0])}
    assert on_top_relation(positions) == {"b0": "b1", "b1": None, "b2": None, "b3": None}
    towers = towers_from_positions(positions, 7)
    assert towers[3] == ["b0", "b1"] and ["b2"] in towers and ["b3"] in towers
    with pytest.raises(ValueError, match="got b3: "):
        towers_from_positions({**positions, "b3": [1, 1, False]}, 7)


# --------------------------------------------------------------------------- X4


def test_x4_start_towers_stand_at_the_largest_jitter_accepted():
    """At the old bound (0.01 m) two cubes of a tower could start 2 cm apart: 139 of 240
    start pairs were off each other after the reset (eq. 10, measured here by hand)."""
    from neurovm.limits import WORLD_BOUNDS
    from neurovm.sim.perturb import WorldSetting
    from neurovm.sim.world import World

    jitter = WORLD_BOUNDS["base_jitter"][1]
    towers = [["b0", "b1", "b2"], [], [], ["b3", "b4", "b5"], [], [], ["b6"]]
    pairs = [("b0", "b1"), ("b1", "b2"), ("b3", "b4"), ("b4", "b5")]
    with World(7, setting=WorldSetting(base_jitter=jitter, yaw_jitter=0.785)) as world:
        for seed in range(16):
            world.reset(towers, seed=seed)
            world.settle(60)
            centres = world.block_positions()
            for below, above in pairs:
                a, b = centres[below], centres[above]
                assert np.abs(a[:2] - b[:2]).max() < 0.01 and b[2] > a[2] + 0.015, (seed, below)


def test_x4_the_smallest_cube_accepted_is_lifted():
    """At the old bound (size_spread 0.2) a cube could be 16 mm wide; the closed jaws'
    plates stand 17.2 mm apart, and every cube under about 17.7 mm stayed on the ground."""
    from neurovm.limits import WORLD_BOUNDS
    from neurovm.sim.perturb import WORLD_STREAM, WorldSetting
    from neurovm.sim.world import World

    spread = WORLD_BOUNDS["size_spread"][1]
    u = [np.random.default_rng([WORLD_STREAM, seed, 0]).uniform(-1.0, 1.0, 5)[3]
         for seed in range(400)]
    seeds = [int(i) for i in np.argsort(u)[:3]]  # b0 drawn smallest: u near -1
    table = ik.pose_table(7)
    with World(7, setting=WorldSetting(size_spread=spread)) as world:
        for seed in seeds:
            k = seed % 7
            towers = [[] for _ in range(7)]
            towers[k] = ["b0"]
            world.reset(towers, seed=seed)
            for pose in (f"to{k}_3", f"to{k}_0", f"tc{k}_0", f"tc{k}_3"):
                world.move_to(table[pose])
            side = 0.02 * (1 + spread * u[seed])
            assert world.block_positions()["b0"][2] > 0.06, (seed, side)


@pytest.mark.parametrize("text, needle", [("base_jitter=0.005", "[0, 0.004]"),
                                          ("size_spread=0.15", "[0, 0.1]")])
def test_x4_settings_past_the_new_bounds_are_refused(text, needle):
    from neurovm.sim.perturb import parse_world

    with pytest.raises(NeurovmError, match=re.escape(needle)):
        parse_world(text)


# --------------------------------------------------------------------------- X5


@pytest.mark.parametrize("symbol", ["to 1_1", "to+1_1", "to-0_1", "to01_1", "to1_01",
                                    "to1_1 ", "to\u0661_1", "tc1_\uff11"])
def test_x5_pose_targets_read_only_canonical_symbols(symbol):
    """int() read these as to1_1 (or to0_1), so a symbol no table holds had targets."""
    with pytest.raises(NeurovmError, match="not a pose symbol with targets"):
        ik.pose_targets(symbol, 7)
    for pose in ik.pose_symbols(7):  # every pose of the table still has its targets
        if pose == "rest":
            continue
        k, h = (int(v) for v in pose[2:].split("_"))
        delta = 0.01 if pose.startswith("tc") else 0.02
        assert np.array_equal(ik.pose_targets(pose, 7),
                              geometry.fingertip_targets(k, h, delta, 7))


# --------------------------------------------------------------------------- X6

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def test_x6_the_paper_poses_fall_short_as_the_readme_says():
    """README said "stalls 1-4 mm short"; the poses measured (their recorded errors, which
    the cache check holds to the forward kinematics) are 0.5-4.0 mm on 2-8 bases and reach
    5.2 and 5.7 mm on the widened arcs of 9 and 10 bases."""
    flat = " ".join(README.split())
    assert ("stalls 0.5–4.0 mm short of the fingertip targets on 2–8 bases, up to 5.2 mm on 9 "
            "and 5.7 mm on 10") in flat
    for bases, (low, high) in {**dict.fromkeys(range(2, 9), (0.5, 4.0)),
                               9: (0.5, 5.2), 10: (0.5, 5.7)}.items():
        errors = [e * 1e3 for s, e in ik.pose_table_report(bases, "paper").errors.items()
                  if s != "rest"]
        assert round(min(errors), 1) >= low - 0.05 and round(max(errors), 1) == high, bases


# --------------------------------------------------------------------------- X7


def test_x7_the_joints_top_speed_is_the_one_the_readme_gives():
    """The commanded angles turn at 1.5 rad/s; the joint itself peaks at 1.6-2.0 rad/s in the
    first 3 steps with the feed-forward (measured here from PyBullet's joint states), back
    under 1.55 within 15, and never passes 1.5 without it."""
    from neurovm.sim.world import World

    flat = " ".join(README.split())
    assert ("peaks at 1.6–2.0 rad/s within its first 3 steps and is back under 1.55 rad/s "
            "after a median of 7 steps") in flat
    table = ik.pose_table(7)
    for feedforward, low, high in ((True, 1.6, 2.0), (False, 0.0, 1.5 + 1e-6)):
        with World(7, feedforward=feedforward, motion_norm="linf") as world:
            for pose in ("to3_3", "to3_1", "tc3_1", "tc0_3", "rest"):
                angles = [world.joint_angles()]

                def record(_, angles=angles, world=world):
                    angles.append(world.joint_angles())

                world.move_to(table[pose], on_step=record)
                speed = np.abs(np.diff(np.array(angles), axis=0)).max(axis=1) * 240
                assert low <= speed.max() <= high, (feedforward, pose, speed.max())
                if feedforward:
                    assert speed.argmax() <= 2 and speed[15:].max() <= 1.55, (pose, speed[:16])


# --------------------------------------------------------------------------- X8


@pytest.mark.parametrize("angles, error", [
    ([0.5], ValueError), ([0.1] * 8, ValueError), ([float("nan")] * 6, ValueError),
    ([0.0] * 5 + [float("inf")], ValueError), (np.zeros((2, 6)), ValueError),
    (["a"] * 6, TypeError), (None, TypeError), ([True] * 6, TypeError),
])
def test_x8_set_joint_angles_takes_six_finite_angles(angles, error):
    """One angle set m1 alone (the others kept), eight dropped two, NaN made every joint NaN,
    all silently."""
    from neurovm.sim._pybullet import pb

    client = pb.connect(pb.DIRECT)
    try:
        robot = geometry.load_robot(client)
        geometry.set_joint_angles(robot, [0.2] * 6, client)
        with pytest.raises(error, match="angles must be"):
            geometry.set_joint_angles(robot, angles, client)
        states = pb.getJointStates(robot, geometry.MOVABLE_JOINTS, physicsClientId=client)
        assert [s[0] for s in states] == pytest.approx([0.2] * 6)  # nothing was set
    finally:
        pb.disconnect(physicsClientId=client)


@pytest.mark.parametrize("angles, error", [
    (np.zeros(5), ValueError), (np.zeros((2, 7)), ValueError), (np.full(6, np.nan), ValueError),
    (np.zeros((1, 2, 6)), ValueError), (None, TypeError), (["a"] * 6, TypeError),
])
def test_x8_fingertip_kinematics_takes_rows_of_six_finite_angles(angles, error):
    """[n, 7] dropped the seventh column, NaN gave NaN fingertips, [5] and None failed on an
    index; rows of six still give the fingertips PyBullet's forward kinematics gives."""
    from neurovm.sim._pybullet import pb
    from neurovm.sim.kinematics import fingertip_kinematics

    with pytest.raises(error, match="angles must be"):
        fingertip_kinematics(angles)
    pose = [0.3, -0.4, 0.5, 0.6, -0.7, 0.1]
    tips, _ = fingertip_kinematics([pose, [0.0] * 6])
    client = pb.connect(pb.DIRECT)
    try:
        robot = geometry.load_robot(client)
        geometry.set_joint_angles(robot, pose, client)
        assert np.allclose(tips[0], geometry.fingertip_positions(robot, client), atol=1e-7)
    finally:
        pb.disconnect(physicsClientId=client)


# --------------------------------------------------------------------------- X9


def test_x9_world_settings_take_numpys_numbers():
    """np.float32(0.5) and np.int64(1) are numbers (np.float64 already was, as a float)."""
    from neurovm.sim.perturb import WorldSetting, parse_world

    setting = WorldSetting(friction_scale=np.float32(0.5), servo_gain_scale=np.int64(2),
                           servo_bias=np.float32(0.04))
    assert setting.friction_scale == 0.5 and setting.servo_gain_scale == 2.0
    assert type(setting.servo_bias) is float and parse_world(setting.spec) == setting
    for bad in (np.bool_(True), np.float32("nan"), "0.5"):
        with pytest.raises(NeurovmError, match="friction_scale must be a"):
            WorldSetting(friction_scale=bad)


@pytest.mark.parametrize("value", [10**400, -(10**400)])
def test_x9_a_huge_integer_setting_is_out_of_range_not_a_traceback(value):
    from neurovm.sim.perturb import WorldSetting

    with pytest.raises(NeurovmError, match=re.escape("must be a finite number in [0.05, 4]")):
        WorldSetting(friction_scale=value)


@pytest.mark.parametrize("args, error, needle", [
    ((-1,), ValueError, "seed must be an integer from 0"), ((True,), TypeError, "seed must be"),
    (("a",), TypeError, "seed must be"), ((0, -1), ValueError, "a world seed key must be"),
    ((0, 1.5), TypeError, "a world seed key must be"),
])
def test_x9_world_seed_names_a_bad_seed_or_key(args, error, needle):
    """numpy said "expected non-negative integer" / "unrecognized seed string" /
    "seed must be integer", and True drew a seed."""
    from neurovm.sim.perturb import world_seed

    with pytest.raises(error, match=needle):
        world_seed(*args)
    assert world_seed(np.int64(3), np.int64(5)) == world_seed(3, 5)


@pytest.mark.parametrize("joints, error", [(0, ValueError), (-1, ValueError), ("6", TypeError)])
def test_x9_fixed_offset_names_a_bad_joint_count(joints, error):
    """0 failed on an index (u[-1]) and -1 in numpy ("negative dimensions")."""
    from neurovm.sim.perturb import DEFAULT_WORLD, fixed_offset

    with pytest.raises(error, match="joints must be"):
        fixed_offset(DEFAULT_WORLD, joints)
