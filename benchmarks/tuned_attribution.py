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

import numpy as np

from neurovm.experiments.checkpoint import load_checkpoint
from neurovm.experiments.evaluate import evaluate_weights, evaluation_problems
from neurovm.experiments.heldout import HELDOUT_SEED
from neurovm.experiments.stats import mean_ci

POSES = ("tc", "po", "pc", "ik")  # the connections that end in joint angles
SYMBOLIC = ("next", "right_of", "above", "to")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--problems", type=int, default=64)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default=None)
    ap.add_argument("--noisy", type=int, default=0)
    ap.add_argument("--only", default="")
    ap.add_argument("--scales", default="")
    a = ap.parse_args()
    ckpt = load_checkpoint(a.checkpoint)
    cfg = ckpt["config"]
    initial, tuned = ckpt["initial"], ckpt["weights"]
    probs = evaluation_problems(a.problems, tuple(cfg["blocks"]), int(cfg["bases"]), HELDOUT_SEED)
    names = list(tuned)
    variants = {"compiled": ()}
    variants.update({f"only {c}": (c,) for c in names})
    variants["pose connections"] = tuple(c for c in POSES if c in tuned)
    variants["symbolic connections"] = tuple(c for c in SYMBOLIC if c in tuned)
    variants.update({f"all but {c}": tuple(n for n in names if n != c) for c in names})
    variants["all tuned"] = tuple(names)
    scales = [float(x) for x in a.scales.split(",") if x.strip()]
    variants.update({f"all tuned x{x:g}": tuple(names) for x in scales})
    if a.only:
        keep = [v.strip() for v in a.only.split(",")] + [f"all tuned x{x:g}" for x in scales]
        variants = {k: variants[k] for k in ["compiled"] + keep if k in variants}
    t0 = time.perf_counter()
    res = {}
    for name, which in variants.items():
        x = float(name.split(" x")[1]) if " x" in name else 1.0
        w = {c: (initial[c] + x * (tuned[c] - initial[c]) if c in which else initial[c])
             for c in names}
        r = evaluate_weights(w, probs, HELDOUT_SEED, a.noisy, float(cfg["epsilon"]),
                             cfg["dtype"], workers=a.workers)
        res[name] = {"": (np.array(r["movement_penalty"]), np.array(r["symbolic_distance"]))}
        if a.noisy:
            res[name]["noisy "] = (np.array(r["noisy"]["movement_penalty"]),
                                   np.array(r["noisy"]["symbolic_distance"]))
    table = {}
    for name, kinds in res.items():
        table[name] = {}
        for kind, (p, d) in kinds.items():
            p0, d0 = res["compiled"][kind]
            dp, dd = mean_ci((p - p0).tolist()), mean_ci((d - d0).tolist())
            table[name].update({f"{kind}movement_penalty": float(p.mean()),
                                f"{kind}symbolic_distance": float(d.mean()),
                                f"{kind}penalty_difference": dp,
                                f"{kind}distance_difference": dd})
            print(f"{name:22s} {kind or 'noiseless '}penalty {p.mean():.3f} ({dp['mean']:+.3f} "
                  f"[{dp['ci_low']:+.3f}, {dp['ci_high']:+.3f}])  distance {d.mean():.3f} "
                  f"({dd['mean']:+.3f} [{dd['ci_low']:+.3f}, {dd['ci_high']:+.3f}])")
    out = {"checkpoint": a.checkpoint, "problems": a.problems, "noisy_episodes": a.noisy,
           "load_at_start": os.getloadavg(), "seconds": time.perf_counter() - t0,
           "variants": table}
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
