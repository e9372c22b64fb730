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
