"""Held-out campaign gym31: the Gymnasium env's episode accounting and the World's step count."""

from __future__ import annotations

import gymnasium
import numpy as np
import pybullet  # noqa: F401  (a core dependency: missing is a failure, not a skip)
import pytest

from neurovm.blocks.problem import Problem
from neurovm.errors import NeurovmError
from neurovm.sim import ENV_ID
from neurovm.sim.env import PoppyBlocksEnv
from neurovm.sim.world import World

pytestmark = pytest.mark.sim

# b1 from base 1 onto b0: one pair to make, so an episode of rest poses ends at distance 1
ONE_PAIR = Problem(bases=3, max_height=3, start=(("b0",), ("b1",), ()),
                   goal=(("b0", "b1"), (), ()))
REST = [0.0] * 6


def test_g3_steps_before_a_raising_on_step_are_counted():
    # G3: the world ran 5 physics steps, then on_step(4) raised, and physics_steps said 0
    def hook(i: int) -> None:
        if i == 4:
            raise RuntimeError("stop here")

    with World(3) as world:
        world.reset([["b0", "b1"], [], []])
        with pytest.raises(RuntimeError, match="stop here"):
            world.move_to([0.5] * 6, on_step=hook)
        assert world.physics_steps == 5
        done = world.move_to([0.0] * 6)
        assert world.physics_steps == 5 + done.steps


def test_g2_step_after_the_end_of_an_episode_raises_until_reset():
    # G2: after truncation step() moved the arm on and paid the end distance (-1) again
    with PoppyBlocksEnv(num_blocks=2, num_bases=3, max_motions=2) as env:
        env.reset(options={"problem": ONE_PAIR})
        assert not env.step(REST)[3] and not env.episode_ended
        _, reward, terminated, truncated, info = env.step(REST)
        assert truncated and not terminated and env.episode_ended
        assert info["reward_symbolic"] == -1.0
        assert reward == pytest.approx(-info["movement_penalty"] - 1.0)
        steps = env.world.physics_steps
        for _ in range(2):
            with pytest.raises(NeurovmError, match="the episode has ended .*call reset"):
                env.step(REST)
        assert env.world.physics_steps == steps  # nothing simulated
        env.reset(options={"problem": ONE_PAIR})
        assert not env.episode_ended
        assert env.step(REST)[4]["reward_symbolic"] == 0.0


def _rest_episode(env, motions: int) -> list[tuple]:
    env.reset(options={"problem": ONE_PAIR})
    return [env.step(REST)[1:] for _ in range(motions)]


def test_g1_gymnasium_time_limit_pays_the_end_distance():
    # G1: gymnasium.make(..., max_episode_steps=2) truncated after 2 motions with
    # reward_symbolic 0.0: the end distance (1 here) was never paid
    env = gymnasium.make(ENV_ID, num_blocks=2, num_bases=3, max_episode_steps=2)
    try:
        first, last = _rest_episode(env, 2)
        assert not any(first[1:3]) and first[3]["reward_symbolic"] == 0.0
        reward, terminated, truncated, info = last
        assert truncated and not terminated
        assert info["reward_symbolic"] == -1.0
        assert reward == pytest.approx(-info["movement_penalty"] - 1.0)
        with pytest.raises(NeurovmError, match="the episode has ended"):  # (and G2 with it)
            env.step(REST)
        # a limit past the env's own max_motions: the env's truncation pays it, once
        again = gymnasium.make(ENV_ID, num_blocks=2, num_bases=3, max_motions=1,
                               max_episode_steps=1)
        try:
            (reward, _, truncated, info), = _rest_episode(again, 1)
            assert truncated and info["reward_symbolic"] == -1.0
            assert reward == pytest.approx(-info["movement_penalty"] - 1.0)
        finally:
            again.close()
    finally:
        env.close()


def test_g1_own_time_limit_with_pay_end_distance_and_the_same_rewards_as_max_motions():
    from gymnasium.wrappers import TimeLimit

    from neurovm.sim import PayEndDistance

    with PoppyBlocksEnv(num_blocks=2, num_bases=3, max_motions=3) as bare:
        by_env = _rest_episode(bare, 3)
    wrapped = PayEndDistance(TimeLimit(PoppyBlocksEnv(num_blocks=2, num_bases=3), 3))
    try:
        by_wrapper = _rest_episode(wrapped, 3)
        assert wrapped.unwrapped.end_episode() == 0.0  # ended and paid already
    finally:
        wrapped.close()
    assert [r[:3] for r in by_wrapper] == [r[:3] for r in by_env]  # bit for bit
    assert [r[3]["reward_symbolic"] for r in by_wrapper] == [0.0, 0.0, -1.0]
    with pytest.raises(TypeError, match="PayEndDistance wraps a PoppyBlocksEnv"):
        PayEndDistance(gymnasium.make("CartPole-v1"))


def test_g4_a_closed_env_says_the_env_is_closed():
    # G4: reset/step/render of a closed env said "this World is closed; create a new one"
    env = PoppyBlocksEnv(num_blocks=2, num_bases=3, render_mode="rgb_array", render_size=(8, 8))
    env.reset(options={"problem": ONE_PAIR})
    env.close()
    env.close()  # twice is fine
    for call in (lambda: env.reset(seed=0), lambda: env.step(REST), env.render,
                 env.unwrapped.end_episode):
        with pytest.raises(NeurovmError, match="this PoppyBlocksEnv is closed; make a new one"):
            call()


def test_g5_an_episode_does_not_end_solved_while_the_gripper_holds_the_cube():
    # G5: eq. 10 counts b1 carried over b0 as on b0, and the env said terminated at tc0_3,
    # b1 still in the closed gripper three levels up; the release (to0_1) was never made
    from neurovm.episode import machine_commands

    commands = machine_commands([ONE_PAIR], "rvm", sim="pybullet").commands[0]
    with PoppyBlocksEnv(num_blocks=2, num_bases=3) as env:
        env.reset(options={"problem": ONE_PAIR})
        seen = []
        for pose, joints in zip(commands.poses, commands.joints):
            _, _, terminated, truncated, info = env.step(joints)
            seen.append((pose, info["symbolic_distance"], terminated))
            if pose.startswith("tc"):  # closed on the cube from tc1_0 on
                assert env.world.cubes_touching_arm() == (["b1"] if len(seen) > 2 else [])
            assert not truncated and info["reward_symbolic"] == 0.0
            if terminated:
                assert env.world.cubes_touching_arm() == []
                break
    assert seen[4:] == [("tc0_3", 0, False), ("tc0_1", 0, False), ("to0_1", 0, True)]


@pytest.mark.parametrize("target", ["abcdef", ["0.1"] * 6, [True] * 6, [0.1] * 5 + [None],
                                    {"m1": 0.1}, [0j] * 6, None])
def test_g6_world_move_to_refuses_targets_that_are_not_numbers(target):
    # G6: ["0.1"] * 6 and [True] * 6 were taken as angles, complex ones with numpy's
    # ComplexWarning; "abcdef" and a dict said numpy's "could not convert" / "float() argument"
    with World(3) as world:
        world.reset([["b0"], ["b1"], []])
        with pytest.raises(TypeError, match=r"a joint target must be 6 angles in radians \(num"):
            world.move_to(target)
        assert world.physics_steps == 0
        with pytest.raises(NeurovmError, match="a joint target must be 6 finite angles"):
            world.move_to([[0.1, 0.2], [0.3]])  # ragged: the shape message, as before
        assert world.move_to(np.float32([0.1] * 6)).steps > 0


@pytest.mark.parametrize("world", [None, "world", 3])
def test_g7_motion_recorder_refuses_a_world_that_is_not_one_when_made(world):
    # G7: MotionRecorder(None) was made; as a move_to hook it failed at its first frame,
    # mid-motion, with `every` physics steps already run
    from neurovm.sim.render import MotionRecorder

    with pytest.raises(TypeError, match="world must be a World, got"):
        MotionRecorder(world, width=8, height=8)
    with World(3) as real:
        assert MotionRecorder(real, width=8, height=8).frames == []
