"""metric36: what an episode reports against what PyBullet shows, read by an oracle of its own.

The oracle reads every cube's centre and orientation straight from the World's PyBullet
client (no product reading), finds which cube rests on which (centres one side apart in z
within 4 mm, a fifth of a side; footprints overlapping in x and y) and computes eq. 10's
on-top pairs by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

pb = pytest.importorskip("pybullet")

SIDE = 0.02  # m, the cubes' side (checked against each cube's collision shape below)


def _cubes(world) -> dict[str, np.ndarray]:
    """Block -> centre, read from PyBullet itself."""
    out = {}
    for name, body in world.cube_ids.items():
        shape = pb.getCollisionShapeData(body, -1, physicsClientId=world.client)[0]
        assert shape[3][0] == pytest.approx(SIDE)  # a box of the side the oracle assumes
        out[name] = np.array(pb.getBasePositionAndOrientation(
            body, physicsClientId=world.client)[0])
    return out


def _eq10(centres: dict[str, np.ndarray]) -> set[tuple[str, str]]:
    """Eq. 10 by hand: under each cube, the lowest cube above it within s/2 in x and y."""
    pairs = set()
    for b, p in centres.items():
        above = [(q[2], o) for o, q in centres.items()
                 if q[2] > p[2] and max(abs(q[0] - p[0]), abs(q[1] - p[1])) < SIDE / 2]
        if above:
            pairs.add((b, min(above)[1]))
    return pairs


def _resting(centres: dict[str, np.ndarray]) -> set[tuple[str, str]]:
    """(b, b') where b' physically rests on b: one side higher within 4 mm, footprints
    overlapping."""
    return {(b, o) for b, p in centres.items() for o, q in centres.items()
            if b != o and abs(q[2] - p[2] - SIDE) < 0.004
            and max(abs(q[0] - p[0]), abs(q[1] - p[1])) < SIDE}


def _pairs_of_towers(towers) -> set[tuple[str, str]]:
    return {(t[i], t[i + 1]) for t in towers for i in range(len(t) - 1)}


def _move(world, name: str, xyz) -> None:
    body = world.cube_ids[name]
    _, orientation = pb.getBasePositionAndOrientation(body, physicsClientId=world.client)
    pb.resetBasePositionAndOrientation(body, list(xyz), orientation,
                                       physicsClientId=world.client)


# --------------------------------------------------------------------------- X1


def test_x1_a_cube_knocked_off_beside_a_tower_is_not_read_on_top_of_it():
    """A cube lying on the ground beside a full tower (4 cm off, nearer its base than any
    other) was read stacked on that tower: `final` showed a goal pair the world lacks while
    `missing_pairs` (eq. 10) named it missing. The reading's pairs are now what the cubes
    rest on."""
    from neurovm.sim.geometry import base_position
    from neurovm.sim.world import World

    start = [[], [], ["b3", "b4", "b6"], ["b2"], ["b5"], ["b0", "b1"], []]
    with World(7) as world:
        world.reset(start)
        x, y, _ = base_position(2, 7)
        _move(world, "b6", (x + 0.012, y - 0.038, SIDE / 2))  # knocked off, on the ground
        world.settle(60)
        centres = _cubes(world)
        truth = _resting(centres)
        assert ("b4", "b6") not in truth and ("b4", "b6") not in _eq10(centres)
        towers = world.towers()
        assert _pairs_of_towers(towers) == truth == _eq10(centres)
        assert sorted(b for t in towers for b in t) == sorted(b for t in start for b in t)
        assert towers[2] == ["b3", "b4"]


def test_x1_solve_final_shows_no_pair_that_missing_pairs_says_is_missing():
    """Through solve (the `final` of `solve --json`, of `demo --json` and of validate's
    trials.jsonl): a 7-block trial whose carried b4 knocks b6 off the tower b3-b4-b6 in the
    default world. Its final towers hold exactly the on-top pairs the cubes rest on."""
    from neurovm.episode import solve
    from neurovm.experiments.validate import trial_problem
    from neurovm.sim.world import World

    problem = trial_problem(0, 7, 7)
    with World(7) as world:
        ep, _ = solve(problem, "rvm", "pybullet", world=world)
        centres = _cubes(world)
    eq10 = _eq10(centres)
    goal = _pairs_of_towers(problem.goal)
    missing = sorted(map(list, goal - eq10))
    assert missing and ep.missing_pairs == missing and ep.symbolic_distance == len(missing)
    assert _pairs_of_towers(ep.final) == eq10 == _resting(centres)
    assert not {tuple(p) for p in ep.missing_pairs} & _pairs_of_towers(ep.final)


# --------------------------------------------------------------------------- X2


def test_x2_agrees_compares_bases_too_as_the_readme_now_says():
    """Hard-world trial (5 blocks, #6): the carry of b2 drags b1 from base 1 to base 3. The
    world and the program hold the same on-top pairs (eq. 10 by hand), yet `agrees` is
    false, rightly: b1 stands on another base than the program believes. The README said
    `agrees` meant the same on-top pairs; it now says the same towers on the same bases."""
    from pathlib import Path

    from neurovm.blocks.distance import on_top_pairs
    from neurovm.episode import solve
    from neurovm.experiments.validate import trial_problem
    from neurovm.sim.geometry import base_positions
    from neurovm.sim.perturb import parse_world, world_seed
    from neurovm.sim.world import World

    problem = trial_problem(0, 5, 6)
    with World(7, setting=parse_world("hard")) as world:
        ep, _ = solve(problem, "rvm", "pybullet", world=world, world_seed=world_seed(0, 5, 6))
        centres = _cubes(world)
    assert _eq10(centres) == on_top_pairs(ep.program_final)
    bases = base_positions(7)[:, :2]
    believed = next(k for k, t in enumerate(ep.program_final) if "b1" in t)
    near = np.linalg.norm(bases - centres["b1"][:2], axis=1)
    assert near.min() < SIDE / 2 and int(near.argmin()) != believed  # b1 is on another base
    assert ep.agrees is False
    readme = " ".join((Path(__file__).parents[1] / "README.md").read_text().split())
    said = readme.split("`agrees` (", 1)[1].split(")", 1)[0]
    assert "bases" in said and "the two hold the same on-top pairs:" not in said
