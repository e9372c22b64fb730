"""Held-out campaign gym31: the Gymnasium env's episode accounting and the World's step count."""

from __future__ import annotations

import pytest

pytest.importorskip("pybullet")

from neurovm.sim.world import World

pytestmark = pytest.mark.sim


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
