"""Where a physics step's time goes, and the floor it puts under `neurovm train` (issue 11).

Measures microseconds per physics step (stepSimulation plus our per-step command and the
movement-penalty sampling) in one process:

- the robot alone, holding still and moving (alternating two joint targets);
- the robot moving beside 5 resting cubes it never touches;
- whole training-like episodes (5 blocks, 5 bases, RVM commands, noiseless and eq. 13
  noise), under the default World and three variants that are *not* the default:
  ``sleep_at_reset`` (cubes start asleep), forced sleep (after each motion every cube that is
  still and not touching the robot is put to sleep: an experiment, not a World option), and
  20 solver iterations instead of 50 (rejected in issue 11 for raising the movement penalty);
- two processes at once (the default training uses one physics worker per core).

The variants run interleaved, so load affects them alike; the first round is a warm-up.
From these it prints what a default training run (64 iterations x 16 problems x 16 episodes
+ the 64 x 16 held-out check x 2 weight sets) would spend on physics on two workers if every
step cost as much as the robot alone: a floor no setting of the cubes can go below.

Usage: python benchmarks/physics_step_cost.py [--problems 8]   (prints JSON)
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time

import numpy as np

from neurovm.experiments.bench_cli import guard, positive

TARGETS = ([0.5, -0.3, 0.4, 0.2, 0.3, 0.2], [0.0] * 6)


def _moving_cost(world, seconds: float = 4.0) -> float:
    start, steps, k = time.perf_counter(), 0, 0
    while time.perf_counter() - start < seconds:
        steps += world.move_to(TARGETS[k % 2]).steps
        k += 1
    return (time.perf_counter() - start) / steps * 1e6


def _still_cost(world, steps: int = 4000) -> float:
    import pybullet as pb

    world._prepare_to_step()
    start = time.perf_counter()
    for _ in range(steps):
        pb.stepSimulation(physicsClientId=world.client)
    return (time.perf_counter() - start) / steps * 1e6


def _force_sleep(world) -> None:
    import pybullet as pb

    c = world.client
    for body in world.cube_ids.values():
        v, a = pb.getBaseVelocity(body, physicsClientId=c)
        still = max(map(abs, v)) < 2e-3 and max(map(abs, a)) < 2e-2
        if still and not pb.getContactPoints(body, world.robot, physicsClientId=c):
            pb.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_SLEEP,
                              physicsClientId=c)


def _episodes(problems: int) -> dict:
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, rollout
    from neurovm.sim.world import World

    rng = np.random.default_rng(5)
    probs = [sample_problem(rng, 5, 5) for _ in range(problems)]
    joints = [c.joints for c in machine_commands(probs, "rvm", sim="pybullet").commands]
    noise = [[None] + [0.0174 * rng.standard_normal(j.shape) for _ in range(2)] for j in joints]
    variants = {"default": (World(5), False), "sleep_at_reset": (World(5, sleep_at_reset=True), False),
                "forced_sleep": (World(5, sleep_at_reset=True), True),
                "solver_iterations_20": (World(5, solver_iterations=20), False)}
    cost = {k: [0.0, 0] for k in variants}
    outcome = {k: [] for k in variants}
    for rnd in range(3):
        order = list(variants) if rnd % 2 else list(variants)[::-1]
        for name in order:
            world, force = variants[name]
            original = world.move_to
            if force:
                def move(target, *, on_step=None, _w=world, _m=original):
                    result = _m(target, on_step=on_step)
                    _force_sleep(_w)
                    return result
                world.move_to = move
            start, steps = time.perf_counter(), 0
            for p, j, zs in zip(probs, joints, noise):
                for z in zs:
                    r = rollout(world, p, j, noise=z)
                    steps += r.physics_steps
                    if rnd == 0:
                        outcome[name].append((r.symbolic_distance(p.goal), float(r.penalties.sum())))
            world.move_to = original
            if rnd:  # round 0 warms up
                cost[name][0] += time.perf_counter() - start
                cost[name][1] += steps
    base = np.array(outcome["default"])
    return {name: {"us_per_step": cost[name][0] / cost[name][1] * 1e6,
                   "mean_distance": float(np.mean([o[0] for o in outcome[name]])),
                   "mean_penalty": float(np.mean([o[1] for o in outcome[name]])),
                   "max_abs_penalty_change_vs_default": float(np.max(np.abs(
                       np.array(outcome[name])[:, 1] - base[:, 1])))}
            for name in variants}


def _robot_cost(_: int = 0) -> dict:
    from neurovm.blocks.problem import sample_problem
    from neurovm.sim.world import World

    world = World(5)
    out = {"robot_alone_still": _still_cost(world), "robot_alone_moving": _moving_cost(world)}
    p = sample_problem(np.random.default_rng(1), 5, 5)
    world.reset([list(t) for t in p.start])
    world.settle(600)  # past Bullet's 2 s: the cubes sleep
    out["robot_moving_5_cubes_untouched"] = _moving_cost(world)
    world.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=positive, default=8)
    args = parser.parse_args()
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    alone = _robot_cost()
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        pair = pool.map(_robot_cost, [0, 1])
    episodes = _episodes(args.problems)
    # default training run: 64 x 16 x 16 episodes + held-out 64 x 16 x 2 weight sets
    episodes_per_run = 64 * 16 * 16 + 64 * 16 * 2
    steps_5_blocks = 1845  # mean physics steps of a 5-block episode (neurovm bench, default)
    paper_steps_5_blocks = 1521  # reference-facts §5
    # 4-second samples are noisy (one process can come out slower than each of two): at most 2
    two_worker_scaling = min(2.0, 2 * alone["robot_alone_moving"] / np.mean(
        [p["robot_alone_moving"] for p in pair]))
    floor = {f"steps_{n}": episodes_per_run * n * alone["robot_alone_moving"] * 1e-6
             / two_worker_scaling / 60 for n in (steps_5_blocks, paper_steps_5_blocks)}
    actual = {f"steps_{n}": episodes_per_run * n * episodes["default"]["us_per_step"] * 1e-6
              / two_worker_scaling / 60 for n in (steps_5_blocks, paper_steps_5_blocks)}
    print(json.dumps({
        "load_at_start": load, "us_per_step_one_process": alone,
        "us_per_step_two_processes": pair, "two_worker_scaling": two_worker_scaling,
        "training_like_episodes": episodes,
        "train_physics_minutes_if_every_step_cost_the_robot_alone": floor,
        "train_physics_minutes_at_the_default_episode_cost": actual,
    }, indent=1))


if __name__ == "__main__":
    guard(main)
