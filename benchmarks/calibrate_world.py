"""Calibrate a world setting against the paper: the compiled NVM's (and the RVM's) mean
symbolic distance (eq. 10, noiseless, 7 bases) per block count, next to the paper's.

The problems and world seeds are those of ``neurovm validate --seed S --world W`` (trial
``(blocks, index)``: problem from ``[S, blocks, index]``, world seed
``neurovm.sim.perturb.world_seed(S, blocks, index)``), so a trial here is the trial there.
The machines' joint commands do not depend on the world (the episode is open loop), so they
are computed once per problem, the NVM batched, and kept in ``--cache`` for the next setting;
only the physics is run per setting, in ``--workers`` processes (the same rollouts as
training and evaluation: :func:`neurovm.episode.run_rollouts`).

Every finished chunk appends its trials to ``OUT/trials.jsonl``; running the same command
again skips the trials the file holds (resumable), machine by machine, so ``--machines nvm``
first and ``--machines rvm`` later fill in the same folder. ``OUT/summary.json`` and stdout get::

    {"world": spec, "trials": N, "by_blocks": {"3": {"nvm": {"mean", "se", "error_share",
     "paper", "within_50pct"}, "rvm": {...}}, ...}, "all_nvm_within_50pct": bool}

Usage (the calibration of the ``hard`` preset; README "A world as hard as the paper's")::

    PYTHONPATH=src python benchmarks/calibrate_world.py --world hard --problems 500 \
        --out benchmarks/results/calibrate-hard --workers 2
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from neurovm.atomic import write_text
from neurovm.episode import machine_commands, run_rollouts
from neurovm.experiments.bench_cli import UsageError, count, guard, positive
from neurovm.experiments.stats import mean, standard_error
from neurovm.experiments.validate import trial_problem
from neurovm.sim.perturb import parse_world, world_seed

#: reference-facts §5: the paper's implementation, 120 problems per block count, 7 bases
PAPER = {"nvm": {3: 0.07, 4: 0.20, 5: 0.43, 6: 0.47, 7: 0.72},
         "rvm": {3: 0.04, 4: 0.19, 5: 0.48, 6: 0.55, 7: 0.66}}
PAPER_ERROR_SHARE = {"nvm": {3: 0.05, 4: 0.14, 5: 0.28, 6: 0.35, 7: 0.41},
                     "rvm": {3: 0.03, 4: 0.12, 5: 0.30, 6: 0.37, 7: 0.38}}
MACHINES = ("nvm", "rvm")


def commands(cache: Path, machine: str, seed: int, blocks: int, indices: list[int]) -> dict:
    """Joint commands [T, 6] of trials ``indices``, from the cache or computed (and cached)."""
    path = cache / f"{machine}-seed{seed}-b{blocks}.npz"
    have = dict(np.load(path)) if path.exists() else {}
    todo = [i for i in indices if f"i{i}" not in have]
    for lo in range(0, len(todo), 50):  # NVM batches of 50 problems
        part = todo[lo:lo + 50]
        run = machine_commands([trial_problem(seed, blocks, i) for i in part], machine,
                               sim="pybullet")
        for i, c in zip(part, run.commands):
            have[f"i{i}"] = c.joints
    if todo:
        cache.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, **have)
        os.replace(tmp, path)
    return {i: have[f"i{i}"] for i in indices}


def run_chunk(setting, seed: int, blocks: int, indices: list[int], cache: Path,
              workers: int, machines: tuple[str, ...] = MACHINES) -> list[dict]:
    probs = [trial_problem(seed, blocks, i) for i in indices]
    seeds = [[world_seed(seed, blocks, i)] for i in indices]
    recs = [{"blocks": blocks, "index": i, "seed": seed, "world": setting.spec,
             "world_seed": s[0]} for i, s in zip(indices, seeds)]
    for m in machines:
        joints = commands(cache, m, seed, blocks, indices)
        res = run_rollouts(probs, [joints[i] for i in indices],
                           [np.zeros((0, len(joints[i]), 6)) for i in indices],
                           workers=workers, setting=setting, world_seeds=seeds)
        for rec, r in zip(recs, res):
            rec[f"{m}_distance"] = int(r.distance[0])
            rec[f"{m}_penalty"] = float(r.penalties[0].sum())
            rec[f"{m}_steps"] = int(r.steps[0])
    return recs


def summarize(records: list[dict], spec: str, blocks: list[int], n: int) -> dict:
    by = {}
    for b in blocks:
        rs = [r for r in records if r["blocks"] == b and r["index"] < n]
        g: dict = {"trials": len(rs)}
        for m in MACHINES:
            d = [r[f"{m}_distance"] for r in rs if f"{m}_distance" in r]
            mu, paper = mean(d), PAPER[m].get(b)
            g[m] = {"n": len(d), "mean": mu, "se": standard_error(d),
                    "error_share": (sum(x > 0 for x in d) / len(d)) if d else None,
                    "paper": paper, "paper_error_share": PAPER_ERROR_SHARE[m].get(b),
                    "within_50pct": (None if mu is None or paper is None
                                     else 0.5 * paper <= mu <= 1.5 * paper)}
        by[str(b)] = g
    return {"world": spec, "problems_per_block_count": n, "bases": 7,
            "trials": sum(g["trials"] for g in by.values()), "by_blocks": by,
            "all_nvm_within_50pct": all(g["nvm"]["within_50pct"] for g in by.values()),
            "load_average": os.getloadavg()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="hard", help="a --world setting (default: hard)")
    ap.add_argument("--problems", type=positive, default=500, help="trials per block count")
    ap.add_argument("--blocks", default="3-7", help="block counts, e.g. 3-7 or 5")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=positive, default=2)
    ap.add_argument("--chunk", type=positive, default=50, help="trials per saved chunk")
    ap.add_argument("--machines", default="nvm,rvm", help="nvm,rvm (default) or one of them")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--cache", type=Path, default=None,
                    help="folder of cached joint commands (default OUT/commands)")
    a = ap.parse_args(argv)
    setting = parse_world(a.world)
    lo, _, hi = a.blocks.partition("-")
    first, last = count(lo, "--blocks", 0), count(hi or lo, "--blocks", 0)
    if last < first:  # (bench32 X12: 7-3 ran no trial and said all_nvm_within_50pct: true)
        raise UsageError(f"--blocks {a.blocks!r}: the range is empty (write LOW-HIGH)")
    blocks = list(range(first, last + 1))
    machines = tuple(a.machines.split(","))
    if not machines or any(m not in MACHINES for m in machines):  # before --out is made
        raise UsageError(f"--machines: choose among {', '.join(MACHINES)}")
    a.out.mkdir(parents=True, exist_ok=True)
    a.cache = a.cache or a.out / "commands"
    path = a.out / "trials.jsonl"
    if path.exists():  # drop a line torn by an interrupted run
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):
            path.write_bytes(data[:data.rfind(b"\n") + 1])
    records = []
    for line in (path.read_text().splitlines() if path.exists() else []):
        try:
            records.append(json.loads(line))
        except ValueError:  # a line torn by an interrupted run: its chunk is run again
            continue
    if any(r["world"] != setting.spec or r["seed"] != a.seed for r in records):
        raise UsageError(f"{path} holds trials of another --world or --seed: use another --out")
    merged: dict = {}  # (blocks, index) -> the trial, its lines merged (one per machine run)
    for r in records:
        merged.setdefault((r["blocks"], r["index"]), {}).update(r)
    t0 = time.perf_counter()
    with open(path, "a") as f:
        for b in blocks:
            for m in machines:  # one machine at a time: --machines nvm first, rvm later
                todo = [i for i in range(a.problems)
                        if f"{m}_distance" not in merged.get((b, i), {})]
                for lo_i in range(0, len(todo), a.chunk):
                    recs = run_chunk(setting, a.seed, b, todo[lo_i:lo_i + a.chunk], a.cache,
                                     a.workers, (m,))
                    f.writelines(json.dumps(r) + "\n" for r in recs)
                    f.flush()
                    for r in recs:
                        merged.setdefault((b, r["index"]), {}).update(r)
                    print(f"{b} blocks, {m}: {lo_i + len(recs)}/{len(todo)} new trials, "
                          f"{time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    records = list(merged.values())
    summary = summarize(records, setting.spec, blocks, a.problems)
    summary["wall_seconds_this_run"] = time.perf_counter() - t0
    write_text(a.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(guard(main))
