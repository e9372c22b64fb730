"""Seconds and steps per training-like episode: the first build's motion vs the default.

16 random 5-block problems on 5 bases (training's default), RVM commands, each replayed once
noiseless and 3 times with eq. 13 noise (epsilon 0.0174), alternately in a World with the
first build's motion (motion_norm="l2", feedforward=False) and one with the defaults, in one
process, so machine load affects both alike. Prints JSON.

Usage: python benchmarks/motion_speed.py
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from neurovm.experiments.bench_cli import guard


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0][:-1] + " (takes no arguments)."
                            ).parse_args()
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, rollout
    from neurovm.sim.world import World

    rng = np.random.default_rng(11)
    problems = [sample_problem(rng, 5, 5) for _ in range(16)]
    commands = [machine_commands([p], "rvm", sim="pybullet").commands[0].joints
                for p in problems]
    worlds = {"first build (l2)": World(5, motion_norm="l2", feedforward=False),
              "default (linf+ff)": World(5)}
    seconds = dict.fromkeys(worlds, 0.0)
    steps = dict.fromkeys(worlds, 0)
    distance: dict[str, list[int]] = {k: [] for k in worlds}
    for p, c in zip(problems, commands):
        for z in [None] + [0.0174 * rng.standard_normal(c.shape) for _ in range(3)]:
            for k, w in worlds.items():
                start = time.perf_counter()
                r = rollout(w, p, c, noise=z)
                seconds[k] += time.perf_counter() - start
                steps[k] += r.physics_steps
                distance[k].append(r.symbolic_distance(p.goal))
    n = len(problems) * 4
    out: dict = {k: {"seconds_per_episode": seconds[k] / n, "steps_per_episode": steps[k] / n,
                     "steps_per_s": steps[k] / seconds[k],
                     "mean_distance": float(np.mean(distance[k]))} for k in worlds}
    with open("/proc/loadavg") as f:
        out["load"] = f.read().split()[:3]
    out["speedup"] = seconds["first build (l2)"] / seconds["default (linf+ff)"]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    guard(main)
