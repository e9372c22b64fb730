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

Whole episodes: ``episode_steps_<n>_blocks`` and ``episode_seconds_<n>_blocks`` for n = 3..7
(:func:`episode_figures`), next to the paper's implementation's steps.

Usage: ``python -m neurovm.sim.bench [--repeats N]`` (``neurovm bench`` includes these figures).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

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
    the per-block-count episode figures of :func:`episode_figures`."""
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
    figures.update(episode_figures(1 if quick else 4))
    return figures


EPISODE_BLOCKS = (3, 4, 5, 6, 7)
# The paper's implementation, physics steps per episode (reference-facts §5), for comparison.
REFERENCE_EPISODE_STEPS = {3: 833, 4: 1155, 5: 1521, 6: 1805, 7: 2071}


def episode_figures(problems_per_count: int = 4, seed: int = 5) -> dict[str, float]:
    """Physics steps and wall seconds of whole NVM episodes in PyBullet, 7 bases, by blocks.

    For each block count n in EPISODE_BLOCKS, ``problems_per_count`` random problems are
    solved by ``neurovm.episode.solve(problem, "nvm", "pybullet")`` in one World, and the
    means are reported as ``episode_steps_<n>_blocks`` and ``episode_seconds_<n>_blocks``
    (network + physics; compiling and the IK table are done first, untimed), next to
    ``reference_episode_steps_<n>_blocks``. The problems depend only on ``seed``.
    """
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import solve

    rng = np.random.default_rng(seed)
    problems = {
        n: [sample_problem(rng, n, NUM_BASES) for _ in range(problems_per_count)]
        for n in EPISODE_BLOCKS
    }
    figures: dict[str, float] = {}
    with World(NUM_BASES) as world:
        solve(problems[EPISODE_BLOCKS[0]][0], "nvm", "pybullet", world=world)  # warm-up
        for n, group in problems.items():
            episodes = [solve(p, "nvm", "pybullet", world=world)[0] for p in group]
            figures[f"episode_steps_{n}_blocks"] = round(
                float(np.mean([ep.physics_steps for ep in episodes])), 1
            )
            figures[f"episode_seconds_{n}_blocks"] = round(
                float(np.mean([ep.seconds for ep in episodes])), 3
            )
            figures[f"reference_episode_steps_{n}_blocks"] = REFERENCE_EPISODE_STEPS[n]
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure; best is kept")
    args = parser.parse_args()
    print(json.dumps(physics_figures(args.repeats), indent=2))


if __name__ == "__main__":
    main()
