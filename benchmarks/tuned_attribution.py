"""Which tuned connection changes the noiseless episodes? (issue 13's diagnosis)

For a training checkpoint, runs the held-out problems of the training's check (64 problems,
HELDOUT_SEED, noiseless) with the compiled weights W(0) and with W(0) where one connection
(or one group) takes its tuned value, and prints per variant the mean movement penalty and
symbolic distance with the paired difference against W(0) (95 % t interval over problems).

    python benchmarks/tuned_attribution.py CHECKPOINT [--problems 64] [--workers 1] [--out F]
        [--noisy K] [--only "compiled,all but ik"] [--scales 0.5,2]

``--noisy K`` also runs K noisy episodes per problem (the held-out check's noise, the same for
every variant) and reports the noisy distance and penalty; ``--only`` picks variants by name
("compiled", "only C", "all but C", "pose connections", "symbolic connections", "all tuned");
``--scales`` adds "all tuned xA": W(0) + A (W - W(0)) for each A (is the change's effect linear
in its size, or does a shorter step trade better?).
"""

from __future__ import annotations

import argparse
import json
import os
import time

from neurovm.atomic import write_text
from neurovm.experiments.bench_cli import (
    UsageError,
    at_least_two,
    guard,
    non_negative,
    out_path,
    positive,
)
from neurovm.experiments.checkpoint import load_checkpoint
from neurovm.experiments.evaluate import evaluate_weights, evaluation_problems
from neurovm.experiments.heldout import HELDOUT_SEED, paired_statistics

POSES = ("tc", "po", "pc", "ik")  # the connections that end in joint angles
SYMBOLIC = ("next", "right_of", "above", "to")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--problems", type=at_least_two, default=64)  # a paired interval
    ap.add_argument("--workers", type=positive, default=1)
    ap.add_argument("--out", default=None)
    ap.add_argument("--noisy", type=non_negative, default=0)
    ap.add_argument("--only", default="")
    ap.add_argument("--scales", default="")
    a = ap.parse_args()
    out_path(a.out)
    ckpt = load_checkpoint(a.checkpoint)
    cfg = ckpt["config"]
    initial, tuned = ckpt["initial"], ckpt["weights"]
    probs = evaluation_problems(a.problems, tuple(cfg["blocks"]), int(cfg["bases"]), HELDOUT_SEED)
    names = list(tuned)
    variants = {"compiled": ((), 1.0)}  # name -> (the connections taking tuned values, A)
    variants.update({f"only {c}": ((c,), 1.0) for c in names})
    variants["pose connections"] = (tuple(c for c in POSES if c in tuned), 1.0)
    variants["symbolic connections"] = (tuple(c for c in SYMBOLIC if c in tuned), 1.0)
    variants.update({f"all but {c}": (tuple(n for n in names if n != c), 1.0) for c in names})
    variants["all tuned"] = (tuple(names), 1.0)
    try:
        scales = [float(x) for x in a.scales.split(",") if x.strip()]
    except ValueError:
        raise UsageError(f"--scales {a.scales!r}: comma-separated numbers") from None
    variants.update({f"all tuned x{x:g}": (tuple(names), x) for x in scales})
    if a.only:
        keep = [v.strip() for v in a.only.split(",")] + [f"all tuned x{x:g}" for x in scales]
        unknown = [k for k in keep if k not in variants]
        if unknown:  # (bench32 X13: it was dropped, and the table ended in a TypeError)
            raise UsageError(f"--only: unknown variant {unknown[0]!r} (choose from "
                             f"{', '.join(variants)})")
        variants = {k: variants[k] for k in ["compiled"] + keep}
    t0 = time.perf_counter()
    episodes = {}
    for name, (which, x) in variants.items():
        w = {c: (initial[c] + x * (tuned[c] - initial[c]) if c in which else initial[c])
             for c in names}
        episodes[name] = evaluate_weights(w, probs, HELDOUT_SEED, a.noisy, float(cfg["epsilon"]),
                                          cfg["dtype"], workers=a.workers)["episodes"]
    kinds = {"": "_noiseless", "noisy ": ""} if a.noisy else {"": "_noiseless"}
    table = {}
    for name, eps in episodes.items():
        stats = paired_statistics(episodes["compiled"], eps)  # the held-out check's statistics
        table[name] = {}
        for kind, suffix in kinds.items():
            pen, dist = stats["movement_penalty" + suffix], stats["symbolic_distance" + suffix]
            dp, dd = pen["difference"], dist["difference"]
            table[name].update({f"{kind}movement_penalty": pen["tuned"],
                                f"{kind}symbolic_distance": dist["tuned"],
                                f"{kind}penalty_difference": dp,
                                f"{kind}distance_difference": dd})
            print(f"{name:22s} {kind or 'noiseless '}penalty {pen['tuned']:.3f} ({dp['mean']:+.3f} "
                  f"[{dp['ci_low']:+.3f}, {dp['ci_high']:+.3f}])  distance {dist['tuned']:.3f} "
                  f"({dd['mean']:+.3f} [{dd['ci_low']:+.3f}, {dd['ci_high']:+.3f}])")
    out = {"checkpoint": a.checkpoint, "problems": a.problems, "noisy_episodes": a.noisy,
           "load_at_start": os.getloadavg(), "seconds": time.perf_counter() - t0,
           "variants": table}
    if a.out:
        write_text(a.out, json.dumps(out, indent=1) + "\n")  # whole or not at all


if __name__ == "__main__":
    guard(main)
