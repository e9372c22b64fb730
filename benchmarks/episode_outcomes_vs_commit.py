"""Outcomes of the default episode under the source tree on PYTHONPATH, one JSON line per problem.

Run it once with the new tree and once with an older checkout (``git worktree add``), then
diff the two files: the same seeded problems, RVM in PyBullet, so any difference in the
final towers, physics steps or movement penalty comes from the code, not the draw::

    PYTHONPATH=src python benchmarks/episode_outcomes_vs_commit.py 200 > new.jsonl
    PYTHONPATH=/tmp/old/src python benchmarks/episode_outcomes_vs_commit.py 200 > old.jsonl

A second argument runs under that world setting (``hard``, ``servo_bias=0.03``, ...), problem
i with world seed i (``default``: the default world); a third picks the machine (``rvm``, the
default, or ``nvm``)::

    PYTHONPATH=src python benchmarks/episode_outcomes_vs_commit.py 300 default nvm > nvm.jsonl
"""

import json
import sys

import numpy as np

from neurovm.blocks.problem import sample_problem
from neurovm.episode import solve
from neurovm.experiments.bench_cli import UsageError, arg, count, guard


def main() -> None:
    n = count(arg(sys.argv, 1, "N", "200"), "N")
    world = sys.argv[2] if len(sys.argv) > 2 and sys.argv[2] != "default" else None
    machine = arg(sys.argv, 3, "MACHINE", "rvm")
    if machine not in ("rvm", "nvm"):
        raise UsageError(f"MACHINE must be rvm or nvm, not {machine!r}")
    extra = {}
    if world is not None:
        from neurovm.sim.perturb import parse_world

        extra = {"setting": parse_world(world)}
    rng = np.random.default_rng(2026)
    for i in range(n):
        p = sample_problem(rng, 3 + i % 5, 7, 3)
        ep, _ = solve(p, machine, "pybullet", **({**extra, "world_seed": i} if extra else {}))
        print(json.dumps({"i": i, "start": [list(t) for t in p.start], "final": ep.final,
                          "steps": ep.physics_steps, "penalty": ep.movement_penalty,
                          "distance": ep.symbolic_distance}), flush=True)


if __name__ == "__main__":
    guard(main, help_text=__doc__)
