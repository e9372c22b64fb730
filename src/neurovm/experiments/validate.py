"""`neurovm validate`: paper §3.4 / §4.1, RVM vs NVM on random problems in PyBullet.

Every trial is identified by ``(blocks, index)``; its problem is drawn from
``numpy.random.default_rng([seed, blocks, index])``, so it does not depend on how many
trials or workers a run has. One job per trial runs the RVM and then the NVM on the same
problem in the same PyBullet world (rebuilt from scratch for each episode), and a second,
physics-free pair of runs with tracing on compares the decoded NVM trace with the RVM's
(kept apart so that tracing does not slow down the timed episodes).

The parent appends one complete JSON line per finished trial to ``DIR/trials.jsonl``
(write, flush, fsync). ``--resume`` drops a torn last line and runs only the trials the
file lacks; the summary is computed from the file's lines sorted by ``(blocks, index)``,
so it does not depend on completion order.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import click

from neurovm import limits
from neurovm.atomic import write_text
from neurovm.clitypes import OUT_DIR, SEED, SEED_HELP, WORKERS, bounded_int
from neurovm.errors import NeurovmError

BASES = 7
MAX_HEIGHT = 3
MIN_BLOCKS = 2
SIM = "pybullet"
TRIALS_FILE = "trials.jsonl"
SUMMARY_FILE = "summary.json"

# Fields every complete (non-error) trial line holds; tests check them.
TRIAL_FIELDS = (
    "blocks", "index", "seed", "problem", "error",
    "rvm_ticks", "nvm_ticks", "ticks_equal", "traces_equal", "trace_divergence",
    "rvm_seconds", "nvm_seconds", "rvm_network_seconds", "nvm_network_seconds",
    "rvm_physics_steps", "nvm_physics_steps",
    "rvm_symbolic_distance", "nvm_symbolic_distance",
    "rvm_movement_penalty", "nvm_movement_penalty",
    "rvm_final", "nvm_final", "rvm_outcome", "nvm_outcome", "nvm_penalties",
    "trial_seconds",
)

# --------------------------------------------------------------------------- problems


def trial_problem(seed: int, blocks: int, index: int, bases: int = BASES):
    """The problem of trial ``(blocks, index)`` under ``seed`` (independent of the run size)."""
    import numpy as np

    from neurovm.blocks.problem import sample_problem

    rng = np.random.default_rng([seed, blocks, index])
    return sample_problem(rng, blocks, bases, MAX_HEIGHT)


# --------------------------------------------------------------------------- the worker side

_STATE: dict[str, Any] = {}  # per process: the PyBullet world and the compiled NVM


def _worker_state(bases: int) -> dict[str, Any]:
    if _STATE.get("bases") != bases:
        from neurovm.episode import restack_nvm
        from neurovm.sim.world import World

        if "world" in _STATE:
            _STATE["world"].close()
        _STATE.clear()
        _STATE["world"] = World(bases)
        _STATE["nvm"] = restack_nvm(bases, MAX_HEIGHT, SIM)  # compiled once per process
        _STATE["bases"] = bases
    return _STATE


def _sig(x: float, digits: int = 4) -> float:
    return float(f"{x:.{digits}g}")


def run_trial(seed: int, blocks: int, index: int, problem_json: dict) -> dict:
    """One trial: both machines on one problem in PyBullet, plus the trace comparison."""
    import torch

    from neurovm.blocks.problem import Problem
    from neurovm.episode import run_machine, solve
    from neurovm.trace import first_divergence

    t0 = time.perf_counter()
    problem = Problem.from_json(problem_json)
    state = _worker_state(problem.bases)
    world = state["world"]
    with torch.no_grad():
        rvm, _ = solve(problem, "rvm", SIM, world=world)
        nvm, _ = solve(problem, "nvm", SIM, world=world)
        rvm_trace = run_machine(problem, "rvm", SIM, trace=True)
        nvm_trace = run_machine(problem, "nvm", SIM, trace=True)
    div = first_divergence(rvm_trace.trace, nvm_trace.trace)
    return {
        "blocks": blocks,
        "index": index,
        "seed": seed,
        "problem": problem_json,
        "error": None,
        "rvm_ticks": rvm.ticks,
        "nvm_ticks": nvm.ticks,
        "ticks_equal": rvm.ticks == nvm.ticks,
        "traces_equal": div is None,
        "trace_divergence": div,
        "rvm_seconds": rvm.seconds,
        "nvm_seconds": nvm.seconds,
        "rvm_network_seconds": rvm.network_seconds,
        "nvm_network_seconds": nvm.network_seconds,
        "rvm_physics_steps": rvm.physics_steps,
        "nvm_physics_steps": nvm.physics_steps,
        "rvm_symbolic_distance": rvm.symbolic_distance,
        "nvm_symbolic_distance": nvm.symbolic_distance,
        "rvm_movement_penalty": rvm.movement_penalty,
        "nvm_movement_penalty": nvm.movement_penalty,
        "rvm_final": rvm.final,
        "nvm_final": nvm.final,
        "rvm_outcome": rvm.outcome,
        "nvm_outcome": nvm.outcome,
        "nvm_penalties": [_sig(p) for p in nvm.penalties],  # per motion (eq. 12), for Fig. 9B
        "trial_seconds": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------- the trials file


def read_trials(path: Path, *, repair: bool = False) -> list[dict]:
    """The complete lines of ``trials.jsonl``; ``repair`` truncates a torn last line away."""
    if not path.exists():
        return []
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        if repair:
            with open(path, "r+b") as f:
                f.truncate(end)
                f.flush()
                os.fsync(f.fileno())
        data = data[:end]
    records = []
    for n, line in enumerate(data.decode("utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            key = (int(rec["blocks"]), int(rec["index"]))
        except (ValueError, KeyError, TypeError):
            raise NeurovmError(f"{path}:{n}: not a trial record") from None
        del key
        records.append(rec)
    return records


def _mean(xs: list[float]) -> float | None:
    return sum(xs) / len(xs) if xs else None


def _se(xs: list[float]) -> float | None:
    n = len(xs)
    if n < 2:
        return 0.0 if n == 1 else None
    m = sum(xs) / n
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n)


def _rate(ticks: list[int], seconds: list[float]) -> float | None:
    s = sum(seconds)
    return sum(ticks) / s if s > 0 else None


def summarize_group(records: list[dict]) -> dict:
    """Figures of one group of trial records (a block count, or all)."""
    ok = [r for r in records if not r.get("error")]
    out: dict[str, Any] = {
        "trials": len(records),
        "completed": len(ok),
        "errors": len(records) - len(ok),
        "ticks_equal": sum(1 for r in ok if r["ticks_equal"]),
        "traces_equal": sum(1 for r in ok if r["traces_equal"]),
    }
    for m in ("rvm", "nvm"):
        ticks = [r[f"{m}_ticks"] for r in ok]
        secs = [r[f"{m}_seconds"] for r in ok]
        net = [r[f"{m}_network_seconds"] for r in ok]
        dist = [r[f"{m}_symbolic_distance"] for r in ok]
        pen = [r[f"{m}_movement_penalty"] for r in ok if r[f"{m}_movement_penalty"] is not None]
        steps = [r[f"{m}_physics_steps"] for r in ok]
        out[m] = {
            "ticks_mean": _mean(ticks),
            "ticks_min": min(ticks) if ticks else None,
            "ticks_max": max(ticks) if ticks else None,
            # clock rates: total ticks / total seconds, with physics (the whole episode) and
            # of the network (or the RVM) alone
            "clock_rate_hz": _rate(ticks, secs),
            "network_clock_rate_hz": _rate(ticks, net),
            "seconds_mean": _mean(secs),
            "network_seconds_mean": _mean(net),
            "symbolic_distance_mean": _mean(dist),
            "symbolic_distance_se": _se(dist),
            "symbolic_error_fraction": (sum(1 for d in dist if d > 0) / len(dist)) if dist else None,
            "movement_penalty_mean": _mean(pen),
            "physics_steps_mean": _mean(steps),
        }
    return out


def summarize(records: list[dict], *, blocks: list[int], trials: int, seed: int,
              workers: int, wall_seconds: float, trials_run: int) -> dict:
    """summary.json: per block count and overall, from records in (blocks, index) order."""
    recs = records_in_order(records, blocks, trials)
    return {
        "seed": seed,
        "bases": BASES,
        "blocks": blocks,
        "trials_per_block_count": trials,
        "workers": workers,
        "wall_seconds": wall_seconds,  # this invocation
        "trials_run": trials_run,  # by this invocation (the rest came from the file)
        "missing": len(blocks) * trials - len(recs),
        "by_blocks": {str(b): summarize_group([r for r in recs if r["blocks"] == b])
                      for b in blocks},
        "overall": summarize_group(recs),
    }


def human_summary(s: dict) -> str:
    o = s["overall"]
    parts = [
        f"{o['trials']} trials ({', '.join(str(b) for b in s['blocks'])} blocks, seed "
        f"{s['seed']}, {s['workers']} workers, {s['wall_seconds']:.0f} s for {s['trials_run']} "
        f"new trials): NVM ticks equal RVM ticks in {o['ticks_equal']} of {o['completed']}, "
        f"traces equal in {o['traces_equal']}; {o['errors']} errors."
    ]
    if o["completed"]:
        r, n = o["rvm"], o["nvm"]
        parts.append(
            f" Mean ticks {r['ticks_mean']:.0f} (range {r['ticks_min']}-{r['ticks_max']})."
            f" Clock rates: RVM {r['network_clock_rate_hz']:,.0f} ticks/s alone, "
            f"{r['clock_rate_hz']:,.0f} with physics; NVM {n['network_clock_rate_hz']:,.0f} "
            f"alone, {n['clock_rate_hz']:,.0f} with physics."
        )
        dist = "; ".join(
            f"{b}: NVM {g['nvm']['symbolic_distance_mean']:.2f}±{g['nvm']['symbolic_distance_se']:.2f}"
            f" RVM {g['rvm']['symbolic_distance_mean']:.2f}±{g['rvm']['symbolic_distance_se']:.2f}"
            for b, g in s["by_blocks"].items() if g["completed"]
        )
        parts.append(f" Symbolic distance by block count (mean ± s.e.) {dist}.")
    if s["missing"]:
        parts.append(f" {s['missing']} trials missing (run again with --resume).")
    return "".join(parts)


# --------------------------------------------------------------------------- the run


def run_validation(out: Path, blocks: list[int], trials: int, seed: int, workers: int,
                   resume: bool, progress: bool = True) -> dict:
    from neurovm.parallel import JobFailed, TrackedJobs, run_jobs

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    path = out / TRIALS_FILE
    if path.exists() and path.stat().st_size > 0 and not resume:
        raise NeurovmError(f"{path} already holds trials: use --resume to continue, or another --out")
    existing = read_trials(path, repair=True) if resume else []
    seeds = {r.get("seed") for r in existing}
    if existing and seeds != {seed}:
        raise NeurovmError(f"{path} was written with --seed {sorted(seeds, key=str)[0]}, "
                           f"not {seed}: resume with the same seed")
    done = {(int(r["blocks"]), int(r["index"])) for r in existing}
    # lazily: a run of any length holds only the jobs in flight (never all of them)
    todo = ((b, i) for b in blocks for i in range(trials) if (b, i) not in done)
    jobs = TrackedJobs(((seed, b, i, trial_problem(seed, b, i).to_json()) for b, i in todo),
                       total=len(blocks) * trials - _requested(done, blocks, trials))

    records = list(existing)
    bar = None
    if progress and jobs:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), file=sys.stderr, unit="trial", desc="validate",
                   dynamic_ncols=True)
    with open(path, "ab") as f:
        for j, res in run_jobs(run_trial, jobs, workers=workers):
            s, b, i, pj = jobs.done(j)
            if isinstance(res, JobFailed):
                rec = {"blocks": b, "index": i, "seed": s, "problem": pj, "error": str(res)}
            else:
                rec = res
            f.write((json.dumps(rec, separators=(",", ":")) + "\n").encode("utf-8"))
            f.flush()
            os.fsync(f.fileno())
            records.append(rec)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()

    summary = summarize(records, blocks=blocks, trials=trials, seed=seed, workers=workers,
                        wall_seconds=time.perf_counter() - t0, trials_run=len(jobs))
    from neurovm.experiments.plots import write_figures

    write_figures(records_in_order(records, blocks, trials), out / "figures")
    summary["wall_seconds"] = time.perf_counter() - t0  # figures included
    write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2) + "\n")
    return summary


def records_in_order(records: list[dict], blocks: list[int], trials: int) -> list[dict]:
    """The records of the requested trials, one per (blocks, index), in that order."""
    wanted = set(blocks)
    chosen: dict[tuple[int, int], dict] = {}
    for r in records:
        key = (int(r["blocks"]), int(r["index"]))
        if key[0] in wanted and 0 <= key[1] < trials:
            chosen.setdefault(key, r)
    return [chosen[k] for k in sorted(chosen)]


def _requested(done: set[tuple[int, int]], blocks: list[int], trials: int) -> int:
    """How many of ``done`` are trials of this run (blocks in ``blocks``, index < trials)."""
    wanted = set(blocks)
    return sum(1 for b, i in done if b in wanted and 0 <= i < trials)


@click.command("validate")
@click.option("--blocks", "blocks_text", default="3-7", show_default=True,
              help="Block counts: a range like 3-7, or a list like 3,5.")
@click.option("--trials", type=bounded_int(1, limits.MAX_TRIALS), default=500, show_default=True,
              help="Trials per block count.")
@click.option("--seed", type=SEED, default=0, show_default=True, help=SEED_HELP)
@click.option("--out", "out_dir", required=True, type=OUT_DIR,
              help="Output folder (trials.jsonl, summary.json, figures/).")
@click.option("--workers", type=WORKERS, default=None, help="Worker processes [default: cores].")
@click.option("--resume", is_flag=True, help="Continue the run in --out (adds missing trials).")
@click.option("--json", "as_json", is_flag=True, help="Print summary.json on stdout.")
def validate(blocks_text, trials, seed, out_dir, workers, resume, as_json):
    """Paper §3.4: RVM vs NVM on random problems in PyBullet (ticks, time, symbolic distance)."""
    from neurovm.cli import block_range, emit, say
    from neurovm.parallel import default_workers

    blocks = block_range(blocks_text)
    if max(blocks) > BASES * MAX_HEIGHT or min(blocks) < MIN_BLOCKS or max(blocks) > BASES:
        raise NeurovmError(f"--blocks: block counts must be within {MIN_BLOCKS}..{BASES} "
                           f"({BASES} bases), got {blocks_text!r}")
    if trials < 1:
        raise NeurovmError(f"--trials must be at least 1, got {trials}")
    if workers is None:
        workers = default_workers()
    if workers < 1:
        raise NeurovmError(f"--workers must be at least 1, got {workers}")
    summary = run_validation(Path(out_dir), blocks, trials, seed, workers, resume)
    say(human_summary(summary))
    if as_json:
        emit(summary)


CLI_COMMANDS = [validate]
