"""How hard the compiled grip squeezes, against the noisy distance and the noiseless penalty.

Issue 13 asks tuning for both: the noisy symbolic distance down by half, and the noiseless
movement penalty no worse. `grip_projection.py` found that the tuned runs' gain and cost both
come from one change, a harder squeeze of the closed poses. This script walks that one
direction from the *compiled* weights W(0), with no training: every closed-gripper pose
(`tc*`, every level, the perch too) is moved by the least joint motion that changes its
fingertips' separation along the grip axis by ``s`` mm (negative: closer, a harder squeeze;
the fingertip Jacobian at the compiled angles, as in grip_projection; this is almost all m6,
so the midpoint moves by s/2 towards the fixed finger), or, for ``cS``, by the least joint
motion that changes the separation by S mm and holds the midpoint, everything else
compiled; ``zD`` moves the open and closed poses at the towers' levels (grasp and placement,
not the perch) up by D mm (down where negative), the separation and the midpoint's x, y held,
``oS`` opens every open pose (``to*``) S mm wider, and terms joined by ``&`` add
(``-0.8&z-1.5``). Each recall is set exactly through the dual codes of the pose codec, so no other
recall changes. It runs the training's held-out problems (noiseless + K noisy episodes, the
held-out check's noise) for W(0) and every ``s``, on two processes, and prints per ``s`` the
paired differences against W(0) (95 % t interval over problems): if no ``s`` cuts the noisy
distance by half, no tuning of the squeeze can; if every ``s`` that helps under noise costs
noiselessly, the two targets pull against each other along it.

    PYTHONPATH=src python benchmarks/squeeze_scan.py CHECKPOINT PROBLEMS K [S,cS,zD,S&zD,... [WORKERS]]

(CHECKPOINT gives only the configuration and W(0): any run of the default configuration.)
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

from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.experiments.bench_cli import UsageError, arg, count, guard
from neurovm.sim.kinematics import fingertip_kinematics

_spec = importlib.util.spec_from_file_location(
    "ik_group_attribution", Path(__file__).with_name("ik_group_attribution.py"))
_groups = importlib.util.module_from_spec(_spec)  # type: ignore[arg-type]
_spec.loader.exec_module(_groups)  # type: ignore[union-attr]

DEFAULT_STEPS = ("-1.6", "-0.8", "-0.4", "+0.4", "c-1.6", "c-0.8", "c-0.4")


def squeeze_change(theta0: np.ndarray, step_mm: float, centred: bool) -> np.ndarray:
    """The joint change [6] of least norm that changes the fingertips' separation along the
    grip axis by ``step_mm`` (at ``theta0``), with their midpoint held too if ``centred``."""
    tips, jac = fingertip_kinematics(theta0[None])
    axis = tips[0, 1] - tips[0, 0]
    axis = axis / np.linalg.norm(axis)
    rows = [axis @ (jac[0, 3:6] - jac[0, 0:3])]  # d separation / d theta
    goal = [step_mm * 1e-3]
    if centred:
        rows += list((jac[0, 0:3] + jac[0, 3:6]) / 2)  # d midpoint / d theta, held at 0
        goal += [0.0, 0.0, 0.0]
    return np.linalg.pinv(np.array(rows)) @ np.array(goal)


def height_change(theta0: np.ndarray, step_mm: float) -> np.ndarray:
    """The joint change [6] of least norm that moves the fingertips' midpoint up by
    ``step_mm`` (down where negative), its x and y and the fingertips' separation held."""
    tips, jac = fingertip_kinematics(theta0[None])
    axis = tips[0, 1] - tips[0, 0]
    axis = axis / np.linalg.norm(axis)
    rows = [axis @ (jac[0, 3:6] - jac[0, 0:3]), *((jac[0, 0:3] + jac[0, 3:6]) / 2)]
    return np.linalg.pinv(np.array(rows)) @ np.array([0.0, 0.0, 0.0, step_mm * 1e-3])


def _changes(step: str, symbol: str, theta0: np.ndarray) -> np.ndarray:
    """The joint change of pose ``symbol`` under ``step``: terms joined by ``&``, each ``S``
    (squeeze the closed poses by S mm), ``cS`` (the same, midpoint held), ``zD`` (move
    the open and closed poses at the towers' levels, not the perch, up by D mm) or ``oS``
    (open every open pose S mm wider)."""
    change = np.zeros(6)
    for term in step.split("&"):
        if term.startswith("o"):
            if symbol.startswith("to"):
                change += squeeze_change(theta0, float(term[1:]), False)
        elif term.startswith("z"):
            if symbol.startswith(("tc", "to")) and int(symbol.split("_")[1]) < MAX_HEIGHT:
                change += height_change(theta0, float(term[1:]))
        elif symbol.startswith("tc"):
            centred = term.startswith("c")
            change += squeeze_change(theta0, float(term[1:] if centred else term), centred)
    return change


def check_step(step: str) -> str:
    """``step`` unchanged if every ``&`` term is ``S``, ``cS``, ``zD`` or ``oS`` with a number
    (bench32 X14: a bad term was a float() traceback in a worker, after W(0)'s episodes)."""
    for term in step.split("&"):
        text = term[1:] if term[:1] in ("c", "z", "o") else term
        try:
            float(text)
        except ValueError:
            raise UsageError(f"step {step!r}: {term!r} is not S, cS, zD or oS (mm)") from None
    return step


def squeezed_ik(w0: np.ndarray, patterns: np.ndarray, symbols, step: str) -> np.ndarray:
    """W_ik [6, N] (float64): W(0) with every pose moved by its change under ``step``
    (:func:`_changes`); every other recall W(0)'s."""
    x = np.asarray(patterns, dtype=float)  # [S, N]
    dual = np.linalg.solve(x @ x.T, x)  # dual @ x.T = I: W += d dual_k moves key k only
    w = w0.copy()
    for k, s in enumerate(symbols):
        change = _changes(step, s, w0 @ x[k])
        if change.any():
            w += np.outer(change, dual[k])
    return w


def _run(args):
    checkpoint, problems, noisy, step = args
    torch.set_num_threads(1)
    from neurovm.sim.world import World

    ck, _, codec, w0, _, probs = _groups.setup([None, checkpoint, str(problems), str(noisy)])
    cfg, initial = ck["config"], ck["initial"]
    weights = dict(initial)
    if step is not None:
        ik = squeezed_ik(w0.numpy(), codec.patterns, list(codec.symbols), step)
        weights["ik"] = torch.from_numpy(ik).to(initial["ik"].dtype)
    t0 = time.perf_counter()
    p, d = _groups.episodes(World(int(cfg["bases"])), probs, weights, noisy, float(cfg["epsilon"]))
    print(f"step {step}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return step, p, d


def main() -> None:
    checkpoint = arg(sys.argv, 1, "CHECKPOINT")
    problems = count(arg(sys.argv, 2, "PROBLEMS"), "PROBLEMS")
    noisy = count(arg(sys.argv, 3, "K"), "K")  # the noisy episodes are what it measures
    steps = tuple(sys.argv[4].split(",")) if len(sys.argv) > 4 else DEFAULT_STEPS
    steps = tuple(check_step(s) for s in steps)
    workers = count(arg(sys.argv, 5, "WORKERS", "2"), "WORKERS")
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    t0 = time.perf_counter()
    tasks = [(checkpoint, problems, noisy, s) for s in (None, *steps)]
    with mp.get_context("spawn").Pool(workers) as pool:
        got = {s: (p, d) for s, p, d in pool.imap_unordered(_run, tasks)}
    bp, bd = got[None]
    ci = _groups.ci
    out = {}
    for s in steps:
        p, d = got[s]
        out[s] = {
            "noisy_distance": round(float(d[:, 1:].mean()), 4),
            # relative to W(0)'s noisy distance; none when that is 0 (was NaN or Infinity)
            "noisy_distance_change": (round(float(d[:, 1:].mean() / bd[:, 1:].mean() - 1), 3)
                                      if bd[:, 1:].mean() > 0 else None),
            "noiseless_penalty": round(float(p[:, 0].mean()), 4),
            "against W(0)": {
                "noiseless_penalty": ci(p[:, 0] - bp[:, 0]),
                "noiseless_distance": ci(d[:, 0] - bd[:, 0]),
                "noisy_distance": ci(d[:, 1:].mean(1) - bd[:, 1:].mean(1)),
                "noisy_penalty": ci(p[:, 1:].mean(1) - bp[:, 1:].mean(1)),
                "noisy_reward": ci(-(d[:, 1:] + p[:, 1:]).mean(1) + (bd[:, 1:] + bp[:, 1:]).mean(1)),
            }}
    print(json.dumps({"checkpoint": checkpoint, "problems": problems, "noisy": noisy,
                      "workers": workers, "load_at_start": load,
                      "wall_s": round(time.perf_counter() - t0, 1),
                      "W(0)": {"noiseless_penalty": round(float(bp[:, 0].mean()), 4),
                               "noiseless_distance": round(float(bd[:, 0].mean()), 4),
                               "noisy_distance": round(float(bd[:, 1:].mean()), 4),
                               "noisy_penalty": round(float(bp[:, 1:].mean()), 4)},
                      "steps": out}, indent=1))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
