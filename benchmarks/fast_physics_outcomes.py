"""Does the fast physics setting change outcomes? (issue: physics speed "without changing outcomes")

For N random problems (3..7 blocks, 7 bases) the RVM's joint commands are replayed twice in
PyBullet: once with ``World(fast=True)`` (robot-base/ground collisions filtered, resting cubes
allowed to sleep, 5 mm contact distance) and once with PyBullet's defaults (``fast=False``).
Prints JSON: per setting the mean symbolic distance with its standard error and the histogram,
how many problems end with the same distance and the same towers, a two-sided paired sign
test on the distances, and the physics steps per second of each.

Usage: ``python benchmarks/fast_physics_outcomes.py --problems 200 --workers 2``
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections import Counter

import numpy as np

from neurovm.experiments.bench_cli import guard, positive

_WORLDS: dict = {}


def replay(problem_json: dict, fast: bool) -> dict:
    from neurovm.blocks.problem import Problem
    from neurovm.episode import machine_commands, rollout
    from neurovm.sim.world import World

    p = Problem.from_json(problem_json)
    key = (p.bases, fast)
    if key not in _WORLDS:
        _WORLDS[key] = World(p.bases, fast=fast)
    commands = machine_commands([p], "rvm", sim="pybullet").commands[0]
    t0 = time.perf_counter()
    ro = rollout(_WORLDS[key], p, commands.joints)
    dt = time.perf_counter() - t0
    return {"distance": ro.symbolic_distance(p.goal), "final": ro.final,
            "penalty": float(ro.penalties.sum()), "steps": ro.physics_steps, "seconds": dt}


def sign_test(a: list[int], b: list[int]) -> float:
    """Two-sided exact sign test p-value for paired samples (ties dropped)."""
    wins = sum(x > y for x, y in zip(a, b))
    losses = sum(x < y for x, y in zip(a, b))
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2**n
    return min(1.0, 2 * tail)


def main() -> None:
    from neurovm.blocks.problem import sample_problem
    from neurovm.parallel import run_jobs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=positive, default=200)
    ap.add_argument("--workers", type=positive, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    problems = [sample_problem(rng, 3 + i % 5, 7).to_json() for i in range(args.problems)]
    jobs = [(p, fast) for p in problems for fast in (True, False)]
    out: dict[int, dict] = {}
    for i, r in run_jobs(replay, jobs, workers=args.workers):
        out[i] = r
    res = {}
    dist = {}
    for fast in (True, False):
        rs = [out[2 * j + (0 if fast else 1)] for j in range(len(problems))]
        d = [r["distance"] for r in rs]
        dist[fast] = d
        name = "fast" if fast else "default"
        res[name] = {
            "mean_symbolic_distance": float(np.mean(d)),
            "stderr": float(np.std(d, ddof=1) / math.sqrt(len(d))) if len(d) > 1 else None,
            "histogram": dict(sorted(Counter(d).items())),
            "mean_movement_penalty": float(np.mean([r["penalty"] for r in rs])),
            "steps_per_s": sum(r["steps"] for r in rs) / sum(r["seconds"] for r in rs),
        }
    same_towers = sum(out[2 * j]["final"] == out[2 * j + 1]["final"] for j in range(len(problems)))
    res["problems"] = len(problems)
    res["same_distance"] = sum(a == b for a, b in zip(dist[True], dist[False]))
    res["same_final_towers"] = same_towers
    res["sign_test_p"] = sign_test(dist[True], dist[False])
    print(json.dumps(res, indent=2, allow_nan=False))  # strict JSON (bench32 X6)


if __name__ == "__main__":
    guard(main)
