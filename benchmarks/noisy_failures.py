"""What the noisy failures are: the held-out check's noisy episodes, every failure classified.

Issue 13's target is the noisy symbolic distance down by half. `squeeze_scan.py` found that
the grip's squeeze, the one direction the tuned runs moved, stops at about -28 %. This
script says what the rest is made of. For W(0), for W(0) with the closed poses squeezed by
``s`` mm (`squeeze_scan.squeezed_ik`) and, if asked, for a checkpoint's tuned weights, it
runs the training's held-out problems with K noisy episodes each (the held-out check's
noise, the same for every weight set) with every cube's path recorded, and classifies every
missing goal pair by what the cubes did (:mod:`neurovm.experiments.failures`: displaced,
unstable-release, knocked, dropped, other). One failure is one unit of symbolic distance
(eq. 10), so the counts by type split the noisy distance exactly. Also by phase of the
motion in which the failing event happened (approach, descend, close, lift, carry, lower,
release, retreat, rest).

    PYTHONPATH=src python benchmarks/noisy_failures.py CHECKPOINT PROBLEMS K [SETS [WORKERS]]

SETS: comma-separated, from ``W0``, ``tuned`` and squeeze steps such as ``-0.8`` (default
``W0,-0.8``). CHECKPOINT gives the configuration and W(0), and ``tuned`` its weights.
"""

from __future__ import annotations

import importlib.util
import json
import multiprocessing as mp
import sys
import time
from collections import Counter
from pathlib import Path

import torch

from neurovm.experiments.bench_cli import arg, count, guard


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def weights_of(ck: dict, codec, w0: torch.Tensor, name: str) -> dict:
    """The weight set ``name``: W(0), the checkpoint's tuned weights, or W(0) squeezed."""
    initial = ck["initial"]
    if name == "W0":
        return dict(initial)
    if name == "tuned":
        return dict(ck["weights"])
    squeeze = _module("squeeze_scan")
    weights = dict(initial)
    ik = squeeze.squeezed_ik(w0.numpy(), codec.patterns, list(codec.symbols), name)
    weights["ik"] = torch.from_numpy(ik).to(initial["ik"].dtype)
    return weights


def _run(args):
    """One weight set on problems ``lo .. hi - 1``: per episode its distance, penalty and
    failures (type, phase)."""
    checkpoint, problems, noisy, name, lo, hi = args
    torch.set_num_threads(1)
    from neurovm.episode import machine_commands, rollout
    from neurovm.experiments.evaluate import evaluation_noise
    from neurovm.experiments.failures import failures_of
    from neurovm.experiments.heldout import HELDOUT_SEED
    from neurovm.sim.world import World

    groups = _module("ik_group_attribution")
    ck, _, codec, w0, _, probs = groups.setup([None, checkpoint, str(problems), str(noisy)])
    cfg = ck["config"]
    weights = weights_of(ck, codec, w0, name)
    world = World(int(cfg["bases"]))
    t0 = time.perf_counter()
    cmds = machine_commands(probs[lo:hi], "nvm", sim="pybullet", weights=weights,
                            dtype=str(cfg["dtype"]), max_ticks=100_000).commands
    rows = []
    for p, prob, cm in zip(range(lo, hi), probs[lo:hi], cmds):
        zs = [None, *evaluation_noise(HELDOUT_SEED, p, noisy, len(cm.joints),
                                      float(cfg["epsilon"]))]
        for k, z in enumerate(zs):
            ro = rollout(world, prob, cm.joints, noise=z, cubes=True, trajectory=True)
            fails, _ = failures_of(prob, cm.poses, ro)
            rows.append({"problem": p, "episode": k, "blocks": len(prob.blocks),
                         "distance": int(ro.symbolic_distance(prob.goal)),
                         "penalty": float(ro.penalties.sum()),
                         "failures": [[f.type, f.phase] for f in fails]})
    print(f"{name} {lo}-{hi}: {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    return name, rows


def tally(rows: list[dict]) -> dict:
    """Per-episode means: distance, and the distance by failure type and by phase."""
    n = len(rows)
    types, phases = Counter(), Counter()
    for r in rows:
        for t, ph in r["failures"]:
            types[t] += 1
            phases[ph] += 1
    return {"episodes": n,
            "distance": round(sum(r["distance"] for r in rows) / n, 4),
            "episodes_failed": sum(1 for r in rows if r["distance"]),
            "by_type": {t: round(c / n, 4) for t, c in types.most_common()},
            "by_phase": {t: round(c / n, 4) for t, c in phases.most_common()}}


def main() -> None:
    checkpoint = arg(sys.argv, 1, "CHECKPOINT")
    problems = count(arg(sys.argv, 2, "PROBLEMS"), "PROBLEMS")
    noisy = count(arg(sys.argv, 3, "K"), "K")  # the noisy episodes are what it measures
    sets = sys.argv[4].split(",") if len(sys.argv) > 4 else ["W0", "-0.8"]
    for s in sets:  # W0, tuned, or a squeeze step of squeeze_scan.py
        if s not in ("W0", "tuned"):
            _module("squeeze_scan").check_step(s)
    workers = count(arg(sys.argv, 5, "WORKERS", "2"), "WORKERS")
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    t0 = time.perf_counter()
    half = problems // 2
    tasks = [(checkpoint, problems, noisy, s, lo, hi)
             for s in sets for lo, hi in ((0, half), (half, problems))]
    got: dict[str, list] = {s: [] for s in sets}
    with mp.get_context("spawn").Pool(workers) as pool:
        for name, rows in pool.imap_unordered(_run, tasks):
            got[name] += rows
    out = {}
    for s in sets:
        rows = sorted(got[s], key=lambda r: (r["problem"], r["episode"]))
        noisy_rows = [r for r in rows if r["episode"] > 0]
        out[s] = {"noiseless": tally([r for r in rows if r["episode"] == 0]),
                  "noisy": tally(noisy_rows),
                  "noisy_by_blocks": {b: tally([r for r in noisy_rows if r["blocks"] == b])
                                      for b in sorted({r["blocks"] for r in noisy_rows})}}
    print(json.dumps({"checkpoint": checkpoint, "problems": problems, "noisy": noisy,
                      "workers": workers, "load_at_start": load,
                      "wall_s": round(time.perf_counter() - t0, 1), "sets": out}, indent=1))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
