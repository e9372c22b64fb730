"""World settings (issue 14, part 3): named perturbations of the PyBullet world, seeded per
episode. Oracles: the unperturbed world (the default setting must be it, bit for bit), the
draw's own bounds (each perturbation within what it says), PyBullet's own record of the
bodies (mass, friction, shape), and physics (a servo held long enough settles on its target)."""

from __future__ import annotations

import math
import re

import numpy as np
import pybullet as pb
import pytest

from neurovm.blocks.problem import Problem
from neurovm.episode import machine_commands, rollout, rollouts, solve
from neurovm.errors import NeurovmError
from neurovm.sim.geometry import CUBE_SIDE, base_yaw, cube_position
from neurovm.sim.perturb import DEFAULT_WORLD, PRESETS, WorldSetting, draw, parse_world
from neurovm.sim.scene import AIR, CUBE_MASS
from neurovm.sim.world import World

pytestmark = pytest.mark.sim

# 3 bases: b0 b1 on base 0, b2 on base 2 -> one tower b2 b0 b1 on base 1
THREE = Problem.from_json({"bases": 3, "start": [["b0", "b1"], [], ["b2"]],
                           "goal": [[], ["b2", "b0", "b1"], []]})
SHAKY = WorldSetting(size_spread=0.05, mass_spread=0.5, friction_scale=0.7, servo_bias=0.03,
                     grip_bias=0.01,
                     servo_gain_scale=0.8, base_jitter=0.004, yaw_jitter=0.2)


@pytest.fixture(scope="module")
def joints():
    return machine_commands([THREE], "rvm", sim="pybullet").commands[0].joints


def _episode(setting, joints, seed):
    with World(3, setting=setting) as w:
        ro = rollout(w, THREE, joints, world_seed=seed)
        return ro, w.block_positions()


def _start_poses(world):
    c = world.client
    return {n: pb.getBasePositionAndOrientation(b, physicsClientId=c)
            for n, b in world.cube_ids.items()}


# --------------------------------------------------------------------------- parsing


def test_presets_overrides_and_the_canonical_spec():
    assert parse_world("default") == DEFAULT_WORLD and DEFAULT_WORLD.is_default
    assert DEFAULT_WORLD.spec == "default"
    hard = parse_world("hard")
    assert hard == PRESETS["hard"] and not hard.is_default
    assert parse_world(hard.spec) == hard  # the spec is the preset written out
    assert "=" in hard.spec and "hard" not in hard.spec
    more = parse_world("hard, servo_bias=0.01")
    assert more.servo_bias == 0.01 and more.base_jitter == hard.base_jitter
    assert parse_world("friction_scale=0.5") == WorldSetting(friction_scale=0.5)
    assert parse_world(SHAKY.spec) == SHAKY
    assert parse_world("servo_bias=0").is_default  # neutral values are the default world


@pytest.mark.parametrize("text,needle", [
    ("friction_scale=abc", "must be a number"), ("bogus=1", "unknown key"),
    ("servo_bias=nan", "must be a number"), ("base_jitter=1e999", "finite"),
    ("servo_bias=0.0_1", "must be a number"), ("servo_bias=\u0660.\u0660\u0661", "must be a number"),
    ("servo_bias=1_0", "got '1_0'"), ("servo_bias=0x1", "must be a number"),
    ("base_jitter=-0.001", "[0, 0.004]"), ("base_jitter=0.5", "[0, 0.004]"),
    ("friction_scale=0", "[0.05, 4]"), ("nope", "unknown preset"), ("", "expected"),
    ("hard,,", "expected"), ("hard,hard", "KEY=VALUE"), ("servo_bias", "unknown preset"),
    ("x" * 1000, "too long"),
])
def test_bad_settings_are_one_line_errors(text, needle):
    with pytest.raises(NeurovmError) as e:
        parse_world(text)
    msg = str(e.value)
    assert needle in msg and "\n" not in msg and len(msg) < 400 and msg.startswith("--world")


def test_library_callers_are_checked_too():
    for bad in ({"mass_spread": -0.1}, {"servo_bias": float("nan")}, {"yaw_jitter": "1"},
                {"size_spread": True}):
        with pytest.raises(NeurovmError):
            WorldSetting(**bad)
    with pytest.raises(NeurovmError):
        World(3, setting="hard")
    for seed, kind in ((-1, ValueError), (2**63, ValueError), (1.5, TypeError), (True, TypeError)):
        with pytest.raises(kind, match=re.escape("a world seed must be an integer from 0 to "
                                                 "2**63 - 1")):
            draw(SHAKY, seed)
    a, b = draw(SHAKY, np.int64(7)), draw(SHAKY, 7)  # (numpy's integers: one check, trace.py)
    assert type(a.seed) is int and a.seed == 7 and a.joint_bias.tobytes() == b.joint_bias.tobytes()


# --------------------------------------------------------------------------- seeding


def test_default_setting_is_the_world_without_settings(joints):
    """The default world ignores the seed and equals a World made without a setting."""
    plain = None
    with World(3) as w:
        ro = rollout(w, THREE, joints)
        plain = (ro.penalties.tobytes(), ro.pairs, ro.physics_steps, w.block_positions())
    for seed in (None, 0, 12345):
        ro, pos = _episode(DEFAULT_WORLD, joints, seed)
        assert (ro.penalties.tobytes(), ro.pairs, ro.physics_steps) == plain[:3]
        for b in pos:
            assert pos[b].tobytes() == plain[3][b].tobytes()


def test_same_seed_same_episode_other_seed_other_episode(joints):
    a, pa = _episode(SHAKY, joints, 7)
    b, pb_ = _episode(SHAKY, joints, 7)
    assert a.penalties.tobytes() == b.penalties.tobytes() and a.pairs == b.pairs
    assert all(pa[n].tobytes() == pb_[n].tobytes() for n in pa)
    c, pc = _episode(SHAKY, joints, 8)
    assert a.penalties.tobytes() != c.penalties.tobytes()
    assert any(pa[n].tobytes() != pc[n].tobytes() for n in pa)


def test_a_world_reused_after_other_episodes_gives_the_same_episode(joints):
    with World(3, setting=SHAKY) as w:
        first = rollout(w, THREE, joints, world_seed=3)
        rollout(w, THREE, joints, world_seed=4)
        again = rollout(w, THREE, joints, world_seed=3)
    assert first.penalties.tobytes() == again.penalties.tobytes()


def test_a_cube_draw_does_not_depend_on_where_it_stands():
    p = draw(SHAKY, 11)
    assert p.cube(2, CUBE_SIDE, CUBE_MASS) == draw(SHAKY, 11).cube(2, CUBE_SIDE, CUBE_MASS)
    assert p.cube(2, CUBE_SIDE, CUBE_MASS) != p.cube(1, CUBE_SIDE, CUBE_MASS)
    with World(3, setting=SHAKY, settle_steps=0) as w:  # (the draw as placed, not landed)
        w.reset([["b0", "b1"], [], ["b2"]], seed=11)
        one = _start_poses(w)["b2"]
        w.reset([["b2"], ["b0"], ["b1"]], seed=11)
        two = _start_poses(w)["b2"]
    # b2 moved from base 2 to base 0: the same offset from its base, the same turn
    d1 = np.array(one[0][:2]) - cube_position(2, 0, 3)[:2]
    d2 = np.array(two[0][:2]) - cube_position(0, 0, 3)[:2]
    np.testing.assert_allclose(d1, d2, atol=1e-12)


# --------------------------------------------------------------------------- each perturbation


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_jitter_moves_start_cubes_within_its_bounds(seed):
    s = WorldSetting(base_jitter=0.004, yaw_jitter=0.2)
    towers = [["b0", "b1", "b3"], [], ["b2"]]
    with World(3, setting=s, settle_steps=0) as w:  # (as placed, not landed)
        w.reset(towers, seed=seed)
        poses = _start_poses(w)
    moved = 0.0
    for k, tower in enumerate(towers):
        for h, name in enumerate(tower):
            xyz, quat = poses[name]
            d = np.array(xyz) - cube_position(k, h, 3)
            assert np.all(np.abs(d[:2]) <= 0.004 + 1e-12)
            assert abs(d[2]) < 1e-9  # same size: same height
            yaw = pb.getEulerFromQuaternion(quat)[2]
            turn = math.remainder(yaw - base_yaw(k, 3), 2 * math.pi)
            assert abs(turn) <= 0.2 + 1e-9
            moved = max(moved, float(np.abs(d[:2]).max()))
    assert moved > 0.0005  # it does move them


def test_mass_size_and_friction_are_as_set():
    s = WorldSetting(size_spread=0.1, mass_spread=0.5, friction_scale=0.3)
    towers = [["b0", "b1", "b3"], [], ["b2"]]
    with World(3, setting=s, settle_steps=0) as w, World(3) as plain:  # (as placed)
        w.reset(towers, seed=5)
        plain.reset(towers)
        c, cubes = w.client, w.cube_ids
        p = w.perturbation
        sides = set()
        for k, tower in enumerate(towers):
            top = 0.0
            for h, name in enumerate(tower):
                want = p.cube(int(name[1:]), CUBE_SIDE, CUBE_MASS)
                info = pb.getDynamicsInfo(cubes[name], -1, physicsClientId=c)
                base = pb.getDynamicsInfo(plain.cube_ids[name], -1,
                                          physicsClientId=plain.client)
                assert info[0] == pytest.approx(want.mass)
                assert CUBE_MASS * 0.5 <= info[0] <= CUBE_MASS * 1.5
                assert info[1] == pytest.approx(0.3 * base[1])
                shape = pb.getCollisionShapeData(cubes[name], -1, physicsClientId=c)[0]
                np.testing.assert_allclose(shape[3], [want.side] * 3)
                assert CUBE_SIDE * 0.9 <= want.side <= CUBE_SIDE * 1.1
                sides.add(want.side)
                z = pb.getBasePositionAndOrientation(cubes[name], physicsClientId=c)[0][2]
                assert z - want.side / 2 == pytest.approx(top + (AIR if h else 0.0), abs=1e-12)
                top = z + want.side / 2
        assert len(sides) == 4


def test_servo_bias_offsets_where_the_joints_settle():
    s = WorldSetting(servo_bias=0.05, grip_bias=0.02)
    target = [0.3, -0.2, 0.4, 0.1, -0.3, 0.2]
    with World(3, setting=s) as w, World(3) as plain:
        w.reset([[], [], []], seed=9)
        plain.reset([[], [], []])
        bias = w.perturbation.joint_bias
        assert np.all(np.abs(bias[:5]) <= 0.05) and np.abs(bias).max() > 0.005
        assert abs(bias[5]) <= 0.02 and bias[5] != 0
        for world in (w, plain):
            world.move_to(target)
            world.settle(2000)
        np.testing.assert_allclose(plain.joint_angles(), target, atol=2e-3)
        np.testing.assert_allclose(w.joint_angles(), np.array(target) + bias, atol=2e-3)


def test_servo_offset_is_one_fixed_calibration_error_for_every_episode():
    """servo_offset: the same joint offset whatever the world seed, on m1..m5 only, within
    its bound; on top of servo_bias's per-episode draw; and the joints settle on it."""
    s = WorldSetting(servo_offset=0.04)
    offsets = [draw(s, seed).joint_bias for seed in (0, 7, 12345)]
    for o in offsets[1:]:
        np.testing.assert_array_equal(o, offsets[0])
    o = offsets[0]
    assert o[5] == 0 and np.all(np.abs(o) <= 0.04) and np.abs(o).max() > 0.01
    both = WorldSetting(servo_offset=0.04, servo_bias=0.02)
    np.testing.assert_allclose(draw(both, 7).joint_bias,
                               draw(WorldSetting(servo_bias=0.02), 7).joint_bias + o)
    assert parse_world(s.spec) == s and s.spec == "servo_offset=0.04"
    target = [0.3, -0.2, 0.4, 0.1, -0.3, 0.2]
    with World(3, setting=s) as w:
        w.reset([[], [], []], seed=3)
        w.move_to(target)
        w.settle(2000)
        np.testing.assert_allclose(w.joint_angles(), np.array(target) + o, atol=2e-3)


def test_lower_servo_gain_lags_more():
    target = [0.6, -0.4, 0.5, 0.2, -0.3, 0.2]
    lag = {}
    for scale in (1.0, 0.3):
        with World(3, setting=WorldSetting(servo_gain_scale=scale)) as w:
            end = w.move_to(target).joints
            lag[scale] = float(np.linalg.norm(end - np.array(target)))
    assert lag[0.3] > 1.5 * lag[1.0]


# --------------------------------------------------------------------------- episodes


def test_rvm_and_nvm_of_one_problem_meet_the_same_world(monkeypatch):
    """solve() with one world seed: both machines' episodes start from the same cubes and
    the same servo offsets (recorded at every reset)."""
    seen = []
    reset = World.reset

    def recording(self, towers, seed=None):
        reset(self, towers, seed)
        seen.append((seed, self.perturbation.joint_bias.tobytes(),
                     {n: p.tobytes() for n, p in self.block_positions().items()}))

    monkeypatch.setattr(World, "reset", recording)
    with World(3, setting=SHAKY) as w:
        seen.clear()
        for m in ("rvm", "nvm"):
            solve(THREE, m, "pybullet", world=w, world_seed=21)
    assert len(seen) == 2 and seen[0] == seen[1] and seen[0][0] == 21


def test_rollouts_take_one_world_seed_per_episode(joints):
    noise = np.zeros((1, len(joints), 6))
    with World(3, setting=SHAKY) as w:
        same = rollouts(THREE, joints, noise, world=w, world_seeds=[5, 5])
        other = rollouts(THREE, joints, noise, world=w, world_seeds=[5, 6])
        with pytest.raises(NeurovmError):
            rollouts(THREE, joints, noise, world=w, world_seeds=[5])
    assert same.penalties[0].tobytes() == same.penalties[1].tobytes()
    assert other.penalties[0].tobytes() == same.penalties[0].tobytes()
    assert other.penalties[1].tobytes() != same.penalties[1].tobytes()


def test_train_and_evaluate_record_and_use_the_world(tmp_path):
    import json

    from clihelp import invoke

    out, spec = tmp_path / "t", parse_world("servo_bias=0.03").spec
    code, _, err = invoke("train", "--iterations", "1", "--problems", "1", "--episodes", "3",
                          "--blocks", "3", "--bases", "3", "--seed", "7", "--workers", "1",
                          "--heldout-problems", "2", "--heldout-noisy", "1",
                          "--world", "servo_bias=0.03", "--out", str(out))
    assert code == 0, err
    assert json.loads((out / "config.json").read_text())["world"] == spec
    assert json.loads((out / "summary.json").read_text())["heldout"]["problems"] == 2
    ckpt = str(out / "checkpoint.pt")
    runs = {}
    for extra in ([], ["--world", "default"], ["--world", "servo_bias=0.03"]):
        code, text, err = invoke("evaluate", ckpt, "--problems", "2", "--workers", "1",
                                 "--json", *extra)
        assert code == 0, err
        runs[tuple(extra)] = json.loads(text)
    as_trained = runs[()]
    assert as_trained["world"] == spec and "world" not in runs[("--world", "default")]
    assert as_trained["compiled"] == runs[("--world", "servo_bias=0.03")]["compiled"]
    assert (as_trained["compiled"]["movement_penalty"]
            != runs[("--world", "default")]["compiled"]["movement_penalty"])
