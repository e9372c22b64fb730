"""The embodied world: geometry, IK pose table, motions, eq. 10-12, determinism, pictures.

Oracles are independent computations: the base/target formulas of reference-facts §1
written out again here, forward kinematics in a fresh PyBullet client, eq. 10 by brute
force over hand-made positions, eq. 11 recomputed from the step hook, the step count from
the interpolation rule.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pybullet as pb
import pytest

from neurovm.errors import NeurovmError
from neurovm.sim import ik, world
from neurovm.sim.world import World

pytestmark = pytest.mark.sim

NUM_BASES = 7


def _pick_and_place(src: tuple[int, int], dst: tuple[int, int]) -> list[str]:
    """po -> to -> tc -> pc at the source (k, h), pc -> tc -> to -> po at the destination."""
    (k, h), (k2, h2) = src, dst
    return [
        f"to{k}_3",
        f"to{k}_{h}",
        f"tc{k}_{h}",
        f"tc{k}_3",
        f"tc{k2}_3",
        f"tc{k2}_{h2}",
        f"to{k2}_{h2}",
        f"to{k2}_3",
        "rest",
    ]


START = [["b0"], ["b1", "b2"], [], [], [], [], []]
MOVE = ((1, 1), (0, 1))  # b2 from the top of base 1 onto b0
EXPECTED = [["b0", "b2"], ["b1"], [], [], [], [], []]


@pytest.fixture(scope="module")
def poses(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    mp = pytest.MonkeyPatch()
    mp.setenv("NEUROVM_CACHE", str(tmp_path_factory.mktemp("ik-cache")))
    ik._cached_table.cache_clear()
    try:
        yield ik.pose_table(NUM_BASES)
    finally:
        ik._cached_table.cache_clear()
        mp.undo()


def _run_script(fast: bool, poses: dict[str, np.ndarray]) -> tuple[list, dict, dict, list]:
    with World(NUM_BASES, fast=fast) as w:
        w.reset(START)
        results = [w.move_to(poses[s]) for s in _pick_and_place(*MOVE)]
        return w.towers(), w.on_top(), w.block_positions(), results


# --------------------------------------------------------------------------- geometry


def test_bases_lie_on_the_arc_of_reference_facts() -> None:
    alpha, r = 1.57, -0.16
    for k in range(NUM_BASES):
        theta = (math.pi - alpha) / 2 + alpha * k / (NUM_BASES - 1)
        expected = [r * math.cos(theta), r * math.sin(theta), 0.0]
        np.testing.assert_allclose(world.base_position(k, NUM_BASES), expected, atol=1e-12)
        assert world.base_yaw(k, NUM_BASES) == pytest.approx(theta)
    # in front of the robot (-y), left to right, 0.16 m out
    xy = world.base_positions(NUM_BASES)[:, :2]
    assert np.all(xy[:, 1] < 0) and np.all(np.diff(xy[:, 0]) > 0)
    np.testing.assert_allclose(np.linalg.norm(xy, axis=1), 0.16)


def test_more_than_8_bases_widen_the_arc_to_the_papers_spacing() -> None:
    """Up to 8 bases the paper's arc, to the last bit; for 9 and 10 the arc widens so that
    neighbours stand as far apart as the paper's 7 (an open gripper reaches 2 cm either side
    of a cube's centre, so 10 bases on the paper's arc, 2.8 cm apart, are too close)."""
    alpha = 1.57
    for n in range(2, 9):
        for k in range(n):
            assert world.base_yaw(k, n) == (math.pi - alpha) / 2 + alpha * k / (n - 1)
    spacing7 = np.linalg.norm(np.diff(world.base_positions(7), axis=0), axis=1)
    for n in (9, 10):
        xy = world.base_positions(n)[:, :2]
        gaps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
        np.testing.assert_allclose(gaps, spacing7[0], rtol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(xy, axis=1), 0.16)
        assert np.all(xy[:, 1] < 0) and np.all(np.diff(xy[:, 0]) > 0)  # still in front
        # symmetric about the robot's axis
        assert world.base_yaw(0, n) + world.base_yaw(n - 1, n) == pytest.approx(math.pi)


def test_a_ten_base_problem_is_solved_in_pybullet() -> None:
    """A 10-base, 10-block problem that ended with a cube knocked off its tower on the
    paper's arc (distance 1): the RVM's episode on the widened arc reaches the goal."""
    from neurovm.blocks.problem import Problem
    from neurovm.episode import solve

    p = Problem.from_json({
        "bases": 10, "max_height": 3,
        "start": [["b5"], [], ["b8"], ["b9"], ["b1", "b2"], ["b0"], ["b3"], [],
                  ["b4", "b6", "b7"], []],
        "goal": [[], ["b3"], ["b7"], ["b6", "b9"], ["b1"], ["b4", "b5"], ["b2"], [], ["b8"],
                 ["b0"]]})
    ep, _ = solve(p, machine="rvm", sim="pybullet")
    assert ep.symbolic_distance == 0 and not ep.world_errors


def test_fingertip_targets_straddle_the_grip_point_along_local_y() -> None:
    for k, h, delta in [(0, 0, 0.02), (3, 2, 0.01), (6, 3, 0.02)]:
        a, b = world.fingertip_targets(k, h, delta, NUM_BASES)
        centre = (a + b) / 2
        np.testing.assert_allclose(centre[:2], world.base_position(k, NUM_BASES)[:2], atol=1e-12)
        assert centre[2] == pytest.approx(0.01 + 0.02 * h)
        assert np.linalg.norm(a - b) == pytest.approx(2 * delta)
        theta = world.base_yaw(k, NUM_BASES)
        local_y = np.array([-math.sin(theta), math.cos(theta), 0.0])
        assert abs(np.dot(b - a, local_y)) == pytest.approx(2 * delta)


def test_pose_symbols_cover_every_base_level_and_grip() -> None:
    symbols = ik.pose_symbols(NUM_BASES)
    assert len(symbols) == NUM_BASES * 4 * 2 + 1 == 57  # the paper's tar register
    assert len(set(symbols)) == len(symbols)
    assert {"to0_0", "tc6_3", "rest"} <= set(symbols)
    assert ik.location_symbol(2, 3) == "l2_3"
    with pytest.raises(NeurovmError):
        ik.pose_targets("tx1_1", NUM_BASES)


# --------------------------------------------------------------------------- IK


def test_robot_loads_with_the_joint_order_of_reference_facts() -> None:
    client = pb.connect(pb.DIRECT)
    try:
        robot = world.load_robot(client)
        names = [
            pb.getJointInfo(robot, j, physicsClientId=client)[1].decode()
            for j in range(pb.getNumJoints(robot, physicsClientId=client))
        ]
        assert names == ["m1", "m2", "m3", "m4", "m5", "t7f", "m6", "t7m"]
        fixed = [
            j
            for j in range(len(names))
            if pb.getJointInfo(robot, j, physicsClientId=client)[2] == pb.JOINT_FIXED
        ]
        assert fixed == [5, 7]
    finally:
        pb.disconnect(physicsClientId=client)


def test_pose_table_puts_fingertips_on_their_targets(poses: dict[str, np.ndarray]) -> None:
    # Independent forward kinematics in a fresh client against targets rebuilt here.
    client = pb.connect(pb.DIRECT)
    try:
        robot = pb.loadURDF(str(world.urdf_path()), useFixedBase=True, physicsClientId=client)
        worst = 0.0
        for k in range(NUM_BASES):
            theta = (math.pi - 1.57) / 2 + 1.57 * k / (NUM_BASES - 1)
            centre = np.array([-0.16 * math.cos(theta), -0.16 * math.sin(theta), 0.0])
            local_y = np.array([-math.sin(theta), math.cos(theta), 0.0])
            for h in range(4):
                for kind, delta in (("to", 0.02), ("tc", 0.01)):
                    angles = poses[f"{kind}{k}_{h}"]
                    assert angles.shape == (6,) and np.all(np.abs(angles) <= math.pi)
                    for joint, angle in zip((0, 1, 2, 3, 4, 6), angles):
                        pb.resetJointState(robot, joint, angle, physicsClientId=client)
                    states = pb.getLinkStates(
                        robot, [5, 7], computeForwardKinematics=1, physicsClientId=client
                    )
                    grip = centre + np.array([0.0, 0.0, 0.01 + 0.02 * h])
                    fixed_tip, moving_tip = np.array(states[0][4]), np.array(states[1][4])
                    worst = max(
                        worst,
                        float(np.linalg.norm(fixed_tip - (grip - delta * local_y))),
                        float(np.linalg.norm(moving_tip - (grip + delta * local_y))),
                    )
        np.testing.assert_array_equal(poses["rest"], np.zeros(6))
    finally:
        pb.disconnect(physicsClientId=client)
    print(f"IK worst fingertip error {worst * 1000:.2e} mm")
    assert worst < 1e-3  # both pose methods (tests/test_sim_ik.py checks each)
    report = ik.pose_table_report(NUM_BASES)
    assert report.max_error == pytest.approx(worst, abs=1e-7)


def test_pose_table_cache_is_written_once_and_read_back(
    poses: dict[str, np.ndarray], tmp_path: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("NEUROVM_CACHE", str(tmp_path))
    ik._cached_table.cache_clear()
    try:
        solved = ik.pose_table(NUM_BASES)
        files = list(tmp_path.iterdir())
        assert [f.name for f in files] == [f"ik-{ik.cache_key(NUM_BASES)}.json"]  # no temp left
        data = json.loads(files[0].read_text())
        assert data["max_error_m"] < 1e-3
        assert data["method"] == ik.DEFAULT_POSE_METHOD
        ik._cached_table.cache_clear()
        again = ik.pose_table(NUM_BASES)  # from the file this time
        for symbol, angles in solved.items():
            np.testing.assert_array_equal(again[symbol], angles)
            np.testing.assert_array_equal(poses[symbol], angles)
        assert ik.cache_key(5) != ik.cache_key(NUM_BASES)
        files[0].write_text("{ damaged")  # a damaged cache is solved again, not trusted
        ik._cached_table.cache_clear()
        np.testing.assert_array_equal(ik.pose_table(NUM_BASES)["tc3_2"], solved["tc3_2"])
    finally:
        ik._cached_table.cache_clear()


# --------------------------------------------------------------------------- eq. 10 and towers


def test_on_top_relation_follows_eq_10() -> None:
    s = world.CUBE_SIDE
    positions = {
        "b0": np.array([0.0, 0.0, 0.01]),
        "b1": np.array([0.004, -0.004, 0.03]),  # on b0, within s/2
        "b2": np.array([0.0, 0.0, 0.07]),  # also above b0 and b1, but higher
        "b3": np.array([s / 2 + 1e-4, 0.0, 0.03]),  # just outside s/2 of b0
        "b4": np.array([0.1, 0.1, 0.01]),
    }
    assert world.on_top_relation(positions) == {
        "b0": "b1",
        "b1": "b2",
        "b2": None,
        "b3": None,
        "b4": None,
    }


def test_towers_reading_places_every_block_once() -> None:
    nb = NUM_BASES
    positions = {
        "b0": world.cube_position(2, 0, nb),
        "b1": world.cube_position(2, 1, nb),
        "b2": world.cube_position(5, 0, nb),
        # knocked off the arc, lying on the ground nearer base 5 than any other
        "b3": world.cube_position(5, 0, nb) + np.array([0.0, -0.05, 0.0]),
    }
    towers = world.towers_from_positions(positions, nb)
    # (metric36 X1: on a free base of its own, not stacked onto b2, which it is not on)
    assert towers[2] == ["b0", "b1"] and towers[5] == ["b2"] and ["b3"] in towers
    assert sorted(name for tower in towers for name in tower) == ["b0", "b1", "b2", "b3"]


def test_reset_places_cubes_and_reads_them_back() -> None:
    start = [["b3", "b1", "b0"], [], ["b2"], [], [], [], ["b4"]]
    with World(NUM_BASES, settle_steps=0) as w:  # placed as they are, 0.1 mm of air apart
        w.reset(start)
        positions = w.block_positions()
        for k, tower in enumerate(start):
            for h, name in enumerate(tower):
                np.testing.assert_allclose(positions[name], world.cube_position(k, h, NUM_BASES))
        assert positions["b1"][2] == pytest.approx(0.01 + 0.0201)
    with World(NUM_BASES) as w:  # landed: each cube on the one below, within 0.05 mm
        w.reset(start)
        positions = w.block_positions()
        assert w.physics_steps == 0  # the settling is the scene's, not the episode's
        for k, tower in enumerate(start):
            for h, name in enumerate(tower):
                np.testing.assert_allclose(positions[name], world.cube_position(k, h, NUM_BASES)
                                           - [0, 0, 0.0001 * h], atol=5e-5)
        w.settle(120)
        assert w.towers() == start
        assert w.on_top() == {"b3": "b1", "b1": "b0", "b0": None, "b2": None, "b4": None}
        np.testing.assert_allclose(w.joint_angles(), np.zeros(6), atol=5e-3)  # holds rest


@pytest.mark.parametrize(
    "towers",
    [
        [["b0"]],  # too few towers
        [["b0", "b1", "b2", "b3"], [], [], [], [], [], []],  # too tall
        [["b0"], ["b0"], [], [], [], [], []],  # twice
        [["x1"], [], [], [], [], [], []],  # bad name
    ],
)
def test_bad_towers_raise_the_project_error(towers: list[list[str]]) -> None:
    with World(NUM_BASES) as w, pytest.raises(NeurovmError):
        w.reset(towers)


# --------------------------------------------------------------------------- motions


@pytest.mark.parametrize("norm", ["l2", "linf"])
def test_move_to_interpolates_for_norm_over_speed_seconds(
    poses: dict[str, np.ndarray], norm: str
) -> None:
    # Hand computation: the Euclidean joint distance, or the largest single joint's (the
    # paper authors' code), over 1.5 rad/s, in steps of 1/240 s.
    with World(NUM_BASES, motion_norm=norm) as w:
        target = poses["to3_1"]
        result = w.move_to(target)
        distance = np.linalg.norm(target) if norm == "l2" else np.max(np.abs(target))
        assert result.steps == math.ceil(distance / 1.5 * 240)
        assert np.max(np.abs(result.joints - target)) < 0.05  # a little lag, no more
        assert w.physics_steps == result.steps
        assert w.move_to(w.joint_angles()).steps == 1  # nothing to do still takes one step
        with pytest.raises(NeurovmError):
            w.move_to([0.0] * 5)
        with pytest.raises(NeurovmError):
            w.move_to([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])


def test_feedforward_removes_the_position_loops_lag(poses: dict[str, np.ndarray]) -> None:
    # Position gain 0.25 with target velocity 0: at a steady commanded velocity the joint
    # settles where 0.25 * error / dt equals that velocity, i.e. about 4 steps' worth of
    # motion behind the command. Commanding the interpolation's velocity as well leaves no
    # steady error (what remains is gravity's sag and the stop at the last step).
    target = poses["to3_1"]
    lag = {}
    for feedforward in (False, True):
        with World(NUM_BASES, motion_norm="linf", feedforward=feedforward) as w:
            result = w.move_to(target)
            lag[feedforward] = float(np.max(np.abs(result.joints - target)))
    per_step = float(np.max(np.abs(target))) / result.steps  # rad of the fastest joint
    assert lag[False] > 2 * per_step
    assert lag[True] < 0.5 * per_step


@pytest.mark.parametrize("target", [[1e6] * 6, [0, 0, 0, 0, 0, 6.3], [0, 0, 0, 0, 0, -7.0]])
def test_a_joint_target_beyond_one_turn_is_refused_before_any_step(target) -> None:
    """A diverged command (tuned ik weights x 1e5, a poisoned pose cache) would be a motion of
    days and millions of waypoints: refused at once, the world not stepped."""
    with World(3) as w:
        with pytest.raises(NeurovmError, match="within \\+-6.28 rad"):
            w.move_to(target)
        assert w.physics_steps == 0
        assert w.move_to([0, 0, 0, 0, 0, 6.28]).steps > 0  # one turn is still a command


def test_an_unknown_motion_norm_raises_the_project_error() -> None:
    with pytest.raises(NeurovmError, match="motion norm"):
        World(NUM_BASES, motion_norm="l1")


def test_movement_penalty_is_eq_11_sampled_every_5_steps(poses: dict[str, np.ndarray]) -> None:
    with World(NUM_BASES) as w:
        w.reset(START)
        # Placed cubes drop the 0.1 mm between levels at first; once they rest and the arm
        # passes nowhere near them, nothing moves and nothing is penalised.
        w.settle(600)
        assert w.move_to(poses["to2_3"]).movement_penalty < 1e-6
        samples: list[float] = []

        def record(step: int) -> None:
            if step % 5 == 0:
                tips = w.fingertips()
                gripper = tips.mean(axis=0)
                rho = 0.0
                for name, body in w.cube_ids.items():
                    velocity = np.array(pb.getBaseVelocity(body, physicsClientId=w.client)[0])
                    rho += np.linalg.norm(velocity) * np.linalg.norm(
                        w.block_positions()[name] - gripper
                    )
                samples.append(rho)

        w.move_to(poses["to1_3"])
        w.move_to(poses["to1_1"])
        w.move_to(poses["tc1_1"])
        result = w.move_to(poses["tc1_3"], on_step=record)  # lifts b2: it moves, held
        assert len(samples) == math.ceil(result.steps / 5)
        assert result.movement_penalty == pytest.approx(5 * sum(samples), rel=1e-9)
        # Knocking a tower over costs far more than carrying a cube.
        w.reset(START)
        sweep = w.move_to(poses["to1_0"]).movement_penalty  # straight down through b2
        assert sweep > 2 * result.movement_penalty > 0


def test_scripted_pick_and_place_moves_a_cube(poses: dict[str, np.ndarray]) -> None:
    towers, on_top, positions, results = _run_script(True, poses)
    assert towers == EXPECTED
    assert on_top == {"b0": "b2", "b1": None, "b2": None}
    np.testing.assert_allclose(positions["b2"][:2], positions["b0"][:2], atol=0.005)
    assert positions["b2"][2] == pytest.approx(0.03, abs=0.002)
    assert all(r.movement_penalty >= 0 for r in results)


def test_same_inputs_give_identical_cube_positions(poses: dict[str, np.ndarray]) -> None:
    _, _, first, _ = _run_script(True, poses)
    _, _, second, _ = _run_script(True, poses)
    for name in first:
        np.testing.assert_array_equal(first[name], second[name])
    # A reused World gives the same again: reset rebuilds the simulation from scratch.
    with World(NUM_BASES) as w:
        for _ in range(2):
            w.reset(START)
            for symbol in _pick_and_place(*MOVE):
                w.move_to(poses[symbol])
            for name, position in w.block_positions().items():
                np.testing.assert_array_equal(position, first[name])


def test_fast_and_default_physics_give_the_same_towers(poses: dict[str, np.ndarray]) -> None:
    fast = _run_script(True, poses)
    default = _run_script(False, poses)
    assert fast[0] == default[0] == EXPECTED
    assert fast[1] == default[1]


def test_closed_world_refuses_work() -> None:
    w = World(NUM_BASES)
    w.close()
    w.close()
    with pytest.raises(NeurovmError):
        w.joint_angles()


# --------------------------------------------------------------------------- pictures


def test_render_still_and_recorder(poses: dict[str, np.ndarray], tmp_path) -> None:
    import imageio.v3 as imageio

    from neurovm.sim import render

    with World(NUM_BASES) as w:
        w.reset(START)
        image = render.render_still(w, 160, 120)
        assert image.shape == (120, 160, 3) and image.dtype == np.uint8
        assert image.std() > 10  # a scene, not a blank
        recorder = render.MotionRecorder(
            w, every=40, width=96, height=72, start_towers=START, goal_towers=EXPECTED
        )
        recorder.capture()
        steps = w.move_to(poses["to1_3"], on_step=recorder).steps
        assert len(recorder.frames) == 1 + steps // 40
        assert recorder.frames[0].shape == (72 + render.STRIP_HEIGHT, 96, 3)
        path = recorder.save(tmp_path / "motion.gif")
        frames = imageio.imread(path, index=None)
        assert frames.shape[0] == len(recorder.frames)
        assert [p.name for p in tmp_path.iterdir()] == ["motion.gif"]
        with pytest.raises(NeurovmError):
            recorder.save(tmp_path / "motion.avi")
        if render.mp4_backend() is not None:  # the dev extra installs PyAV
            mp4 = recorder.save(tmp_path / "motion.mp4")
            assert imageio.imread(mp4, index=None).shape[0] == len(recorder.frames)
            mp4.unlink()
        with pytest.MonkeyPatch.context() as mp:  # and a machine without any MP4 writer
            mp.setattr(render, "mp4_backend", lambda: None)
            with pytest.raises(NeurovmError, match="mp4"):
                recorder.save(tmp_path / "motion.mp4")
        assert [p.name for p in tmp_path.iterdir()] == ["motion.gif"]


@pytest.mark.slow
@pytest.mark.parametrize("fast", [True, False])
def test_random_pick_and_place_moves_mostly_succeed(
    fast: bool, poses: dict[str, np.ndarray]
) -> None:
    """Grasp quality: random single moves among 5 random towers, read back after each.

    The paper's reference fails some moves too (its Figure 4; about 3 % of moves, to judge
    by its error rates). Measured here: 66/72 (fast) and 64/72 (default). Most failures are
    the carried cube clipping the top cube of a full tower on the way past: between perch
    poses only m1 turns, so the cube travels at constant height with its bottom at about
    0.059 m, and a tower of three reaches 0.060 m. Grasps themselves almost never fail. A
    drop well below 85 % means the grasp or the arm's tracking broke.
    """
    ok = total = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        towers: list[list[str]] = [[] for _ in range(NUM_BASES)]
        for n in range(5):  # the paper's sampler: each block on a random tower with room
            towers[int(rng.choice([k for k in range(NUM_BASES) if len(towers[k]) < 3]))].append(
                f"b{n}"
            )
        with World(NUM_BASES, fast=fast) as w:
            w.reset(towers)
            for _ in range(6):
                k = int(rng.choice([k for k in range(NUM_BASES) if towers[k]]))
                free = [j for j in range(NUM_BASES) if j != k and len(towers[j]) < 3]
                j = int(rng.choice(free))
                src, dst = (k, len(towers[k]) - 1), (j, len(towers[j]))
                towers[j].append(towers[k].pop())
                for symbol in _pick_and_place(src, dst)[:-1]:
                    w.move_to(poses[symbol])
                total += 1
                read = w.towers()
                ok += read == towers
                towers = read
                if any(len(tower) > 3 for tower in towers):
                    break
    print(f"fast={fast}: {ok}/{total} moves read back as planned")
    assert ok >= 0.85 * total, f"{ok}/{total} moves succeeded"


def test_sleep_at_reset_keeps_cubes_still_until_touched(poses: dict[str, np.ndarray]) -> None:
    with World(NUM_BASES, sleep_at_reset=True) as w:
        w.reset(START)
        w.settle(1)  # Bullet integrates the first step before the sleep takes hold
        placed = w.block_positions()
        w.settle(60)
        for name, position in w.block_positions().items():  # asleep: nothing moves
            np.testing.assert_array_equal(position, placed[name])
        for symbol in _pick_and_place(*MOVE):
            w.move_to(poses[symbol])
        assert w.towers() == EXPECTED  # touching wakes them
        assert w.on_top() == {"b0": "b2", "b1": None, "b2": None}
    with World(NUM_BASES) as w:  # the default: placed cubes settle onto each other
        w.reset(START)
        w.settle(60)
        assert w.block_positions()["b2"][2] < world.cube_position(1, 1, NUM_BASES)[2] - 5e-5


def test_solver_settings_reach_bullet() -> None:
    with World(NUM_BASES, solver_iterations=17, solver_residual=1e-4) as w:
        params = pb.getPhysicsEngineParameters(physicsClientId=w.client)
        assert params["numSolverIterations"] == 17  # the residual is not read back by PyBullet
        w.reset(START)  # and they survive resetSimulation
        assert pb.getPhysicsEngineParameters(physicsClientId=w.client)["numSolverIterations"] == 17


@pytest.mark.parametrize("bases", [1, 11, 10**9, 2.0, True])
def test_a_world_outside_the_bases_limit_is_refused_before_any_work(bases):
    """World(10**9) built bases for ever; 11 was accepted while every problem of 11 bases
    is refused (limits.MAX_BASES)."""
    with pytest.raises(NeurovmError, match="num_bases must be an integer from 2 to 10"):
        World(bases)
