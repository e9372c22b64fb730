"""Held-out campaign sim30: the Gymnasium env and the World API from Python."""

from __future__ import annotations

import pytest

from neurovm.errors import NeurovmError
from neurovm.sim.world import World


def test_s30_a1_movement_penalty_of_a_closed_world_says_closed():
    # S30-A1: PyBullet's "Not connected to physics server." came out of a closed World
    world = World(3)
    world.close()
    with pytest.raises(NeurovmError, match="this World is closed"):
        world.movement_penalty()


@pytest.mark.parametrize("on_step", [5, "print"])
def test_s30_a2_move_to_refuses_an_on_step_that_is_not_a_function(on_step):
    # S30-A2: "'int' object is not callable", raised after the first step had been simulated
    with World(3) as world:
        world.reset([["b0", "b1"], [], []])
        with pytest.raises(TypeError, match="on_step must be a function of the step or None"):
            world.move_to([0.3] * 6, on_step=on_step)
        assert world.physics_steps == 0
        assert world.move_to([0.3] * 6).steps > 0


@pytest.mark.parametrize("towers", [None, 5, [None, [], []], [["b0"], 7, []], [{"b0"}, [], []]])
def test_s30_a3_world_reset_names_towers_that_are_not_lists(towers):
    # S30-A3: None or 5 (or a tower of them) said "object of type 'NoneType' has no len()";
    # a set (no order) was placed in whatever order it iterated
    with World(3) as world, pytest.raises(NeurovmError, match="must be a list of"):
        world.reset(towers)
