"""The pose table's methods: numpy kinematics, the "short" poses and what they buy.

Oracles: PyBullet's forward kinematics in a fresh client (for the numpy chain and for every
pose), finite differences (for the Jacobian), the "exact" table (what the motions were
before), and the targets of reference-facts §1 rebuilt here.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from neurovm.errors import NeurovmError
from neurovm.sim import ik, kinematics, world
from neurovm.sim import short_poses as sp

pytestmark = pytest.mark.sim

NUM_BASES = 7


@pytest.fixture(scope="module")
def tables(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, np.ndarray]]:
    mp = pytest.MonkeyPatch()
    mp.setenv("NEUROVM_CACHE", str(tmp_path_factory.mktemp("ik-cache")))
    ik._cached_table.cache_clear()
    try:
        yield {method: ik.pose_table(NUM_BASES, method) for method in ik.POSE_METHODS}
    finally:
        ik._cached_table.cache_clear()
        mp.undo()


def _targets(k: int, h: int, delta: float) -> np.ndarray:
    theta = (math.pi - 1.57) / 2 + 1.57 * k / (NUM_BASES - 1)
    grip = np.array([-0.16 * math.cos(theta), -0.16 * math.sin(theta), 0.01 + 0.02 * h])
    local_y = np.array([-math.sin(theta), math.cos(theta), 0.0])
    return np.stack([grip - delta * local_y, grip + delta * local_y])


def test_numpy_kinematics_matches_pybullet_and_finite_differences() -> None:
    rng = np.random.default_rng(3)
    angles = rng.uniform(-math.pi, math.pi, size=(20, 6))
    tips, jacobian = kinematics.fingertip_kinematics(angles)
    client = pb.connect(pb.DIRECT)
    try:
        robot = pb.loadURDF(str(world.urdf_path()), useFixedBase=True, physicsClientId=client)
        for q, expected in zip(angles, tips):
            for joint, angle in zip((0, 1, 2, 3, 4, 6), q):
                pb.resetJointState(robot, joint, angle, physicsClientId=client)
            states = pb.getLinkStates(
                robot, [5, 7], computeForwardKinematics=1, physicsClientId=client
            )
            np.testing.assert_allclose(expected, [states[0][4], states[1][4]], atol=1e-7)
    finally:
        pb.disconnect(physicsClientId=client)
    h = 1e-6
    for j in range(6):
        moved, _ = kinematics.fingertip_kinematics(angles + h * np.eye(6)[j])
        np.testing.assert_allclose(jacobian[:, :, j], (moved - tips).reshape(-1, 6) / h, atol=1e-5)


def test_every_pose_of_every_method_is_within_its_tolerance_of_its_targets(
    tables: dict[str, dict[str, np.ndarray]],
) -> None:
    client = pb.connect(pb.DIRECT)
    try:
        robot = pb.loadURDF(str(world.urdf_path()), useFixedBase=True, physicsClientId=client)
        for method, table in tables.items():
            worst = 0.0
            for k in range(NUM_BASES):
                for h in range(4):
                    for kind, delta in (("to", 0.02), ("tc", 0.01)):
                        angles = table[f"{kind}{k}_{h}"]
                        assert np.all(np.abs(angles) <= math.pi)
                        for joint, angle in zip((0, 1, 2, 3, 4, 6), angles):
                            pb.resetJointState(robot, joint, angle, physicsClientId=client)
                        states = pb.getLinkStates(
                            robot, [5, 7], computeForwardKinematics=1, physicsClientId=client
                        )
                        tips = np.array([states[0][4], states[1][4]])
                        worst = max(
                            worst, float(np.linalg.norm(tips - _targets(k, h, delta), axis=1).max())
                        )
            np.testing.assert_array_equal(table["rest"], np.zeros(6))
            report = ik.pose_table_report(NUM_BASES, method)
            assert report.max_error == pytest.approx(worst, abs=1e-7)
            if method == "exact":
                assert worst < 1e-5
            elif method == "paper":  # PyBullet's default damping stalls short, as documented
                assert 1e-3 < worst < 5e-3
            else:
                assert worst < 1e-3
                assert worst <= sp.SHORT_TOLERANCE + 1e-7
    finally:
        pb.disconnect(physicsClientId=client)


def test_short_poses_shorten_every_motion_of_a_grip(
    tables: dict[str, dict[str, np.ndarray]],
) -> None:
    exact, short = tables["exact"], tables["short"]
    for k in range(NUM_BASES):
        for h in range(3):
            wrist_before = np.linalg.norm((exact[f"to{k}_{h}"] - exact[f"tc{k}_{h}"])[:5])
            grip = short[f"to{k}_{h}"] - short[f"tc{k}_{h}"]
            assert wrist_before > 0.5  # the first build: m1 against m4
            # the jaw opens by m6 (about 0.28 rad); the wrist moves much less than before
            assert np.linalg.norm(grip[:5]) < 0.7 * wrist_before
            assert 0.25 < grip[5] < 0.32
            for a, b in [
                (f"to{k}_3", f"to{k}_{h}"),
                (f"to{k}_{h}", f"tc{k}_{h}"),
                (f"tc{k}_{h}", f"tc{k}_3"),
            ]:
                before = np.linalg.norm(exact[a] - exact[b])
                after = np.linalg.norm(short[a] - short[b])
                assert after <= before + 1e-9, (a, b, before, after)
    template = [short[s] for s in sp.template_symbols(0)]
    exact_template = [exact[s] for s in sp.template_symbols(0)]
    assert sp.motion_cost(np.stack(template)) < 0.75 * sp.motion_cost(np.stack(exact_template))


def test_short_poses_of_every_base_are_one_arm_turned_by_m1(
    tables: dict[str, dict[str, np.ndarray]],
) -> None:
    short = tables["short"]
    for k in range(1, NUM_BASES):
        turn = world.base_yaw(k, NUM_BASES) - world.base_yaw(0, NUM_BASES)
        for s0, sk in zip(sp.template_symbols(0), sp.template_symbols(k)):
            np.testing.assert_allclose(short[sk][1:], short[s0][1:], atol=1e-12)
            assert math.remainder(short[sk][0] - short[s0][0] - turn, 2 * math.pi) == pytest.approx(
                0.0, abs=1e-12
            )


def test_shorten_poses_is_deterministic_and_keeps_offsets_in_the_balls() -> None:
    client = pb.connect(pb.DIRECT)
    try:
        robot = world.load_robot(client)
        symbols = sp.template_symbols(2)
        targets = np.stack([ik.pose_targets(s, NUM_BASES) for s in symbols])
        exact = np.stack([ik.solve_pose(robot, client, t)[0] for t in targets])
    finally:
        pb.disconnect(physicsClientId=client)
    exact = kinematics.solve_near(exact, targets)
    first, offsets = sp.shorten_poses(exact, targets, tolerance=5e-4)
    second, _ = sp.shorten_poses(exact, targets, tolerance=5e-4)
    np.testing.assert_array_equal(first, second)
    assert np.linalg.norm(offsets, axis=-1).max() <= 5e-4 + 1e-12
    tips, _ = kinematics.fingertip_kinematics(first)
    np.testing.assert_allclose(tips, targets + offsets, atol=1e-10)
    assert sp.motion_cost(first) < sp.motion_cost(exact)


def test_cache_key_names_the_method_and_bad_methods_raise() -> None:
    keys = {ik.cache_key(NUM_BASES, method) for method in ik.POSE_METHODS}
    assert len(keys) == len(ik.POSE_METHODS)
    assert ik.cache_key(NUM_BASES) == ik.cache_key(NUM_BASES, ik.DEFAULT_POSE_METHOD)
    with pytest.raises(NeurovmError, match="pose method"):
        ik.pose_table(NUM_BASES, "fastest")


def test_feasible_offsets_respect_ball_squeeze_and_floor() -> None:
    rng = np.random.default_rng(0)
    offsets = rng.normal(scale=2e-3, size=(200, 3))
    outward = np.zeros_like(offsets)
    outward[::2] = [1.0, 0.0, 0.0]
    floor = np.where(np.arange(200) % 3 == 0, 5e-4, -np.inf)
    result = sp._feasible(offsets, 1e-3, outward, floor)
    pairs = offsets[:100].reshape(50, 2, 3)
    out = np.zeros_like(pairs)
    out[:, 0], out[:, 1] = [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]
    lift = np.where(np.arange(50) % 2 == 0, 8e-4, 0.0)
    centred = sp._centred(pairs, 1e-3, out, lift)
    np.testing.assert_allclose(centred.mean(axis=1), np.stack([0 * lift, 0 * lift, lift], 1))
    assert np.all(np.linalg.norm(centred, axis=-1) <= 1e-3 + 1e-12)
    assert np.all(np.sum(centred * out, axis=-1) <= 1e-15)
    assert np.all(np.linalg.norm(result, axis=-1) <= 1e-3 + 1e-15)
    assert np.all(np.sum(result * outward, axis=-1) <= 1e-15)
    assert np.all(result[:, 2] >= floor - 1e-15)
    inside = np.array([[1e-4, -2e-4, 6e-4]])
    np.testing.assert_array_equal(
        sp._feasible(inside, 1e-3, np.zeros((1, 3)), np.array([5e-4])), inside
    )


def test_short_perch_poses_are_raised_and_closed_poses_hold_the_cube_centred(
    tables: dict[str, dict[str, np.ndarray]],
) -> None:
    short = tables["short"]
    for k in range(NUM_BASES):
        for h, delta, kind in [(3, 0.02, "to"), (3, 0.01, "tc"), (0, 0.01, "tc"), (2, 0.01, "tc")]:
            tips, _ = kinematics.fingertip_kinematics(short[f"{kind}{k}_{h}"])
            targets = _targets(k, h, delta)
            if h == 3:
                assert np.all(tips[0, :, 2] >= targets[:, 2] + sp.SHORT_PERCH_RAISE - 1e-9)
            if kind == "tc":  # no fingertip further from the grip point than its target
                centre = targets.mean(axis=0)
                away = (targets - centre) / delta  # unit vectors along the grip axis
                assert np.all(np.sum((tips[0] - centre) * away, axis=1) <= delta + 1e-9)
                # and the cube is held centred: midpoint on the grip point (raised at the perch)
                lift = sp.SHORT_PERCH_RAISE if h == 3 else 0.0
                np.testing.assert_allclose(
                    tips[0].mean(axis=0), centre + [0.0, 0.0, lift], atol=1e-9
                )


@pytest.mark.parametrize("damage", ["zeros-as-bools", "strings", "huge", "other-bases",
                                    "other-method", "bad-error", "fifo", "folder",
                                    # fuzz15 F6: poses in range but wrong, their errors kept
                                    "all-zeros", "two-swapped", "nudged", "errors-redone",
                                    "rest-moved"])
def test_a_damaged_pose_cache_is_solved_again_not_used(
    tables: dict[str, dict[str, np.ndarray]], tmp_path, monkeypatch, damage: str
) -> None:
    """The cache is read back only if it is this table's file and every entry is sane; a
    poisoned one (the oracle: the table solved in a fresh cache) is solved again."""
    import json
    import os

    monkeypatch.setenv("NEUROVM_CACHE", str(tmp_path))
    ik._cached_table.cache_clear()
    try:
        path = ik._cache_path(4, "exact")
        good = ik.pose_table(4, "exact")  # writes the cache
        data = json.loads(path.read_text())
        pose = next(iter(data["poses"]))
        if damage == "zeros-as-bools":
            data["poses"][pose] = [True] * 6
        elif damage == "strings":
            data["poses"][pose] = [str(a) for a in data["poses"][pose]]
        elif damage == "huge":
            data["poses"][pose] = [1e6] * 6
        elif damage == "other-bases":
            data["num_bases"] = 3
        elif damage == "other-method":
            data["method"] = "short"
        elif damage == "bad-error":
            data["errors"][pose] = float("nan")
        elif damage == "all-zeros":
            data["poses"] = {s: [0.0] * 6 for s in data["poses"]}
        elif damage == "two-swapped":
            p = data["poses"]
            p["tc0_0"], p["tc1_0"] = p["tc1_0"], p["tc0_0"]
        elif damage == "nudged":  # 0.001 rad on the gripper: about 40 um at a fingertip
            data["poses"]["tc2_1"][5] += 1e-3
        elif damage == "errors-redone":  # wrong poses with errors that match them
            data["poses"]["to1_2"] = [0.0] * 6
            tips, _ = kinematics.fingertip_kinematics(np.zeros((1, 6)))
            data["errors"]["to1_2"] = float(np.linalg.norm(
                tips[0] - ik.pose_targets("to1_2", 4), axis=1).max())
        elif damage == "rest-moved":
            data["poses"]["rest"] = [0.1] * 6
        path.unlink()
        if damage == "fifo":
            os.mkfifo(path)
        elif damage == "folder":
            path.mkdir()
        else:
            path.write_text(json.dumps(data))
        ik._cached_table.cache_clear()
        assert ik._read_cache(path, 4, "exact") is None
        again = ik.pose_table(4, "exact")
        assert again.keys() == good.keys()
        for s in good:
            np.testing.assert_array_equal(again[s], good[s])
    finally:
        ik._cached_table.cache_clear()


def test_a_relative_xdg_cache_home_is_ignored(monkeypatch) -> None:
    monkeypatch.delenv("NEUROVM_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "relcache")
    assert ik.cache_dir().is_absolute()
    monkeypatch.setenv("XDG_CACHE_HOME", "/abs/cache")
    assert str(ik.cache_dir()) == "/abs/cache/neurovm"
