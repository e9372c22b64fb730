"""How much signal the policy gradient carries, per credit scheme (issue 13's diagnosis).

One batch of training-like episodes at the compiled weights W(0): P random 5-block problems
on 5 bases, each run with K noisy episodes (eq. 13, epsilon 0.0174), once with independent
noise (the paper) and once with antithetic pairs. For every credit scheme (the paper's
reward-to-go, and ``--penalty-discount`` gamma < 1), the gradient of eq. 18 with respect to
the policy's means v, summed per pose symbol (what the ``ik`` connection maps to joint
angles), is formed per problem in closed form, d/dv log phi = z / eps:

    G_p[pose] = sum_{n, t: pose_t = pose} (R - b)_{n,t} z_{n,t} / eps   (6 numbers per pose)

From the P per-problem gradients, unbiased U-statistics give |g|^2 (the squared mean
gradient: sum over pairs p != q of G_p . G_q) and the per-problem noise E|G_p - g|^2, and so
the fraction of a 16-problem batch gradient's squared norm that is signal:
S / (S + N / 16). The expected split-half cosine of 8 against 8 problems is about
S / (S + N / 8). The cosine between the mean gradients of two schemes says how far a
discount moves the direction (its bias against the paper's scheme). Prints JSON.

The commands are the RVM's (at W(0) the NVM's are the same poses, NVM == RVM).

Usage: python benchmarks/gradient_signal.py [--problems 32] [--episodes 15] [--seed 0]
       [--world servo_offset=0.03]
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict

import numpy as np

from neurovm.experiments.bench_cli import at_least_two, guard, positive, positive_float

DISCOUNTS = (1.0, 0.8, 0.5, 0.2, 0.05)
EPSILON = 0.0174


def per_pose_gradient(poses, noise, adv, epsilon: float = EPSILON) -> dict[str, np.ndarray]:
    """G[pose] = sum over episodes and the motions of that pose of A z / eps."""
    g: dict[str, np.ndarray] = defaultdict(lambda: np.zeros(6))
    contrib = (adv[:, :, None] * noise / epsilon**2).sum(axis=0)  # [T, 6]; z/eps = noise/eps^2
    for t, pose in enumerate(poses):
        g[pose] += contrib[t]
    return g


def signal(grads: list[dict[str, np.ndarray]]) -> dict:
    keys = sorted(set().union(*grads))
    G = np.array([np.concatenate([g.get(k, np.zeros(6)) for k in keys]) for g in grads])
    P = len(G)
    total = G.sum(0)
    sq = (G**2).sum(1)
    S = (total @ total - sq.sum()) / (P * (P - 1))  # |mean gradient|^2, unbiased
    N = sq.mean() - S  # E|G_p|^2 - |g|^2: per-problem noise
    return {"signal_sq": float(S), "noise_sq_per_problem": float(N),
            "signal_fraction_batch_16": float(S / (S + N / 16)) if S > 0 else 0.0,
            "expected_split_half_cosine_8_vs_8": float(S / (S + N / 8)) if S > 0 else 0.0,
            "mean_gradient": G.mean(0)}


def main() -> None:
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, run_rollouts
    from neurovm.experiments import rl
    from neurovm.sim.perturb import parse_world, world_seed

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=at_least_two, default=32)
    parser.add_argument("--episodes", type=positive, default=15, help="noisy episodes per problem")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=positive, default=None)
    parser.add_argument("--epsilon", type=positive_float, default=EPSILON, help="exploration noise (rad)")
    parser.add_argument("--world", default="default", help="a --world setting (sim.perturb)")
    args = parser.parse_args()
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    rng = np.random.default_rng([808, args.seed])
    problems = [sample_problem(rng, 5, 5) for _ in range(args.problems)]
    commands = machine_commands(problems, "rvm", sim="pybullet").commands
    K = args.episodes
    noise_sets = {
        "independent": [rl.sample_noise(rng, K, len(c), args.epsilon) for c in commands],
        "antithetic": [rl.antithetic_noise(rng, K, len(c), args.epsilon) for c in commands],
    }
    setting = parse_world(args.world)
    seeds = None if setting.is_default else [
        [world_seed(args.seed, 808, p)] * (K + 1) for p in range(len(problems))]
    out: dict = {"world": setting.spec, "load_at_start": load, "problems": args.problems, "noisy_episodes": K,
                 "epsilon": args.epsilon, "seed": args.seed, "schemes": {}}
    start = time.perf_counter()
    for kind, noise in noise_sets.items():
        results = run_rollouts(problems, [c.joints for c in commands], noise,
                               workers=args.workers, setting=setting, world_seeds=seeds)
        means = {}
        for gamma in DISCOUNTS:
            for part in ("reward", "distance_only", "penalty_only"):
                if part != "reward" and gamma != 1.0:
                    continue
                grads = []
                for c, z, res in zip(commands, noise, results):
                    pen, dist = res.penalties[1:], res.distance[1:]
                    if part == "distance_only":
                        pen = np.zeros_like(pen)
                    elif part == "penalty_only":
                        dist = np.zeros_like(dist)
                    adv = rl.advantages(pen, dist, gamma)
                    grads.append(per_pose_gradient(c.poses, z, adv, args.epsilon))
                s = signal(grads)
                name = f"{kind}, gamma={gamma:g}" + ("" if part == "reward" else f", {part}")
                means[name] = s.pop("mean_gradient")
                out["schemes"][name] = s
        base = means[f"{kind}, gamma=1"]
        for name, m in means.items():
            cos = float(m @ base / (np.linalg.norm(m) * np.linalg.norm(base) + 1e-300))
            out["schemes"][name]["cosine_of_mean_gradient_with_gamma_1"] = cos
        out[f"{kind}_noiseless_distance"] = float(np.mean([r.distance[0] for r in results]))
        out[f"{kind}_noisy_distance"] = float(np.mean([r.distance[1:].mean() for r in results]))
        out[f"{kind}_noisy_penalty"] = float(np.mean([r.penalties[1:].sum(1).mean()
                                                       for r in results]))
    out["seconds"] = time.perf_counter() - start
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    guard(main)
