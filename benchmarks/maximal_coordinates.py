"""Cubes as maximal-coordinate rigid bodies instead of zero-link multibodies (issue 11 lever).

PyBullet's ``createMultiBody(useMaximalCoordinates=1)`` makes a body a btRigidBody, solved by
the plain sequential-impulse solver instead of the multibody one. This runs training-like
episodes (5 blocks on 5 bases, RVM commands, the noiseless episode and 3 with eq. 13 noise)
under both, interleaved (round 0 warms up; rounds alternate the order), and prints JSON: the
microseconds per physics step and the mean symbolic distance and movement penalty of each.
Not adopted: on 6 problems x 4 episodes (idle machine, load 0.06) it was 15 % faster per step
and ended worse (distance 0.21 -> 0.33, penalty 0.72 -> 0.81).

    PYTHONPATH=src python benchmarks/maximal_coordinates.py [PROBLEMS]
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
import pybullet as pb

from neurovm.blocks.problem import sample_problem
from neurovm.episode import machine_commands, rollout
from neurovm.experiments.bench_cli import arg, count, guard
from neurovm.sim import scene
from neurovm.sim.world import World


class _MaximalCoordinates:
    """pybullet, but every createMultiBody makes a maximal-coordinate body."""

    def __getattr__(self, name):
        return getattr(pb, name)

    @staticmethod
    def createMultiBody(**kw):
        return pb.createMultiBody(useMaximalCoordinates=1, **kw)


def main() -> None:
    problems = count(arg(sys.argv, 1, "PROBLEMS", "6"), "PROBLEMS")
    rng = np.random.default_rng(5)
    probs = [sample_problem(rng, 5, 5) for _ in range(problems)]
    joints = [c.joints for c in machine_commands(probs, "rvm", sim="pybullet").commands]
    noise = [[None] + [0.0174 * rng.standard_normal(j.shape) for _ in range(3)] for j in joints]
    cost: dict[str, list[float]] = {"multibody": [], "maximal": []}
    outcome: dict[str, list] = {}
    load = os.getloadavg()
    for rnd in range(3):
        for name in (["multibody", "maximal"] if rnd % 2 else ["maximal", "multibody"]):
            scene.pb = _MaximalCoordinates() if name == "maximal" else pb
            world, start, steps, out = World(5), time.perf_counter(), 0, []
            for p, j, zs in zip(probs, joints, noise):
                for z in zs:
                    r = rollout(world, p, j, noise=z)
                    steps += r.physics_steps
                    out.append((r.symbolic_distance(p.goal), float(r.penalties.sum())))
            seconds = time.perf_counter() - start
            world.close()
            if rnd:
                cost[name].append(seconds / steps * 1e6)
            outcome[name] = out
    scene.pb = pb
    report = {"problems": problems, "episodes_per_problem": 4, "load_at_start": load}
    for name, us in cost.items():
        o = np.array(outcome[name])
        report[name] = {"us_per_step": us, "mean_distance": float(o[:, 0].mean()),
                        "mean_penalty": float(o[:, 1].mean())}
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
