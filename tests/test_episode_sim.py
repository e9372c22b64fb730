"""Machine and world in closed loop (issue 4): both machines solve a 3-block problem in PyBullet."""

from __future__ import annotations

import numpy as np
import pytest

from neurovm.blocks.problem import Problem
from neurovm.episode import solve

pytestmark = pytest.mark.sim

THREE_BLOCKS = Problem.from_json({
    "bases": 7,
    "start": [["b0", "b1"], [], [], ["b2"], [], [], []],
    "goal": [[], ["b2", "b0", "b1"], [], [], [], [], []],
})


@pytest.fixture(scope="module")
def episodes():
    from neurovm.sim.world import World

    out = {}
    with World(7) as world:
        for m in ("rvm", "nvm"):
            ep, res = solve(THREE_BLOCKS, m, "pybullet", world=world)
            out[m] = (ep, res, world.block_positions())
    return out


@pytest.mark.parametrize("machine", ["rvm", "nvm"])
def test_three_block_problem_solved_in_pybullet(episodes, machine):
    ep, _, _ = episodes[machine]
    assert ep.outcome == "halt"
    assert ep.symbolic_distance == 0, ep.final
    assert ep.agrees, (ep.final, ep.program_final)
    assert ep.movement_penalty is not None and ep.movement_penalty >= 0
    assert ep.physics_steps > 0 and len(ep.penalties) == ep.motions


def test_both_machines_send_the_same_joint_commands(episodes):
    r = episodes["rvm"][1].outputs["jnt"]
    n = episodes["nvm"][1].outputs["jnt"]
    assert [t for t, _ in r] == [t for t, _ in n]
    np.testing.assert_allclose([v for _, v in n], [v for _, v in r], atol=1e-5)
    # ... so the world ends in (almost) the same place
    pr, pn = episodes["rvm"][2], episodes["nvm"][2]
    for b in pr:
        np.testing.assert_allclose(pn[b], pr[b], atol=2e-3)
