"""Physics speed of the embodied world, in physics steps per second (prints JSON).

Scenes (7 bases, one World per figure, the robot driven with World.move_to, so the figures
include the per-step position command and the movement penalty sampled every 5 steps):

- ``physics_steps_per_s``: 5 cubes resting in towers, the arm moving between the perch
  poses above every base and rest (never touching a cube), ``fast=True``;
- ``physics_steps_per_s_default``: the same with ``fast=False`` (PyBullet's defaults);
- ``physics_steps_per_s_no_cubes``: the arm alone, same motions, ``fast=True``;
- ``pick_and_place_steps_per_s`` (and ``_default``): one scripted pick-and-place among the
  5 cubes, where cubes are touched, carried and woken.

Each figure is the best of ``repeats`` runs (wall clock), after 2 s of simulated settling
so the resting cubes are at rest (and, with ``fast=True``, asleep). Never pass/fail on time.

Usage: ``python -m neurovm.sim.bench [--repeats N]`` (``neurovm bench`` includes these figures).
"""

from __future__ import annotations

import argparse
import json
import time

from neurovm.sim.ik import pose_table
from neurovm.sim.world import World

NUM_BASES = 7
TOWERS = [["b0", "b1"], [], ["b2"], [], ["b3", "b4"], [], []]
EMPTY = [[] for _ in range(NUM_BASES)]
PICK_AND_PLACE = ["to4_3", "to4_1", "tc4_1", "tc4_3", "tc1_3", "tc1_0", "to1_0", "to1_3", "rest"]


def _rate(world: World, towers: list[list[str]], symbols: list[str], poses: dict) -> float:
    world.reset(towers)
    world.settle(480)
    steps = 0
    start = time.perf_counter()
    for symbol in symbols:
        steps += world.move_to(poses[symbol]).steps
    return steps / (time.perf_counter() - start)


def physics_figures(repeats: int = 3, quick: bool = False) -> dict[str, float]:
    """Steps per second of the scenes in the module docstring (best of ``repeats``), and
    ``episode_seconds_5_blocks``: one whole 5-block episode, NVM + physics, 7 bases."""
    if quick:
        repeats = 1
    poses = pose_table(NUM_BASES)
    tour = [symbol for k in range(NUM_BASES) for symbol in (f"to{k}_3", "rest")]
    scenes = {
        "physics_steps_per_s": (True, TOWERS, tour),
        "physics_steps_per_s_default": (False, TOWERS, tour),
        "physics_steps_per_s_no_cubes": (True, EMPTY, tour),
        "pick_and_place_steps_per_s": (True, TOWERS, PICK_AND_PLACE),
        "pick_and_place_steps_per_s_default": (False, TOWERS, PICK_AND_PLACE),
    }
    figures: dict[str, float] = {}
    for name, (fast, towers, symbols) in scenes.items():
        with World(NUM_BASES, fast=fast) as world:
            figures[name] = round(max(_rate(world, towers, symbols, poses) for _ in range(repeats)))
    figures["speedup_fast_over_default"] = round(
        figures["physics_steps_per_s"] / figures["physics_steps_per_s_default"], 2
    )
    figures.update(episode_figures(repeats))
    return figures


def episode_figures(repeats: int = 3) -> dict[str, float]:
    """Wall time of one 5-block NVM episode in PyBullet (network + physics), best of runs."""
    import numpy as np

    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import solve

    rng = np.random.default_rng(5)
    problems = [sample_problem(rng, 5, NUM_BASES) for _ in range(repeats)]
    best, steps = float("inf"), 0
    with World(NUM_BASES) as world:
        solve(problems[0], "nvm", "pybullet", world=world)  # compile + IK cache, not timed
        for p in problems:
            ep, _ = solve(p, "nvm", "pybullet", world=world)
            if ep.seconds < best:
                best, steps = ep.seconds, ep.physics_steps
    return {"episode_seconds_5_blocks": round(best, 3), "episode_physics_steps_5_blocks": steps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure; best is kept")
    args = parser.parse_args()
    print(json.dumps(physics_figures(args.repeats), indent=2))


if __name__ == "__main__":
    main()
