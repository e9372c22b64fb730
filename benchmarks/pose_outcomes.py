"""Do shorter poses or faster physics change outcomes? (issue 11: "the robot must not get worse")

For N random problems (equal numbers of 3..7 blocks, 7 bases) both machines, RVM and NVM,
run the restacking program with the pose table of each setting, and their joint commands are
replayed in PyBullet under that setting. A setting is ``METHOD`` or ``METHOD+OPTION+...``:
METHOD a pose method of :mod:`neurovm.sim.ik` (``exact``: the first build's table, ``short``)
and OPTIONs World settings: names of :data:`WORLD_OPTIONS` (``linf``: the L-infinity motion
norm, ``it20``: 20 solver iterations...) or any World keyword as ``KEY=VALUE``.

Prints JSON, per machine and setting: mean symbolic distance (paper §3.4, from the eq. 10
on-top pairs of the final cube positions, as every episode; not from World.towers(), which
hides errors), mean movement penalty (eq. 12), physics steps and seconds per episode per
block count, steps/s; and per machine the paired comparison of ``--after`` against
``--before``: mean per-problem difference with its 95% CI (t), Wilcoxon signed-rank and sign
test p-values, how many problems end with different on-top pairs / different towers.
Also checks that NVM and RVM give the same joint commands (to float32 rounding).

Usage: ``python benchmarks/pose_outcomes.py --problems 500 --before exact --after short``
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from neurovm.experiments.bench_cli import UsageError, guard, positive

# World keyword arguments by option name (added with each physics lever).
WORLD_OPTIONS: dict[str, dict] = {
    "first": {"motion_norm": "l2", "feedforward": False},  # the first build's motion
    "l2": {"motion_norm": "l2"},
    "linf": {"motion_norm": "linf"},
    "it10": {"solver_iterations": 10},
    "ff": {"feedforward": True},
    "it20": {"solver_iterations": 20},
    "it30": {"solver_iterations": 30},
    "res4": {"solver_residual": 1e-4},
    "sleep": {"sleep_at_reset": True},
}

_WORLDS: dict = {}  # per worker process: setting -> World


def _value(text: str):
    """``20`` -> 20, ``1e-4`` -> 0.0001, ``true`` -> True, anything else stays text."""
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def _parse(setting: str) -> tuple[str, dict]:
    """``METHOD[+OPTION...]`` -> (pose method, World kwargs).

    An OPTION is a name of :data:`WORLD_OPTIONS` or any World keyword as ``KEY=VALUE``
    (e.g. ``exact+motion_norm=linf+solver_iterations=30``).
    """
    method, *options = setting.split("+")
    kwargs: dict = {}
    for option in options:
        if "=" in option:
            key, text = option.split("=", 1)
            kwargs[key] = _value(text)
        elif option in WORLD_OPTIONS:
            kwargs.update(WORLD_OPTIONS[option])
        else:
            raise UsageError(f"unknown option {option!r} (known: {', '.join(WORLD_OPTIONS)}, "
                            "or KEY=VALUE of a World keyword)")
    return method, kwargs


def episode(problem_json: dict, setting: str, machine: str) -> dict:
    """One problem, one machine, one setting: the outcome figures of the module docstring.

    The episode path every caller takes (:mod:`neurovm.episode`): the machine side with the
    setting's pose table, then the rollout in a World with the setting's options.
    """
    from neurovm.blocks.problem import Problem
    from neurovm.episode import machine_commands, rollout
    from neurovm.sim.world import World

    problem = Problem.from_json(problem_json)
    method, kwargs = _parse(setting)
    run = machine_commands([problem], machine, sim="pybullet", pose_method=method)
    commands = run.commands[0]
    if setting not in _WORLDS:
        _WORLDS[setting] = World(problem.bases, **kwargs)
    start = time.perf_counter()
    ro = rollout(_WORLDS[setting], problem, commands.joints)
    seconds = time.perf_counter() - start
    return {
        "distance": ro.symbolic_distance(problem.goal),  # eq. 10 pairs (paper §3.4)
        "pairs": sorted(list(pair) for pair in ro.pairs),
        "towers": ro.final,
        "penalty": float(ro.penalties.sum()),
        "steps": ro.physics_steps,
        "seconds": seconds,
        "ticks": run.ticks[0],
        "joints": commands.joints.tolist(),
    }


# --------------------------------------------------------------------------- statistics


def paired(before: list[float], after: list[float]) -> dict:
    """Mean of after - before, its 95% t interval, Wilcoxon signed-rank and sign-test p.

    The t quantile is :func:`neurovm.experiments.stats.t_quantile_975` (exact to 30 degrees of
    freedom; the series alone gave 9.71 for 1 and 4.17 for 2, not 12.71 and 4.30)."""
    from neurovm.experiments.stats import t_quantile_975

    d = np.asarray(after, dtype=float) - np.asarray(before, dtype=float)
    n = d.size
    mean = float(d.mean())
    half = t_quantile_975(n - 1) * float(d.std(ddof=1)) / math.sqrt(n) if n > 1 else math.inf
    return {
        "mean_difference": mean,
        "ci95": [mean - half, mean + half],
        "wilcoxon_p": wilcoxon_p(d),
        "sign_test_p": sign_test_p(d),
        "better": int(np.sum(d < 0)),
        "worse": int(np.sum(d > 0)),
        "same": int(np.sum(d == 0)),
    }


#: Up to this many nonzero differences the signed-rank p is exact (all 2^n sign patterns), above
#: it the normal approximation: with 2 differences that gave 0.35 where the exact p is 0.5.
EXACT_WILCOXON_MAX = 16


def wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p (zeros dropped, ties mid-ranked; exact for up to
    ``EXACT_WILCOXON_MAX`` nonzero differences, else the normal approximation)."""
    d = np.asarray(d, dtype=float)
    d = d[d != 0]
    n = d.size
    if n == 0:
        return 1.0
    magnitude = np.abs(d)
    order = np.argsort(magnitude, kind="stable")
    ranks = np.empty(n)
    ranks[order] = np.arange(1, n + 1)
    for value in np.unique(magnitude):  # mid-ranks for ties
        tied = magnitude == value
        ranks[tied] = ranks[tied].mean()
    w_plus = float(ranks[d > 0].sum())
    mean = n * (n + 1) / 4
    if n <= EXACT_WILCOXON_MAX:  # every sign pattern is equally likely under H0
        signs = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
        spread = np.abs(signs @ ranks - mean)
        return float(np.mean(spread >= abs(w_plus - mean) - 1e-9))
    _, counts = np.unique(magnitude, return_counts=True)
    var = n * (n + 1) * (2 * n + 1) / 24 - float(np.sum(counts**3 - counts)) / 48
    if var <= 0:
        return 1.0
    z = (abs(w_plus - mean) - 0.5) / math.sqrt(var)
    return float(min(1.0, math.erfc(max(z, 0.0) / math.sqrt(2))))


def sign_test_p(d: np.ndarray) -> float:
    """Two-sided exact sign test (zeros dropped)."""
    wins, losses = int(np.sum(d > 0)), int(np.sum(d < 0))
    n = wins + losses
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(wins, losses) + 1)) / 2**n
    return min(1.0, 2 * tail)


# --------------------------------------------------------------------------- main


def summary(results: list[dict], blocks: list[int]) -> dict:
    by_blocks = {}
    for n in sorted(set(blocks)):
        rs = [r for r, b in zip(results, blocks) if b == n]
        by_blocks[str(n)] = {
            "problems": len(rs),
            "mean_distance": float(np.mean([r["distance"] for r in rs])),
            "mean_steps": float(np.mean([r["steps"] for r in rs])),
            "mean_seconds": float(np.mean([r["seconds"] for r in rs])),
            "mean_ticks": float(np.mean([r["ticks"] for r in rs])),
        }
    d = [r["distance"] for r in results]
    return {
        "mean_symbolic_distance": float(np.mean(d)),
        "stderr": float(np.std(d, ddof=1) / math.sqrt(len(d))) if len(d) > 1 else None,
        "any_error": int(sum(x > 0 for x in d)),
        "mean_movement_penalty": float(np.mean([r["penalty"] for r in results])),
        "steps_per_s": sum(r["steps"] for r in results) / sum(r["seconds"] for r in results),
        "by_blocks": by_blocks,
    }


def main() -> None:
    from neurovm.blocks.problem import sample_problem
    from neurovm.parallel import JobFailed, run_jobs

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", type=positive, default=500)
    ap.add_argument("--workers", type=positive, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--before", default="exact")
    ap.add_argument("--after", default="short", help="one setting, or several, comma-separated")
    ap.add_argument("--machines", default="rvm,nvm")
    args = ap.parse_args()
    afters = args.after.split(",")
    settings = [args.before, *afters]
    machines = args.machines.split(",")
    if not machines or any(m not in ("rvm", "nvm") for m in machines):
        raise UsageError(f"--machines {args.machines!r}: rvm, nvm or both (comma-separated)")
    from neurovm.sim.ik import pose_table

    for setting in settings:
        pose_table(7, _parse(setting)[0])  # solved (and cached on disk) before the workers start
    rng = np.random.default_rng(args.seed)
    blocks = [3 + i % 5 for i in range(args.problems)]
    problems = [sample_problem(rng, n, 7).to_json() for n in blocks]
    # Interleaved: both settings of a problem run next to each other, so machine load
    # affects their timings alike.
    jobs = [(p, s, m) for p in problems for m in machines for s in settings]
    out: dict[tuple, dict] = {}
    wall = time.perf_counter()
    for i, r in run_jobs(episode, jobs, workers=args.workers):
        if isinstance(r, JobFailed):
            raise SystemExit(str(r))
        _, s, m = jobs[i]
        out[(i // (len(machines) * len(settings)), s, m)] = r
    report: dict = {
        "problems": args.problems,
        "seed": args.seed,
        "before": args.before,
        "after": afters,
        "wall_seconds": round(time.perf_counter() - wall, 1),
    }
    for m in machines:
        per = {s: [out[(j, s, m)] for j in range(len(problems))] for s in settings}
        report[m] = {s: summary(per[s], blocks) for s in settings}
        report[m]["per_problem"] = {
            s: {k: [r[k] for r in per[s]] for k in ("distance", "penalty", "steps", "pairs")}
            for s in settings
        }
        b = per[args.before]
        for after in afters:
            a = per[after]
            report[m][f"vs_before_{after}"] = {
                "paired_distance": paired([r["distance"] for r in b], [r["distance"] for r in a]),
                "paired_penalty": paired([r["penalty"] for r in b], [r["penalty"] for r in a]),
                "different_on_top_pairs": sum(x["pairs"] != y["pairs"] for x, y in zip(b, a)),
                "different_towers": sum(x["towers"] != y["towers"] for x, y in zip(b, a)),
                "worse_problems": [
                    j for j, (x, y) in enumerate(zip(b, a)) if y["distance"] > x["distance"]
                ],
                "better_problems": [
                    j for j, (x, y) in enumerate(zip(b, a)) if y["distance"] < x["distance"]
                ],
            }
    if set(machines) >= {"rvm", "nvm"}:
        for s in settings:
            worst, same_outcome = 0.0, 0
            for j in range(len(problems)):
                r, n = out[(j, s, "rvm")], out[(j, s, "nvm")]
                if len(r["joints"]) != len(n["joints"]):
                    worst = math.inf
                else:
                    diff = np.abs(np.array(r["joints"]) - np.array(n["joints"]))
                    worst = max(worst, float(diff.max()) if diff.size else 0.0)
                same_outcome += r["pairs"] == n["pairs"]
            report[f"nvm_vs_rvm_{s}"] = {
                "max_joint_difference": worst,
                "same_on_top_pairs": same_outcome,
            }
    from neurovm.experiments.stats import json_finite

    # strict JSON: one problem has no standard error and an unbounded interval (null here)
    print(json.dumps(json_finite(report), indent=2, allow_nan=False))


if __name__ == "__main__":
    guard(main)
