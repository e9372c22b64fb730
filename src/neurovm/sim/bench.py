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

Usage: ``python -m neurovm.sim.bench [--repeats N]`` (``neurovm bench`` includes these figures,
and the whole-episode figures of :mod:`neurovm.bench`).
"""

from __future__ import annotations

import argparse
import json
import time

from neurovm.blocks.vocabulary import MAX_HEIGHT, REST, pose_symbol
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
    """Steps per second of the scenes in the module docstring (best of ``repeats``)."""
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        # (bench32 X8: 0 ran every scene's set-up, then max() of nothing: a bare ValueError)
        raise ValueError(f"repeats must be a whole number of at least 1, not {repeats!r}")
    if quick:
        repeats = 1
    poses = pose_table(NUM_BASES)
    tour = [s for k in range(NUM_BASES) for s in (pose_symbol(k, MAX_HEIGHT, False), REST)]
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
    return figures


def _repeats(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, not {value}")
    return value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=_repeats, default=3,
                        help="runs per figure (at least 1); best is kept")
    args = parser.parse_args()
    print(json.dumps(physics_figures(args.repeats), indent=2))


if __name__ == "__main__":
    main()
