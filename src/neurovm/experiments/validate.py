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

``--world`` (:mod:`neurovm.sim.perturb`): trial ``(blocks, index)``'s world seed is
``world_seed(seed, blocks, index)``, the same for its RVM and NVM episodes. Under a setting
other than the default, trial lines and the summary record it (``world``, ``world_seed``)
and ``--resume`` refuses a file written under another one.
"""

from __future__ import annotations

import json
import numbers
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from neurovm import limits
from neurovm.atomic import (
    append_record,
    folder_lock,
    open_records,
    write_text,
)
from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.errors import NeurovmError, counted, show_path
from neurovm.experiments.plots import FIGURES, write_figures
from neurovm.experiments.run_folders import check_result_folder
from neurovm.experiments.stats import json_finite, mean, rate, standard_error
from neurovm.experiments.validate_records import (  # noqa: F401 (TRIAL_FIELDS, check_trial: tests)
    BASES,
    MIN_BLOCKS,
    TRIAL_FIELDS,
    check_trial,
    read_trials,
)
from neurovm.out_paths import make_out_dir
from neurovm.sim.perturb import DEFAULT_WORLD, WorldSetting, parse_world, world_seed

SIM = "pybullet"
TRIALS_FILE = "trials.jsonl"
SUMMARY_FILE = "summary.json"

# --------------------------------------------------------------------------- problems


def trial_problem(seed: int, blocks: int, index: int, bases: int = BASES):
    """The problem of trial ``(blocks, index)`` under ``seed`` (independent of the run size)."""
    import numpy as np

    from neurovm.blocks.problem import sample_problem

    rng = np.random.default_rng([seed, blocks, index])
    return sample_problem(rng, blocks, bases, MAX_HEIGHT)


def check_problems(records: list[dict], seed: int, path: Path) -> None:
    """Every record of a resumed run holds the problem its trial draws under ``seed``; one
    that does not (an edited file, another version's draw) is refused, not summarized."""
    for r in records:
        b, i = int(r["blocks"]), int(r["index"])
        if r.get("problem") != trial_problem(seed, b, i).to_json():
            raise NeurovmError(f"{path}: trial ({b} blocks, #{i}) holds another problem than "
                               f"--seed {seed} draws for it; use another --out")


# --------------------------------------------------------------------------- the worker side


def _sig(x: float, digits: int = 4) -> float:
    return float(f"{x:.{digits}g}")


def run_trial(seed: int, blocks: int, index: int, problem_json: dict,
              world: str = "default") -> dict:
    """One trial: both machines on one problem in PyBullet, plus the trace comparison;
    ``world``: the setting's spec (both episodes under the trial's world seed)."""
    from neurovm.blocks.problem import Problem
    from neurovm.episode import ik_table, process_world, restack_nvm, run_machine, solve
    from neurovm.trace import first_divergence

    t0 = time.perf_counter()
    problem = Problem.from_json(problem_json)
    setting = parse_world(world)
    # one per worker process, reset for each episode
    physical = process_world(problem.bases, setting)
    # (validate32 X2) what a process does once, before its first timed episodes: the pose
    # table and the NVM (torch's import with it), both cached; else a worker's first trial
    # timed them as its episodes' (a Ray worker's first NVM episode 2.5 s, not 0.2)
    ik_table(SIM, problem.bases, problem.max_height)
    restack_nvm(problem.bases, problem.max_height, SIM)
    ws = None if setting.is_default else world_seed(seed, blocks, index)
    rvm, _ = solve(problem, "rvm", SIM, world=physical, world_seed=ws)
    nvm, _ = solve(problem, "nvm", SIM, world=physical, world_seed=ws)
    rvm_trace = run_machine(problem, "rvm", SIM, trace=True)
    nvm_trace = run_machine(problem, "nvm", SIM, trace=True)
    div = first_divergence(rvm_trace.trace, nvm_trace.trace)
    rec = {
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
        "rvm_missing_pairs": rvm.missing_pairs,  # goal pairs [below, above] not held (eq. 10)
        "nvm_missing_pairs": nvm.missing_pairs,
        "rvm_outcome": rvm.outcome,
        "nvm_outcome": nvm.outcome,
        "nvm_penalties": [_sig(p) for p in nvm.penalties],  # per motion (eq. 12), for Fig. 9B
        "trial_seconds": time.perf_counter() - t0,
    }
    if not setting.is_default:
        rec["world"], rec["world_seed"] = setting.spec, ws
    return rec


def _distances(blocks: str, g: dict) -> str:
    """'3: NVM 0.10±0.02 RVM 0.00±0.00'; one trial has no standard error to show."""
    if g["completed"] == 1:
        return (f"{blocks} (1 trial, no s.e.): NVM {g['nvm']['symbolic_distance_mean']:.2f}"
                f" RVM {g['rvm']['symbolic_distance_mean']:.2f}")
    return (f"{blocks}: " + " ".join(
        f"{m.upper()} {g[m]['symbolic_distance_mean']:.2f}±{g[m]['symbolic_distance_se']:.2f}"
        for m in ("nvm", "rvm")))


def summarize_group(records: list[dict]) -> dict:
    """Figures of one group of trial records (a block count, or all)."""
    ok = [r for r in records if not r.get("error")]
    out: dict[str, Any] = {"trials": len(records), "completed": len(ok),
                           "errors": len(records) - len(ok),
                           "ticks_equal": sum(1 for r in ok if r["ticks_equal"]),
                           "traces_equal": sum(1 for r in ok if r["traces_equal"])}
    for m in ("rvm", "nvm"):
        ticks, secs, net, dist, steps = ([r[f"{m}_{k}"] for r in ok] for k in (
            "ticks", "seconds", "network_seconds", "symbolic_distance", "physics_steps"))
        pen = [r[f"{m}_movement_penalty"] for r in ok]
        out[m] = {
            "ticks_mean": mean(ticks),
            "ticks_min": min(ticks) if ticks else None,
            "ticks_max": max(ticks) if ticks else None,
            # clock rates: total ticks / total seconds, with physics (the whole episode) and
            # of the network (or the RVM) alone
            "clock_rate_hz": rate(ticks, secs),
            "network_clock_rate_hz": rate(ticks, net),
            "seconds_mean": mean(secs),
            "network_seconds_mean": mean(net),
            "symbolic_distance_mean": mean(dist),
            # one trial has no standard error (null, not 0)
            "symbolic_distance_se": standard_error(dist) if len(dist) > 1 else None,
            "symbolic_error_fraction": (sum(1 for d in dist if d > 0) / len(dist)) if dist else None,
            "movement_penalty_mean": mean(pen),
            "physics_steps_mean": mean(steps),
        }
    return out


def summarize(records: list[dict], *, blocks: list[int], trials: int, seed: int,
              workers: int | None, wall_seconds: float, trials_run: int,
              world: WorldSetting = DEFAULT_WORLD, backend: str = "local") -> dict:
    """summary.json: per block count and overall, from records in (blocks, index) order."""
    recs = records_in_order(records, blocks, trials)
    out = {
        "seed": seed,
        "bases": BASES,
        "blocks": blocks,
        "trials_per_block_count": trials,
        "workers": workers,  # None: on Ray, one job per cluster CPU
        "backend": backend,
        "wall_seconds": wall_seconds,  # this invocation
        "trials_run": trials_run,  # by this invocation (the rest came from the file)
        "missing": len(blocks) * trials - len(recs),
        # in the file from a run with other --blocks or fewer --trials: not summarized here
        "not_asked": len({(r["blocks"], r["index"]) for r in records}) - len(recs),
        "by_blocks": {str(b): summarize_group([r for r in recs if r["blocks"] == b])
                      for b in blocks},
        "overall": summarize_group(recs),
    }
    if not world.is_default:
        out["world"] = world.spec
    return json_finite(out)  # a sum that overflowed: null, not Infinity


def _where(s: dict) -> str:
    """'2 workers', or on Ray '2 workers on Ray' / 'Ray, one job per cluster CPU'."""
    n, backend = s.get("workers"), s.get("backend", "local")
    if backend == "local":
        return counted(n, "worker")
    return f"{counted(n, 'worker')} on Ray" if n else "Ray, one job per cluster CPU"


def human_summary(s: dict) -> str:
    def _hz(rate: float | None) -> str:  # None: no time measured, or a sum that overflowed
        return "n/a" if rate is None else f"{rate:,.0f}" if rate < 1e12 else f"{rate:.3g}"

    o = s["overall"]
    parts = [
        (f"{counted(o['trials'], 'trial')} ({', '.join(str(b) for b in s['blocks'])} blocks, "
        f"seed {s['seed']}, {_where(s)}, {s['wall_seconds']:.0f} s for "
        f"{counted(s['trials_run'], 'new trial')}): NVM ticks equal RVM ticks in {o['ticks_equal']} of {o['completed']}, "
        f"traces equal in {o['traces_equal']}; {counted(o['errors'], 'trial')} failed to run.")
    ]
    if o["completed"]:
        r, n = o["rvm"], o["nvm"]
        parts.append(
            f" Mean ticks {r['ticks_mean']:.0f} (range {r['ticks_min']}-{r['ticks_max']})."
            f" Clock rates: RVM {_hz(r['network_clock_rate_hz'])} ticks/s alone, "
            f"{_hz(r['clock_rate_hz'])} with physics; NVM {_hz(n['network_clock_rate_hz'])} "
            f"alone, {_hz(n['clock_rate_hz'])} with physics."
        )
        dist = "; ".join(_distances(b, g) for b, g in s["by_blocks"].items() if g["completed"])
        parts.append(f" Symbolic distance by block count (mean ± s.e.) {dist}.")
    if s.get("world"):
        parts.append(f" World: {s['world']}.")
    if s["missing"]:
        parts.append(f" {counted(s['missing'], 'trial')} missing (run again with --resume).")
    if s.get("not_asked"):
        parts.append(f" The trials file also holds {counted(s['not_asked'], 'trial')} of other"
                     " --blocks or --trials, not counted here.")
    return "".join(parts)


# --------------------------------------------------------------------------- the run


def check_blocks(blocks: list[int]) -> None:
    """Block counts a validation run takes: MIN_BLOCKS..BASES (one block per base at most)."""
    if blocks and min(blocks) >= MIN_BLOCKS:  # (world35 X2: in survey's words)
        from neurovm.blocks.machine import check_blocks_fit

        check_blocks_fit(blocks, BASES)
    if not blocks or min(blocks) < MIN_BLOCKS or max(blocks) > min(BASES, BASES * MAX_HEIGHT):
        shown = ",".join(map(str, blocks[:12])) + ",..." * (len(blocks) > 12) or "none"  # (cli33
        # X8: it was a Python list, [3, 4, 5, 6, 7, 8, 9]; the flag's own form, as survey's)
        raise NeurovmError(f"--blocks: block counts must be within {MIN_BLOCKS}..{BASES} "
                           f"({BASES} bases: a free ground spot per block), got {shown}")


def run_validation(out: Path, blocks: list[int], trials: int = 500, seed: int = 0,
                   workers: int | None = None, resume: bool = False,
                   progress: Callable[[int, int], None] | None = None,
                   backend: str = "local", address: str | None = None,
                   world: WorldSetting = DEFAULT_WORLD,
                   log: Callable[[str], None] | None = None) -> dict:
    """Paper §3.4 in ``out``: every missing trial of ``blocks`` x ``trials``, then the summary
    and Figures 8A-D, 9A-B. ``progress(done, total)`` is called as trials finish. The
    trials run on ``backend`` (:data:`neurovm.parallel.BACKENDS`; ``ray``: the cluster at
    ``address``, None for a local Ray); a trial's record does not depend on where it ran.
    ``world``: the world setting (:mod:`neurovm.sim.perturb`); ``log``: where a resume of a
    folder with no trials says it starts a new run (resume36, as ``train``'s)."""
    from neurovm.parallel import JobFailed, TrackedJobs, default_workers, run_jobs, start_backend
    from neurovm.trace import checked_count

    # (fuzz16 A4/B1: seed=True, 2**64, blocks=[3, 3], trials=1.5 were taken, or failed
    # after the folder was made; here as the command line takes them, before any file)
    if not isinstance(blocks, (list, tuple)) or len(set(blocks)) != len(blocks) or not all(
            isinstance(b, numbers.Integral) and not isinstance(b, bool) for b in blocks):
        raise NeurovmError(f"--blocks: distinct block counts expected, got {blocks!r:.60}")
    blocks = [int(b) for b in blocks]  # (numpy integers as the ints they are: X1)
    check_blocks(blocks)
    # (validate32 X1: numpy integers passed these checks and were used as given: the seed
    # failed the first record's JSON, the trials the summary's, after the work; the checked
    # values, plain ints, are the ones used)
    if (trials := checked_count(trials, "trials", 1)) > limits.MAX_TRIALS:
        raise NeurovmError(f"--trials must be at most {limits.MAX_TRIALS}, got {trials}")
    if (seed := checked_count(seed, "seed")) > limits.MAX_SEED:
        raise NeurovmError(f"--seed must be at most {limits.MAX_SEED}, got {seed}")
    if workers is not None and (workers := checked_count(workers, "workers")) < 1:
        raise NeurovmError(f"--workers must be at least 1, got {workers}")
    if workers is not None and workers > limits.MAX_WORKERS:  # (ray33 X5: 10**6 was taken)
        raise NeurovmError(f"--workers must be at most {limits.MAX_WORKERS}, got {workers}")
    if not isinstance(world, WorldSetting):
        raise TypeError(f"world must be a WorldSetting (neurovm.sim.perturb.parse_world), "
                        f"got {world!r:.40}")
    _check_call(out, resume, progress)
    out = Path(out)
    if workers is None and backend == "local":
        workers = default_workers()
    # on Ray, no --workers means as many jobs in flight as the cluster has CPUs (not this
    # machine's count); the summary records the backend beside the number
    t0 = time.perf_counter()
    start_backend(backend, address)
    files = (SUMMARY_FILE, *(f"figures/{n}.png" for n in FIGURES))  # trials: read_trials
    check_result_folder(out, "validate", files, ("figures",))  # (fuzz26 A15: figures too)
    make_out_dir(out)
    with folder_lock(out):
        path = out / TRIALS_FILE
        if not resume and (path.is_dir() or path.exists() and not path.is_file()):
            # (validate32 X3: a FIFO there was opened to append and waited on for ever; a
            # folder "already held trials"): refused as --resume's read refuses them
            read_trials(path)
        if path.exists() and path.stat().st_size > 0 and not resume:
            raise NeurovmError(f"{path} already holds trials: use --resume to continue, or another --out")
        existing = read_trials(path, repair=True) if resume else []
        if resume and log is not None and not path.exists():  # (after the folder's checks)
            log(f"{show_path(out)}: no run to resume there; starting a new one")
        seeds = {r.get("seed") for r in existing}
        if existing and seeds != {seed}:
            raise NeurovmError(f"{path} was written with --seed {min(seeds, key=str)}, "
                               f"not {seed}: resume with the same seed")
        worlds = {r.get("world", "default") for r in existing}
        if existing and worlds != {world.spec}:
            raise NeurovmError(f"{path} was written with --world {min(worlds)}, not "
                               f"{world.spec}: resume with the same --world")
        check_problems(existing, seed, path)
        # a trial that failed to run (its job kept dying) is run again (fuzz17 B6)
        done = {(int(r["blocks"]), int(r["index"])) for r in existing if r.get("error") is None}
        # lazily: a run of any length holds only the jobs in flight (never all of them)
        todo = ((b, i) for b in blocks for i in range(trials) if (b, i) not in done)
        extra = () if world.is_default else (world.spec,)
        jobs = TrackedJobs(((seed, b, i, trial_problem(seed, b, i).to_json(), *extra)
                            for b, i in todo),
                           total=len(blocks) * trials - _requested(done, blocks, trials))

        latest = {(r["blocks"], r["index"]): r for r in existing}  # (a retried trial: its new line)
        with open_records(path) as f:
            for n, (j, res) in enumerate(run_jobs(run_trial, jobs, workers=workers, backend=backend,
                                                  address=address), 1):
                s, b, i, pj, *_ = jobs.done(j)
                if isinstance(res, JobFailed):
                    rec = {"blocks": b, "index": i, "seed": s, "problem": pj, "error": str(res)}
                    if extra:
                        rec["world"] = world.spec
                else:
                    rec = res
                append_record(f, path, (json.dumps(rec, separators=(",", ":")) + "\n").encode())
                latest[(b, i)] = rec
                if progress is not None:
                    progress(n, len(jobs))

        records = list(latest.values())
        summary = summarize(records, blocks=blocks, trials=trials, seed=seed, workers=workers,
                            wall_seconds=time.perf_counter() - t0, trials_run=len(jobs),
                            world=world, backend=backend)
        write_figures(records_in_order(records, blocks, trials), out / "figures", world.spec)
        summary["wall_seconds"] = time.perf_counter() - t0  # figures included
        write_text(out / SUMMARY_FILE, json.dumps(summary, indent=2, allow_nan=False) + "\n")
        return summary


def _check_call(out: object, resume: object, progress: object) -> None:
    """The other arguments of :func:`run_validation`, checked before any work (validate32
    X1: a progress that is not callable failed after the first trial, resume="no" resumed)."""
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a folder name, got {out!r:.40}")
    if not os.fspath(out):
        raise ValueError("out must be a folder name, got an empty one")
    if not isinstance(resume, bool):
        raise TypeError(f"resume must be True or False, got {resume!r:.40}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress must be a function of (done, total) or None, got "
                        f"{progress!r:.40}")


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
