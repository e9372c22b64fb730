"""prob29: valid problems whose reported figures were wrong."""

from __future__ import annotations

import pytest

from neurovm.blocks.problem import Problem
from neurovm.episode import solve
from neurovm.sim.world import World

NOTHING_TO_DO = Problem.from_json({"bases": 7, "start": [[f"b{i}"] for i in range(7)],
                                   "goal": [[f"b{i}"] for i in range(7)]})


def test_a_problem_with_nothing_to_move_costs_no_movement_penalty() -> None:
    """F6: the first physics step gave every resting cube a landing speed (0.041 m/s on a
    cube, 0.002 on the ground), which eq. 11 charged five times over: 0.014 for seven cubes
    the arm never touched. The oracle: nothing moves, so the penalty is (close to) 0."""
    problem = NOTHING_TO_DO
    ep, _ = solve(problem, "rvm", "pybullet")
    assert ep.motions == 1 and ep.symbolic_distance == 0
    assert ep.movement_penalty < 2e-4, ep.movement_penalty
    with World(problem.bases, settle_steps=0) as unsettled:  # the scene before the fix
        old, _ = solve(problem, "rvm", "pybullet", world=unsettled)
    assert old.movement_penalty > 20 * max(ep.movement_penalty, 1e-4)


def test_a_still_arm_over_landed_towers_costs_nothing() -> None:
    """F6 on stacked cubes (the landing was 0.041 m/s there): the arm held at rest for a
    motion of 50 steps over a 3-high tower and a lone cube."""
    import numpy as np

    towers = [["b0", "b1", "b2"], [], ["b3"], []]
    penalties = []
    for steps in (0, None):
        with World(4, **({} if steps is None else {"settle_steps": steps})) as w:
            w.reset(towers)
            start = w.block_positions()
            penalties.append(sum(w.move_to(np.zeros(6)).movement_penalty for _ in range(50)))
            assert w.towers() == towers
            moved = max(np.linalg.norm(w.block_positions()[b] - start[b]) for b in start)
            assert moved < 5e-4  # nothing moved but the landing (0.1 mm of air a level)
    unsettled, settled = penalties
    assert settled < 0.01 and unsettled > 20 * settled, penalties  # (resting jitter: 5e-5 m/s)


def test_settle_steps_are_checked() -> None:
    for bad, err in (("72", TypeError), (-1, ValueError), (10**9, ValueError)):
        with pytest.raises(err, match="settle_steps"):
            World(3, settle_steps=bad)
