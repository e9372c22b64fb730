"""What more training iterations changed: two finished runs' held-out checks, paired.

Every run's held-out check uses the same problems and the same noise (common random numbers),
so the tuned weights of a run after K iterations and of its continuation to K' (``neurovm
train --resume --iterations K'`` on a copy of the folder) can be compared problem by problem,
without running an episode: later − earlier per problem, 95 % CI, for each held-out figure,
beside each one's tuned − compiled. Checks that the two compiled sides are identical.

    PYTHONPATH=src python benchmarks/longer_training.py EARLIER_DIR LATER_DIR [--out F]

Each DIR is a configuration folder (``repeat-<r>/``) or one run; runs are paired by seed.
"""

from __future__ import annotations

import argparse
import json

from neurovm.atomic import write_text
from neurovm.experiments.bench_cli import guard, out_path
from neurovm.experiments.heldout import paired_statistics
from neurovm.experiments.tune_table import run_summaries


def compare(earlier: str, later: str) -> dict:
    """Per seed both runs hold: iterations, each run's tuned − compiled, and later − earlier."""
    a = {s["seed"]: s for s in run_summaries(earlier)}
    b = {s["seed"]: s for s in run_summaries(later)}
    rows = []
    for seed in sorted(set(a) & set(b)):
        ha, hb = a[seed]["heldout"], b[seed]["heldout"]
        if ha["episodes"]["compiled"] != hb["episodes"]["compiled"]:
            raise SystemExit(f"seed {seed}: the two checks' compiled episodes differ "
                             f"(not the same held-out problems or noise)")
        rows.append({"seed": seed, "iterations": [a[seed]["iterations"], b[seed]["iterations"]],
                     "earlier": {k: v["difference"] for k, v in ha["paired"].items()},
                     "later": {k: v["difference"] for k, v in hb["paired"].items()},
                     "later_minus_earlier": {
                         k: v["difference"] for k, v in paired_statistics(
                             ha["episodes"]["tuned"], hb["episodes"]["tuned"]).items()}})
    return {"earlier": earlier, "later": later, "seeds": rows}


def _ci(d: dict) -> str:
    if d["ci_low"] is None:  # a single held-out problem: no interval
        return f"{d['mean']:+.3f}"
    return f"{d['mean']:+.3f} [{d['ci_low']:+.3f}, {d['ci_high']:+.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("earlier")
    ap.add_argument("later")
    ap.add_argument("--out")
    args = ap.parse_args()
    out_path(args.out)
    res = compare(args.earlier, args.later)
    for r in res["seeds"]:
        k0, k1 = r["iterations"]
        print(f"seed {r['seed']}: {k1} − {k0} iterations (later − earlier tuned, 95 % CI)")
        for name, d in r["later_minus_earlier"].items():
            print(f"  {name:>28s}: {_ci(d)}   (vs compiled: {_ci(r['earlier'][name])} → "
                  f"{_ci(r['later'][name])})")
    text = json.dumps(res, indent=1) + "\n"
    if args.out:
        write_text(args.out, text)  # whole or not at all


if __name__ == "__main__":
    guard(main)
