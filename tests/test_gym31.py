"""Held-out campaign gym31: the Gymnasium env's episode accounting and the World's step count."""

from __future__ import annotations

import pytest

pytest.importorskip("pybullet")

from neurovm.blocks.problem import Problem
from neurovm.errors import NeurovmError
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
