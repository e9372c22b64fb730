"""Whose motion does the movement penalty count: the cube in the gripper, or the others?

Eq. 11 sums, over the cubes, speed x distance from the gripper point. A cube carried off
the centre of the jaws moves with the gripper yet still counts its speed times its offset, so
a grasp a few millimetres off-centre costs penalty on every lift, carry and lower without
disturbing anything. This benchmark splits each sample of the penalty into the cube nearest
the gripper point when it lies within HELD_RADIUS (the held cube; its mean offset is reported
too) and all the others, for the compiled weights W(0) and a checkpoint's tuned weights, on
the training's held-out problems (noiseless; ``--noisy K`` adds K noisy episodes each, the
held-out check's noise), and prints the paired differences tuned - compiled.

    PYTHONPATH=src python benchmarks/penalty_split.py CHECKPOINT [--problems 64] [--noisy 0]
        [--out F]

Single process; the split adds up to each episode's movement penalty (checked per episode).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np
import pybullet as pb

from neurovm.episode import machine_commands, rollout
from neurovm.experiments.bench_cli import guard, non_negative, out_path, positive
from neurovm.experiments.checkpoint import load_checkpoint
from neurovm.experiments.evaluate import evaluation_noise, evaluation_problems
from neurovm.experiments.heldout import HELDOUT_SEED
from neurovm.experiments.stats import mean_ci
from neurovm.sim import motion
from neurovm.sim.geometry import CUBE_SIDE
from neurovm.sim.world import FINGERTIP_LINKS, World

HELD_RADIUS = CUBE_SIDE / 2  # m: a cube whose centre is this near the gripper point is held


class Split:
    """Replaces motion.movement_penalty: the same total, also kept apart by cube."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.held = self.others = 0.0
        self.offsets: list[float] = []

    def __call__(self, client: int, robot: int, cube_ids) -> float:
        tips = pb.getLinkStates(robot, FINGERTIP_LINKS, computeForwardKinematics=1,
                                physicsClientId=client)
        a, b = tips[0][4], tips[1][4]
        gripper = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2)
        parts = []
        for body in cube_ids:
            position = pb.getBasePositionAndOrientation(body, physicsClientId=client)[0]
            velocity = pb.getBaseVelocity(body, physicsClientId=client)[0]
            d = math.dist(position, gripper)
            parts.append((d, math.hypot(*velocity) * d))
        total = sum(p for _, p in parts)
        near = min(range(len(parts)), key=lambda i: parts[i][0]) if parts else None
        if near is not None and parts[near][0] <= HELD_RADIUS:
            held = parts[near][1]
            self.offsets.append(parts[near][0])
        else:
            held = 0.0
        self.held += motion.PENALTY_STRIDE * held
        self.others += motion.PENALTY_STRIDE * (total - held)
        return total


def episodes(weights, probs, cfg, noisy: int, split: Split) -> dict:
    run = machine_commands(probs, "nvm", sim="pybullet", weights=weights,
                           dtype=cfg.get("dtype", "float32"), max_ticks=100_000)
    world = World(int(cfg["bases"]))
    out = {"total": [], "held": [], "others": [], "offset_mm": [], "distance": []}
    for p, (prob, cmd) in enumerate(zip(probs, run.commands)):
        noise = [None, *evaluation_noise(HELDOUT_SEED, p, noisy, len(cmd.joints),
                                         float(cfg["epsilon"]))]
        row = {k: [] for k in out}
        for z in noise:
            split.reset()
            r = rollout(world, prob, cmd.joints, noise=z)
            total = float(r.penalties.sum())
            assert abs(total - split.held - split.others) <= 1e-9 * max(1.0, total)
            row["total"].append(total)
            row["held"].append(split.held)
            row["others"].append(split.others)
            row["offset_mm"].append(1e3 * float(np.mean(split.offsets)) if split.offsets else 0.0)
            row["distance"].append(float(r.symbolic_distance(prob.goal)))
        for k, column in out.items():
            column.append(row[k])
    world.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--problems", type=positive, default=64)
    ap.add_argument("--noisy", type=non_negative, default=0)
    ap.add_argument("--out", default=None)
    a = ap.parse_args()
    out_path(a.out)
    ckpt = load_checkpoint(a.checkpoint)
    cfg = ckpt["config"]
    probs = evaluation_problems(a.problems, tuple(cfg["blocks"]), int(cfg["bases"]), HELDOUT_SEED)
    split = Split()
    motion.movement_penalty = split  # drive() looks it up in the module at every sample
    t0 = time.perf_counter()
    res = {name: episodes(w, probs, cfg, a.noisy, split)
           for name, w in (("compiled", ckpt["initial"]), ("tuned", ckpt["weights"]))}
    report = {"checkpoint": a.checkpoint, "problems": a.problems, "noisy": a.noisy,
              "held_radius_m": HELD_RADIUS, "load_at_start": os.getloadavg()}
    for col, label in ((slice(0, 1), "noiseless"), (slice(1, None), "noisy")):
        if label == "noisy" and not a.noisy:
            continue
        part = {}
        for k in ("total", "held", "others", "offset_mm", "distance"):
            c = [float(np.mean(r[col])) for r in res["compiled"][k]]
            t = [float(np.mean(r[col])) for r in res["tuned"][k]]
            part[k] = {"compiled": float(np.mean(c)), "tuned": float(np.mean(t)),
                       "difference": mean_ci([x - y for x, y in zip(t, c)])}
        report[label] = part
    report["seconds"] = time.perf_counter() - t0
    text = json.dumps(report, indent=1)
    print(text)
    if a.out:
        with open(a.out + ".tmp", "w") as f:
            f.write(text + "\n")
        os.replace(a.out + ".tmp", a.out)


if __name__ == "__main__":
    guard(main)
