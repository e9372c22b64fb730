"""Does averaging two tuned weight sets of one run keep the gain and shed the noiseless cost?

A cheap test of iterate averaging (Polyak-Ruppert) for issue 13, with no training: for each
seed both configurations hold (e.g. fan-in VPG after 64 iterations and its continuation to
128), the tuned weights of the two checkpoints are averaged, W = (W_a + W_b) / 2, and run on
the training's held-out check (the same 64 problems, the same noise, the same world seeds), so
the average is paired, problem by problem, with the compiled weights and with each end point
(whose episodes the runs' ``summary.json`` already hold). If the tuned weights are a drift
along the gradient plus a random walk from noisy steps, the average keeps the drift and halves
part of the walk's variance; the noiseless penalty, which the walk raises, should then fall.

    PYTHONPATH=src python benchmarks/weight_average.py DIR_A DIR_B [--workers 1] [--out F]
        [--seeds 0,1]

Each DIR is a configuration folder (``repeat-<r>/``); runs are paired by seed. Prints, per seed
and figure, average − compiled, average − A and average − B (95 % CI over problems).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from neurovm.experiments.bench_cli import UsageError, guard, out_path, positive
from neurovm.experiments.checkpoint import load_checkpoint
from neurovm.experiments.evaluate import evaluate_weights, evaluation_problems
from neurovm.experiments.heldout import HELDOUT_SEED, paired_statistics
from neurovm.experiments.tune_table import _run_folders, run_summaries

FIGURES = ("reward", "symbolic_distance", "movement_penalty", "movement_penalty_noiseless",
           "symbolic_distance_noiseless")


def averaged(a: dict, b: dict) -> dict:
    """(W_a + W_b) / 2 over every tuned connection; the compiled W(0) must be the same."""
    for k in a["initial"]:
        if not bool((a["initial"][k] == b["initial"][k]).all()):
            raise SystemExit(f"the two runs start from different compiled weights ({k})")
    return {k: (a["weights"][k] + b["weights"][k]) / 2 for k in a["weights"]}


def _runs(folder: str) -> dict[int, dict]:
    """seed -> the run's summary, with the run's folder under "folder"."""
    return {s["seed"]: {**s, "folder": str(f)}
            for f, s in zip(_run_folders(Path(folder)), run_summaries(folder))}


def _ci(d: dict) -> str:
    return f"{d['mean']:+.3f} [{d['ci_low']:+.3f}, {d['ci_high']:+.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir_a")
    ap.add_argument("dir_b")
    ap.add_argument("--workers", type=positive, default=1)
    ap.add_argument("--seeds", default="")
    ap.add_argument("--out")
    args = ap.parse_args()
    out_path(args.out)
    runs_a, runs_b = _runs(args.dir_a), _runs(args.dir_b)
    seeds = sorted(set(runs_a) & set(runs_b))
    if args.seeds:
        seeds = [s for s in seeds if str(s) in args.seeds.split(",")]
    if not seeds:  # (bench32 X13: --seeds x averaged nothing and exited 0)
        raise UsageError(f"no seed both folders hold matches --seeds {args.seeds!r}")
    out: dict = {"a": args.dir_a, "b": args.dir_b, "seeds": []}
    with open("/proc/loadavg") as f:
        out["load_at_start"] = f.read().split()[:3]
    for seed in seeds:
        t0 = time.perf_counter()
        ha, hb = runs_a[seed]["heldout"], runs_b[seed]["heldout"]
        if ha["episodes"]["compiled"] != hb["episodes"]["compiled"]:
            raise SystemExit(f"seed {seed}: the two checks' compiled episodes differ")
        ca = load_checkpoint(Path(runs_a[seed]["folder"]) / "checkpoint.pt")
        cb = load_checkpoint(Path(runs_b[seed]["folder"]) / "checkpoint.pt")
        cfg = ca["config"]
        probs = evaluation_problems(ha["problems"], tuple(ha["blocks"]), ha["bases"], HELDOUT_SEED)
        res = evaluate_weights(averaged(ca, cb), probs, HELDOUT_SEED, ha["noisy_episodes"],
                               float(cfg["epsilon"]), cfg["dtype"], workers=args.workers)
        mean = res["episodes"]
        row = {"seed": seed, "iterations": [ca["iteration"], cb["iteration"]],
               "seconds": time.perf_counter() - t0}
        for name, ref in (("vs_compiled", ha["episodes"]["compiled"]),
                          ("vs_a", ha["episodes"]["tuned"]), ("vs_b", hb["episodes"]["tuned"])):
            row[name] = {k: v["difference"] for k, v in paired_statistics(ref, mean).items()}
        row["a_vs_compiled"] = {k: v["difference"] for k, v in ha["paired"].items()}
        row["b_vs_compiled"] = {k: v["difference"] for k, v in hb["paired"].items()}
        row["average_episodes"] = mean
        out["seeds"].append(row)
        print(f"seed {seed} ({row['seconds']:.0f} s): average of iterations "
              f"{row['iterations'][0]} and {row['iterations'][1]}", flush=True)
        for k in FIGURES:
            print(f"  {k:>28s}: avg − compiled {_ci(row['vs_compiled'][k])}  (A {_ci(row['a_vs_compiled'][k])},"
                  f" B {_ci(row['b_vs_compiled'][k])});  avg − A {_ci(row['vs_a'][k])}, avg − B "
                  f"{_ci(row['vs_b'][k])}", flush=True)
        if args.out:
            tmp = args.out + ".tmp"
            with open(tmp, "w") as f:
                f.write(json.dumps(out, indent=1) + "\n")
            os.replace(tmp, args.out)


if __name__ == "__main__":
    guard(main)
