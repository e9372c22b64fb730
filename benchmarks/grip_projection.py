"""Does the tuned grip's cost come from where the closed fingers sit, or from how hard they squeeze?

The tuned closed-gripper poses (`tc*`, every level, the perch included) of fan-in VPG squeeze
the cube harder (the fingertips 0.4 mm closer on average) and move the fingertips' midpoint
by about 1 mm, mostly towards the fixed finger and vertically. This script splits each
closed pose's tuned change of joint angles dtheta into parts by the fingertip kinematics at
its compiled angles (J_mid: the midpoint's Jacobian, 3 x 6; J_sep: the separation's along the
grip axis, 1 x 6) and keeps one part:

- "tc midpoint fixed": dtheta - pinv(J_mid) J_mid dtheta (the midpoint does not move; the
  squeeze and the fingers' orientation stay tuned);
- "tc midpoint fixed along the grip": the same with the along-axis row of J_mid only;
- "tc squeeze only": pinv(J_sep) J_sep dtheta (only the separation's change, at the least
  joint motion).

The open poses and `rest` stay tuned; every other connection keeps its tuned weights. Each
closed pose's recall is set exactly through the dual codes of the pose codec, so no other
recall changes. Runs the training's held-out problems (noiseless + K noisy episodes, the
held-out check's noise) for W(0), the tuned weights and each variant, on two processes, and
prints per variant the paired differences against W(0) and against the tuned weights (95 % t
interval over problems). A variant that keeps the tuned noisy gain and loses the noiseless
cost would be a constraint worth training with.

    PYTHONPATH=src python benchmarks/grip_projection.py CHECKPOINT PROBLEMS [K [WORKERS]] > out.json
"""

from __future__ import annotations

import importlib.util
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np
import torch

from neurovm.experiments.bench_cli import arg, count, guard
from neurovm.sim.kinematics import fingertip_kinematics

_spec = importlib.util.spec_from_file_location(
    "ik_group_attribution", Path(__file__).with_name("ik_group_attribution.py"))
_groups = importlib.util.module_from_spec(_spec)  # type: ignore[arg-type]
_spec.loader.exec_module(_groups)  # type: ignore[union-attr]

VARIANTS = ("W(0)", "all tuned", "tc midpoint fixed", "tc midpoint fixed along the grip",
            "tc squeeze only")


def _kept(dtheta: np.ndarray, theta0: np.ndarray, variant: str) -> np.ndarray:
    """The part of one closed pose's tuned change that ``variant`` keeps."""
    tips, jac = fingertip_kinematics(theta0[None])
    tips, jac = tips[0], jac[0]
    axis = tips[1] - tips[0]
    axis = axis / np.linalg.norm(axis)
    j_mid = (jac[0:3] + jac[3:6]) / 2
    j_sep = (axis @ (jac[3:6] - jac[0:3]))[None]
    if variant == "tc midpoint fixed":
        return dtheta - np.linalg.pinv(j_mid) @ (j_mid @ dtheta)
    if variant == "tc midpoint fixed along the grip":
        row = (axis @ j_mid)[None]
        return dtheta - np.linalg.pinv(row) @ (row @ dtheta)
    if variant == "tc squeeze only":
        return np.linalg.pinv(j_sep) @ (j_sep @ dtheta)
    raise ValueError(variant)


def variant_ik(w0: np.ndarray, w1: np.ndarray, patterns: np.ndarray, symbols, variant: str):
    """W_ik [6, N] (float64) whose recall of every closed pose is W(0)'s plus the kept part
    of its tuned change, and of every other code the tuned one."""
    if variant == "W(0)":
        return w0
    if variant == "all tuned":
        return w1
    x = np.asarray(patterns, dtype=float)  # [S, N]
    dual = np.linalg.solve(x @ x.T, x)  # [S, N]: dual @ x.T = I, so W += d dual_k moves key k only
    w = w1.copy()
    for k, s in enumerate(symbols):
        if not s.startswith("tc"):
            continue
        theta0, theta1 = w0 @ x[k], w1 @ x[k]
        keep = _kept(theta1 - theta0, theta0, variant)
        w += np.outer(theta0 + keep - theta1, dual[k])
    return w


def _run(args):
    checkpoint, problems, noisy, variant = args
    torch.set_num_threads(1)
    from neurovm.sim.world import World

    ck, _, codec, w0, w1, probs = _groups.setup([None, checkpoint, str(problems), str(noisy)])
    cfg, initial = ck["config"], ck["initial"]
    ik = variant_ik(w0.numpy(), w1.numpy(), codec.patterns, list(codec.symbols), variant)
    weights = {**initial} if variant == "W(0)" else {**initial, **ck["weights"]}
    weights["ik"] = torch.from_numpy(ik).to(initial["ik"].dtype)
    t0 = time.perf_counter()
    p, d = _groups.episodes(World(int(cfg["bases"])), probs, weights, noisy, float(cfg["epsilon"]))
    print(f"{variant}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return variant, p, d


def _diff(p, d, bp, bd, noisy: int) -> dict:
    ci = _groups.ci
    r = {"noiseless_penalty": ci(p[:, 0] - bp[:, 0]), "noiseless_distance": ci(d[:, 0] - bd[:, 0])}
    if noisy:
        r["noisy_distance"] = ci(d[:, 1:].mean(1) - bd[:, 1:].mean(1))
        r["noisy_penalty"] = ci(p[:, 1:].mean(1) - bp[:, 1:].mean(1))
        r["noisy_reward"] = ci(-(d[:, 1:] + p[:, 1:]).mean(1) + (bd[:, 1:] + bp[:, 1:]).mean(1))
    return r


def main() -> None:
    checkpoint = arg(sys.argv, 1, "CHECKPOINT")
    problems = count(arg(sys.argv, 2, "PROBLEMS"), "PROBLEMS")
    noisy = count(arg(sys.argv, 3, "K", "0"), "K", 0)
    workers = count(arg(sys.argv, 4, "WORKERS", "2"), "WORKERS")
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    t0 = time.perf_counter()
    tasks = [(checkpoint, problems, noisy, v) for v in VARIANTS]
    with mp.get_context("spawn").Pool(workers) as pool:
        got = {v: (p, d) for v, p, d in pool.imap_unordered(_run, tasks)}
    bp, bd = got["W(0)"]
    tp, td = got["all tuned"]
    out = {}
    for v in VARIANTS[1:]:
        p, d = got[v]
        out[v] = {"against W(0)": _diff(p, d, bp, bd, noisy),
                  "against all tuned": _diff(p, d, tp, td, noisy),
                  "noiseless_penalty": round(float(p[:, 0].mean()), 4),
                  "noisy_distance": round(float(d[:, 1:].mean()), 4) if noisy else None}
    print(json.dumps({"checkpoint": checkpoint, "problems": problems, "noisy": noisy,
                      "workers": workers, "load_at_start": load,
                      "wall_s": round(time.perf_counter() - t0, 1),
                      "base_noiseless_penalty": round(float(bp[:, 0].mean()), 4),
                      "base_noisy_distance": round(float(bd[:, 1:].mean()), 4) if noisy else None,
                      "variants": out}, indent=1))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
