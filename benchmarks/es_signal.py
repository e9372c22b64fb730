"""The signal of an antithetic evolution-strategies gradient with common random numbers,
against the policy gradient's (benchmarks/gradient_signal.py), per pose symbol.

Same batch shape as training: P random 5-block problems on 5 bases at the compiled weights,
each with 1 noiseless + 15 episodes: 7 antithetic pairs (+ one spare). Pair j perturbs the
joint vector of every pose symbol the problem uses by +delta_j[pose] and -delta_j[pose]
(delta ~ N(0, sigma^2 I), independently per pose) and, for the pair's two episodes alike, adds
the same exploration noise z (eq. 13, epsilon): common random numbers, so the noise's effect
cancels in the pair's difference wherever the perturbation does not change what happens.

    G_p[pose] = (1 / J) sum_j (R(+delta_j) - R(-delta_j)) / (2 sigma^2) delta_j[pose]

estimates the gradient of the expected return with respect to that pose's joint vector, the
quantity the policy gradient estimates too (E[R d log phi / dv]); poses the problem does not
use get 0 (known exactly). The U-statistics over problems are those of gradient_signal.py.

Usage: python benchmarks/es_signal.py [--problems 24] [--sigma 0.0174] [--epsilon 0.0174]
       [--world servo_offset=0.04]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from gradient_signal import signal

from neurovm.experiments.bench_cli import at_least_two, guard, positive, positive_float


def main() -> None:
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, run_rollouts

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=at_least_two, default=24)
    parser.add_argument("--pairs", type=positive, default=7)
    parser.add_argument("--sigma", type=positive_float, default=0.0174)
    parser.add_argument("--epsilon", type=positive_float, default=0.0174)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--world", default="default", help="a --world setting (sim.perturb)")
    args = parser.parse_args()
    from neurovm.sim.perturb import parse_world, world_seed

    setting = parse_world(args.world)
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    rng = np.random.default_rng([909, args.seed])
    problems = [sample_problem(rng, 5, 5) for _ in range(args.problems)]
    commands = machine_commands(problems, "rvm", sim="pybullet").commands
    J, sig = args.pairs, args.sigma
    noise, deltas = [], []
    for c in commands:
        T = len(c)
        used = sorted(set(c.poses))
        d = {pose: sig * rng.standard_normal((J, 6)) for pose in used}  # per pair, per pose
        per_motion = np.stack([d[pose] for pose in c.poses], axis=1)  # [J, T, 6]
        z = args.epsilon * rng.standard_normal((J, T, 6))
        rows = np.empty((2 * J, T, 6))
        rows[0::2] = z + per_motion
        rows[1::2] = z - per_motion
        noise.append(rows)
        deltas.append(d)
    start = time.perf_counter()
    seeds = None if setting.is_default else [
        [world_seed(args.seed, 909, p)] * (2 * J + 1) for p in range(len(problems))]
    results = run_rollouts(problems, [c.joints for c in commands], noise, setting=setting,
                           world_seeds=seeds)
    grads, flips = [], 0
    for d, res in zip(deltas, results):
        R = -(res.penalties[1:].sum(1) + res.distance[1:])  # [2J]
        diff = (R[0::2] - R[1::2]) / (2 * sig**2)  # [J]
        flips += int(np.count_nonzero(res.distance[1::2] != res.distance[2::2]))
        grads.append({pose: (diff[:, None] * dp).mean(0) for pose, dp in d.items()})
    s = signal(grads)
    s.pop("mean_gradient")
    out = {"world": setting.spec, "load_at_start": load, "problems": args.problems, "pairs": J, "sigma": sig,
           "epsilon": args.epsilon, "es": s,
           "pairs_whose_two_distances_differ": flips,
           "noiseless_distance": float(np.mean([r.distance[0] for r in results])),
           "seconds": time.perf_counter() - start}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    guard(main)
