"""Fine-tuning the compiled NVM by vanilla policy gradient (paper §3.5, §4.2; reference-facts §4).

The whole algorithm is :func:`train_iteration`, top to bottom; :func:`train` repeats it,
writing files after every iteration so a killed run resumes exactly (``resume=True``).
The pieces live beside it: the config (:mod:`.train_config`), the equations
(:mod:`.rl`), the checkpoint (:mod:`.checkpoint`), the files (:mod:`.train_records`), and
the episode path (:mod:`neurovm.episode`) that turns problems and weights into joint
commands and commands into rewards.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from neurovm import limits
from neurovm.atomic import (
    folder_lock,
    write_text,
)
from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.episode import machine_commands, restack_nvm, run_rollouts
from neurovm.errors import NeurovmError, show_path
from neurovm.experiments import heldout, rl, tuning
from neurovm.experiments.checkpoint import (
    TrainState,
    load_checkpoint,
    new_state,
    restore_state,
    save_checkpoint,
)
from neurovm.experiments.ppo import ppo_update
from neurovm.experiments.run_folders import REPEAT, check_result_folder
from neurovm.experiments.stats import json_finite
from neurovm.experiments.train_config import (
    TRAIN_STREAM,
    TrainConfig,
    check_config_file,
    check_run_call,
)
from neurovm.experiments.train_records import (
    CONFIG,
    FIGURE_14,
    METRICS,
    RUN_FIGURES,
    Scalars,
    metric_columns,
    plot_repeats,
    plot_training,
    read_metrics,
    saved_checks,
    write_config,
    write_metrics,
)
from neurovm.experiments.tune_table import markdown_table, summary_error, tune_table
from neurovm.out_paths import make_out_dir
from neurovm.parallel import start_backend
from neurovm.sim.perturb import parse_world, world_seed

__all__ = ["TrainConfig", "metric_columns", "network", "read_metrics", "train",
           "train_iteration", "train_repeats", "training_problems"]

SIM = "pybullet"
CHECKPOINT = "checkpoint.pt"
SUMMARY = "summary.json"
SUMMARY_FORMAT = "neurovm-train-summary-1"
HELDOUT = "heldout"  # DIR/heldout/iteration-<i>.json: the checks every --heldout-every
MAX_TICKS = 20_000  # a restacking run takes < 1,300 ticks; a broken one stops here
Log = Callable[[str], None]


def network(bases: int, dtype: str):
    """The restacking NVM that training tunes (compiled once per process)."""
    return restack_nvm(bases, MAX_HEIGHT, SIM, dtype)


training_problems = heldout.training_problems  # none of them a held-out one (tune33 X1)


def _check_poses(state: TrainState, i: int) -> None:
    """The tuned ``ik`` poses within a turn of 0, as every joint command must be (fuzz16 B3:
    --lr 1 moved them to 13 rad; the checkpoint saved then failed in every later iteration)."""
    from neurovm.sim.motion import MAX_JOINT_TARGET

    if (w := state.params.get("ik")) is None:
        return
    compiled = network(state.cfg.bases, state.cfg.dtype).compiled
    codec = compiled.codecs[compiled.program.connection("ik").src]
    rows = [codec.index[k] for k in compiled.program.memories.get("ik", {})]
    with torch.no_grad():
        top = float((torch.from_numpy(codec.patterns[rows]).to(w.dtype) @ w.T).abs().max())
    if top > MAX_JOINT_TARGET:
        raise NeurovmError(f"iteration {i}: the update moved an ik pose to {top:.3g} rad, past "
                           f"a turn (a step too large: lower --lr {state.cfg.lr:g}); the run "
                           "stops before saving it")


def train_iteration(state: TrainState) -> dict:
    """One VPG iteration; updates ``state`` and returns its metrics row."""
    cfg, i = state.cfg, state.iteration
    K = cfg.episodes - 1  # noisy episodes per problem; episode 0 is noiseless
    t0 = time.perf_counter()

    # 1. P problems, and one batched NVM run over them with autograd: the policy's means
    #    v_jnt [T_p, 6] at every motion, carrying the graph back to Omega (gates detached)
    problems = training_problems(cfg, i)
    run = machine_commands(problems, "nvm", sim=SIM, weights=state.params, grad=True,
                           dtype=cfg.dtype, max_ticks=MAX_TICKS)
    means = [c.means for c in run.commands]
    t_nvm = time.perf_counter()

    # 2. exploration, drawn here in problem order so no number depends on workers or
    #    backend: theta = v + eps z at motion ticks only (eq. 13); --noise antithetic pairs
    #    z with -z
    noise = [tuning.exploration_noise(cfg, state.noise_rng, K, len(c)) for c in run.commands]

    # 3. physics, in parallel: per problem its noiseless episode, then the K noisy ones
    #    (--world: one world seed per problem, drawn from seed and iteration, shared by its
    #    episodes, so its advantages compare noise, not worlds)
    setting = parse_world(cfg.world)
    seeds = None if setting.is_default else [
        [world_seed(cfg.seed, TRAIN_STREAM, i, p)] * cfg.episodes for p in range(len(problems))]
    results = run_rollouts(problems, [c.joints for c in run.commands], noise,
                           workers=cfg.workers, backend=cfg.backend, address=cfg.address,
                           setting=setting, world_seeds=seeds)
    t_phys = time.perf_counter()

    # 4. advantages R - b (eqs. 14, 16, 17) over the noisy episodes only; a problem without
    #    motions has nothing to credit. --penalty-discount < 1 shortens the penalties'
    #    credit; --advantage-norm batch rescales them over the batch.
    adv = [rl.advantages(res.penalties[1:], res.distance[1:], cfg.penalty_discount)
           if len(c) else np.zeros((K, 0))
           for c, res in zip(run.commands, results)]
    if cfg.advantage_norm == "batch":
        adv = rl.normalise_advantages(adv)

    # 5. the update. VPG, eq. 18: each problem adds -(1/(P K)) sum_{n,t} (R - b) log phi(theta
    #    | v, eps^2 I). The 1/(P K) only rescales the gradient, and Adam is nearly invariant to
    #    a constant scale (only its tiny eps term is not), so summing over problems
    #    (reference-facts §4) or averaging gives practically the same steps. PPO: several
    #    Adam steps on the clipped surrogate of the same episodes (experiments/ppo.py).
    scale = 1.0 / (cfg.problems * K)
    before = {c: w.detach().clone() for c, w in state.params.items()}
    hold = state.hold_frozen_keys if state.keep else None  # --freeze-keys
    if cfg.algo == "ppo":
        step = ppo_update(state.optimizer, state.params, run.commands, noise, adv,
                          epsilon=cfg.epsilon, clip=cfg.ppo_clip, epochs=cfg.ppo_epochs,
                          scale=scale, rerun=lambda: machine_commands(
                              problems, "nvm", sim=SIM, weights=state.params, grad=True,
                              dtype=cfg.dtype, max_ticks=MAX_TICKS).commands,
                          after_step=hold)
    else:
        terms = [rl.surrogate_loss(m, z, a, cfg.epsilon, scale) if len(m) else None
                 for m, z, a in zip(means, noise, adv)]
        step = tuning.gradient_step(state.optimizer, state.params, terms, after_step=hold)
    if bad := next((c for c, w in state.params.items() if not torch.isfinite(w).all()), None):
        raise NeurovmError(f"iteration {i}: the update left non-finite weights in {bad!r} (a "
                           "diverged step); the run stops before saving them")
    _check_poses(state, i)
    state.iteration = i + 1
    t_back = time.perf_counter()

    row = {"iteration": i, **episode_metrics(results, [len(c) for c in run.commands]),
           "did_not_halt": sum(o != "halt" for o in run.outcomes)}  # (train31 X3; not a column)
    with torch.no_grad():  # ||W_C(i+1) - W_C(0)||_inf, after this iteration's step
        for c, w in state.params.items():
            row[f"max_change_{c}"] = float((w - state.initial[c]).abs().max())
    row.update(step)  # split-half gradient cosines and norms (PPO: its ratio statistics)
    row.update(tuning.update_sizes(before, state.params))
    row.update(seconds=t_back - t0, nvm_seconds=t_nvm - t0, physics_seconds=t_phys - t_nvm,
               backward_seconds=t_back - t_phys)
    return row


def episode_metrics(results: list, motions: list[int]) -> dict:
    """Means over problems: episode return sum_t r_t = R_0 (eq. 14), distance, penalty."""
    noisy_ret = [-(r.penalties[1:].sum(1) + r.distance[1:]) for r in results]
    plain_ret = [-(r.penalties[0].sum() + r.distance[0]) for r in results]
    return {
        "mean_reward": float(np.mean(np.concatenate(noisy_ret))),
        "mean_symbolic_distance": float(np.mean([r.distance[1:].mean() for r in results])),
        "noiseless_symbolic_distance": float(np.mean([r.distance[0] for r in results])),
        "noiseless_reward": float(np.mean(plain_ret)),
        "mean_movement_penalty": float(np.mean([r.penalties[1:].sum(1).mean() for r in results])),
        "motions": float(np.mean(motions)),
    }


def train(cfg: TrainConfig, out: Path | str, resume: bool = False,
          log: Log | None = None, memo: dict | None = None) -> list[dict]:
    """Train to ``cfg.iterations`` iterations in ``out``; returns all metrics rows. ``memo``:
    the held-out episodes of weight sets checked before (:func:`heldout.heldout_check`)."""
    check_run_call(cfg, out, resume, log, memo)
    out, memo = Path(out), ({} if memo is None else memo)
    ckpt_path = out / CHECKPOINT
    if not resume and _holds_a_run(out):
        raise NeurovmError(f"{out} already holds a training run: pass --resume to continue it "
                           f"or choose another --out")
    nvm = network(cfg.bases, cfg.dtype)
    if resume and _holds_a_run(out):  # the run's config.json, else (check15 K6) its summary's
        check_config_file(out / CONFIG if (out / CONFIG).exists() else out / SUMMARY, cfg)
    if ((m := REPEAT.fullmatch(out.name)) and int(m.group(1)) > 0
            and (first := out.parent / "repeat-0" / CONFIG).is_file()):
        check_config_file(first, cfg, int(m.group(1)))  # (fuzz21 A3: another configuration)
    saved = None  # the checkpoint's own record of its rows' rewards
    if resume and ckpt_path.exists():
        state = restore_state(cfg, nvm, ckpt := load_checkpoint(ckpt_path))
        saved = ckpt.get("rewards")
        if state.iteration > cfg.iterations:  # it would rewrite config.json to fewer
            raise NeurovmError(f"--iterations {cfg.iterations}: the run in {out} has done "
                               f"{state.iteration} already; resume it to at least that many")
    else:
        state = new_state(cfg, nvm)
    if state.iteration < cfg.iterations:  # (tune33 X1: held-out problems fill the space)
        training_problems(cfg, state.iteration)
    start_backend(cfg.backend, cfg.address)  # a wrong --address leaves no files behind
    check_result_folder(out, "train", (CONFIG, CHECKPOINT, SUMMARY, *RUN_FIGURES),  # metrics:
                        ("figures", "tensorboard", HELDOUT))  # read_metrics; before the mkdir
    make_out_dir(out)
    with folder_lock(out):
        columns = metric_columns(cfg.trainable, cfg.algo)
        state.rows = resumed_rows(read_metrics(out / METRICS, columns), state.iteration, out)
        if saved is not None and [r["mean_reward"] for r in state.rows] != saved:
            raise NeurovmError(f"{show_path(out / METRICS)}: its rows are not the checkpoint's "
                               "run (their rewards differ from those it saved): another run's "
                               "file? Resume with the run's own, or choose another --out")
        if resume and log and not ckpt_path.exists():  # (and no metrics: resumed_rows)
            log(f"{out}: no run to resume there; starting a new one")
        write_metrics(out / METRICS, state.rows, columns)
        if not ckpt_path.exists():  # a resumed run's once it moves on (resume31 R1: a
            write_config(out / CONFIG, cfg.as_dict())  # resume that failed had rewritten it)
        scalars = Scalars(out / "tensorboard", columns, state.rows,
                          saved_checks(out / HELDOUT, state.rows, state.iteration))
        def periodic_check() -> None:
            check = heldout.heldout_check(cfg, state.initial, state.params, state.iteration, memo)
            (out / HELDOUT).mkdir(exist_ok=True)
            write_text(out / HELDOUT / f"iteration-{state.iteration}.json", _json(check))
            scalars.add_heldout(check)
            if log:
                log("\n".join(heldout.report_lines(check)))

        def due() -> bool:
            return bool(cfg.heldout_problems and cfg.heldout_every and state.iteration
                        and state.iteration < cfg.iterations
                        and state.iteration % cfg.heldout_every == 0)

        try:  # (fuzz26 A9: a finished run resumed further had skipped its last iteration's
            if due() and not scalars.add_saved_heldout(  # periodic check, the end-of-run
                    out / HELDOUT / f"iteration-{state.iteration}.json",  # one standing in)
                    lambda c: heldout.same_check(c, cfg, state.iteration)):
                periodic_check()
            while state.iteration < cfg.iterations:
                row = train_iteration(state)
                stopped = row.pop("did_not_halt", 0)
                state.rows.append(row)
                if due():  # before the checkpoint: a run killed during it redoes the iteration
                    periodic_check()
                write_metrics(out / METRICS, state.rows, columns)
                save_checkpoint(ckpt_path, state)
                write_config(out / CONFIG, cfg.as_dict())
                scalars.add(row)
                plot_training(state.rows, cfg.trainable, out / "figures")
                if log:
                    log(_progress_line(row, cfg.iterations, stopped, cfg.problems))
        finally:
            scalars.close()
        if state.rows:
            plot_training(state.rows, cfg.trainable, out / "figures")
        write_config(out / CONFIG, cfg.as_dict())
        summary = write_summary(state, out, memo)
        if log and summary["heldout"]:
            log("\n".join(heldout.report_lines(summary["heldout"])))
        return state.rows


def _holds_a_run(out: Path) -> bool:
    """A run's checkpoint is there, or a row of its metrics (a run killed before its first
    checkpoint); a header alone is none (fuzz23 B2: a first update refused left one, and
    both a rerun and a resume at the lower --lr it advised were refused)."""
    metrics = out / METRICS
    if (out / CHECKPOINT).exists() or not metrics.is_file() or metrics.stat().st_size == 0:
        return (out / CHECKPOINT).exists()
    with open(metrics, "rb") as f:
        return len(f.read(1 << 16).splitlines()) > 1


def resumed_rows(rows: list[dict], iteration: int, out: Path) -> list[dict]:
    """The metrics rows a run resumed at ``iteration`` keeps: one per iteration before it, in
    order. Rows past it (a crash between the metrics and the checkpoint writes) are
    recomputed; rows with no checkpoint (``iteration`` 0), a gap, a repeat or a row out of
    order are a folder that does not hold one run: a one-line NeurovmError, nothing
    overwritten. One exception: a run killed in its first iteration, after the metrics row
    and before the first checkpoint (row 0 alone, no summary yet), starts again."""
    if iteration == 0 and [r["iteration"] for r in rows] == [0] and not (out / SUMMARY).exists():
        return []
    if iteration == 0 and rows:
        raise NeurovmError(f"{out}/{METRICS} holds {len(rows)} iterations but there is no "
                           f"{CHECKPOINT} to resume them from; choose another --out")
    kept = [r for r in rows if r["iteration"] < iteration]
    if [r["iteration"] for r in kept] == list(range(iteration)):
        return kept
    raise NeurovmError(f"{out}/{METRICS} does not match {CHECKPOINT}: iterations "
                       f"0..{iteration - 1} expected once each, in order; choose another --out")


def write_summary(state: TrainState, out: Path, memo: dict | None = None) -> dict:
    """``DIR/summary.json``: the run's config, wall time, last metrics row, and the final
    held-out check (per-episode numbers included); a finished run's check is reused."""
    cfg = state.cfg
    try:  # a finished run's own summary; anything else there (damaged) is rewritten
        old = json.loads((out / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        old = {}
    check = None
    if cfg.heldout_problems:
        check = old.get("heldout") if isinstance(old, dict) else None
        if not _reusable(check, cfg, state.iteration):
            check = heldout.heldout_check(cfg, state.initial, state.params, state.iteration,
                                          memo)
    train_s = float(sum(r["seconds"] for r in state.rows))
    summary = {"format": SUMMARY_FORMAT, "algo": cfg.algo, "seed": cfg.seed,
               "iterations": state.iteration, "config": cfg.as_dict(),
               "training_seconds": train_s,
               "wall_seconds": train_s + (check["seconds"] if check else 0.0),
               "episodes": state.iteration * cfg.problems * cfg.episodes,
               "last_iteration": state.rows[-1] if state.rows else None, "heldout": check}
    write_text(out / SUMMARY, _json(summary))
    return summary


#: The longest held-out check a summary may claim (s): a year, far past any run's.
MAX_CHECK_SECONDS = 365 * 24 * 3600.0


def _reusable(check: object, cfg: TrainConfig, iteration: int) -> bool:
    """A finished run's saved check is whole and this run's: the settings it was asked for,
    its episodes there and giving its statistics, a duration (fuzz17 A5: a cut-down check
    was a KeyError, one with no figures and 1e308 s was written back with exit 0)."""
    if not isinstance(check, dict) or not heldout.same_check(check, cfg, iteration):
        return False
    if (check.get("seed"), check.get("bases")) != (heldout.HELDOUT_SEED, cfg.bases):
        return False
    secs = check.get("seconds")
    if not isinstance(check.get("episodes"), dict) or not isinstance(check.get("paired"), dict) \
            or type(secs) not in (int, float) or not 0 <= secs <= MAX_CHECK_SECONDS:
        return False
    return summary_error({"config": cfg.as_dict(), "seed": cfg.seed, "algo": cfg.algo,
                          "iterations": iteration,
                          "episodes": iteration * cfg.problems * cfg.episodes,
                          "heldout": check}) is None


def _json(obj: dict) -> str:
    # NaN (a diagnostic with nothing to compare) as null: summary files stay strict JSON
    return json.dumps(json_finite(obj), indent=1) + "\n"


def _progress_line(row: dict, iterations: int, stopped: int = 0, problems: int = 0) -> str:
    halt = (f"; the NVM did not halt on {stopped} of {problems} problems (a fault or the tick "
            "limit: a smaller penalty there is no better motion)") if stopped else ""
    return (f"iteration {row['iteration'] + 1}/{iterations}: reward {row['mean_reward']:.4f}, "
            f"symbolic distance {row['mean_symbolic_distance']:.3f} (noiseless "
            f"{row['noiseless_symbolic_distance']:.3f}), {row['seconds']:.1f} s (nvm "
            f"{row['nvm_seconds']:.1f}, physics {row['physics_seconds']:.1f}, backward "
            f"{row['backward_seconds']:.1f}){halt}")


def train_repeats(cfg: TrainConfig, out: Path | str, repeats: int, resume: bool = False,
                  log: Log | None = None) -> list[list[dict]]:
    """``repeats`` independent runs with seeds seed, seed + 1, ... in ``out/repeat-<r>``;
    Figure 14 shows them together."""
    check_run_call(cfg, out, resume, log, None, repeats)
    out = Path(out)
    if cfg.seed + repeats - 1 > limits.MAX_SEED:  # (fuzz15 F15: found after repeat 0 ran)
        raise NeurovmError(f"--seed {cfg.seed} with --repeats {repeats}: the runs take seeds "
                           f"up to {cfg.seed + repeats - 1}, past {limits.MAX_SEED}; use "
                           f"--seed {limits.MAX_SEED - repeats + 1} or less")
    # a single run's folder holds metrics.csv and its own summary.json, which the table
    # written below would replace
    check_result_folder(out, "train --repeats", (SUMMARY, "table.md", f"figures/{FIGURE_14}"),
                        ("figures",))  # (fuzz26 A15: Figure 14 too)
    for r in range(repeats):  # every repeat's folders before any run (check15 K5)
        if (rep := out / f"repeat-{r}").is_symlink():  # (fuzz21 B3: trained another run)
            raise NeurovmError(f"{show_path(rep)} is a symbolic link: repeat {r} would run "
                               "in the folder it names; put the run's own folder there, or "
                               "use another --out")
        if rep.exists() and not rep.is_dir():
            raise NeurovmError(f"{show_path(rep)} exists and is not a folder: repeat {r} "  # (fuzz20
                               "would run there; move it away or use another --out")  # B3)
        if rep.is_dir():
            check_result_folder(rep, "train", (CONFIG, CHECKPOINT, SUMMARY, *RUN_FIGURES),
                                ("figures", "tensorboard", HELDOUT))
            if resume and (rep / CONFIG).is_file():  # (fuzz22 B2: found after repeat 0 ran)
                check_config_file(rep / CONFIG, replace(cfg, seed=cfg.seed + r))
            if not resume and _holds_a_run(rep):
                raise NeurovmError(f"{show_path(out)} already holds runs of --repeats "  # (fuzz18 C1)
                                   f"({rep.name}): pass --resume to continue them or choose "
                                   "another --out")
    runs, memo = [], {}  # every run's held-out check meets the same W(0) episodes
    for r in range(repeats):
        c = replace(cfg, seed=cfg.seed + r)
        if log:
            log(f"repeat {r + 1}/{repeats} (seed {c.seed})")
        runs.append(train(c, out / f"repeat-{r}", resume=resume, log=log, memo=memo))
    plot_repeats(runs, out / "figures" / FIGURE_14, [f"seed {cfg.seed + r}" for r in range(repeats)])
    table = tune_table([out])
    write_text(out / SUMMARY, json.dumps(table, indent=1) + "\n")
    write_text(out / "table.md", markdown_table(table))
    if log:
        log(markdown_table(table))
    return runs
