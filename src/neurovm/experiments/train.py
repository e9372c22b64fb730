"""Fine-tuning the compiled NVM by vanilla policy gradient (paper §3.5, §4.2; reference-facts §4).

The whole algorithm is :func:`train_iteration`, top to bottom; :func:`train` repeats it,
writing files after every iteration so a killed run resumes exactly (``resume=True``).
The pieces live beside it: the config (:mod:`.train_config`), the equations
(:mod:`.rl`), the checkpoint (:mod:`.checkpoint`), the files (:mod:`.train_records`), and
the episode path (:mod:`neurovm.episode`) that turns problems and weights into joint
commands and commands into rewards.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from neurovm.atomic import make_out_dir
from neurovm.blocks.problem import sample_problem
from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.episode import machine_commands, restack_nvm, run_rollouts
from neurovm.errors import NeurovmError
from neurovm.experiments import rl
from neurovm.experiments.checkpoint import (
    TrainState,
    load_checkpoint,
    new_state,
    restore_state,
    save_checkpoint,
)
from neurovm.experiments.train_config import TRAIN_STREAM, TrainConfig
from neurovm.experiments.train_records import (
    CONFIG,
    FIGURE_14,
    METRICS,
    Scalars,
    metric_columns,
    plot_repeats,
    plot_training,
    read_metrics,
    write_config,
    write_metrics,
)

__all__ = ["TrainConfig", "metric_columns", "network", "read_metrics", "train",
           "train_iteration", "train_repeats", "training_problems"]

SIM = "pybullet"
CHECKPOINT = "checkpoint.pt"
MAX_TICKS = 20_000  # a restacking run takes < 1,300 ticks; a broken one stops here
Log = Callable[[str], None]


def network(bases: int, dtype: str):
    """The restacking NVM that training tunes (compiled once per process)."""
    return restack_nvm(bases, MAX_HEIGHT, SIM, dtype)


def training_problems(cfg: TrainConfig, iteration: int) -> list:
    """The P problems of ``iteration`` (a function of seed and iteration only)."""
    rng = np.random.default_rng([TRAIN_STREAM, cfg.seed, iteration])
    return [sample_problem(rng, int(rng.choice(cfg.blocks)), cfg.bases, MAX_HEIGHT)
            for _ in range(cfg.problems)]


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
    #    backend: theta = v + eps z at motion ticks only (eq. 13)
    noise = [rl.sample_noise(state.noise_rng, K, len(c), cfg.epsilon) for c in run.commands]

    # 3. physics, in parallel: per problem its noiseless episode, then the K noisy ones
    results = run_rollouts(problems, [c.joints for c in run.commands], noise,
                           workers=cfg.workers, backend=cfg.backend, address=cfg.address)
    t_phys = time.perf_counter()

    # 4. eq. 18. Each problem adds -(1/(P K)) sum_{n,t} (R - b) log phi(theta | v, eps^2 I),
    #    R from eqs. 14 and 16, b from eq. 17, over the noisy episodes only. The 1/(P K) only
    #    rescales the gradient, and Adam is nearly invariant to a constant scale (only its
    #    tiny eps term is not), so summing over problems (reference-facts §4) or averaging
    #    gives practically the same steps.
    scale = 1.0 / (cfg.problems * K)
    loss = torch.zeros((), dtype=torch.float64)
    for m, z, res in zip(means, noise, results):
        if len(m) == 0:
            continue  # no motions: nothing to credit
        adv = rl.advantages(res.penalties[1:], res.distance[1:])
        loss = loss + rl.surrogate_loss(m, z, adv, cfg.epsilon, scale)
    state.optimizer.zero_grad()
    if loss.requires_grad:
        loss.backward()  # through every tick of the batched run
        state.optimizer.step()
    state.iteration = i + 1
    t_back = time.perf_counter()

    row = {"iteration": i, **episode_metrics(results, [len(c) for c in run.commands])}
    with torch.no_grad():  # ||W_C(i+1) - W_C(0)||_inf, after this iteration's step
        for c, w in state.params.items():
            row[f"max_change_{c}"] = float((w - state.initial[c]).abs().max())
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
          log: Log | None = None) -> list[dict]:
    """Train to ``cfg.iterations`` iterations in ``out``; returns all metrics rows."""
    out = Path(out)
    ckpt_path = out / CHECKPOINT
    if ckpt_path.exists() and not resume:
        raise NeurovmError(f"{out} already holds a training run: pass --resume to continue it "
                           f"or choose another --out")
    nvm = network(cfg.bases, cfg.dtype)
    if resume and ckpt_path.exists():
        state = restore_state(cfg, nvm, load_checkpoint(ckpt_path))
    else:
        state = new_state(cfg, nvm)
    make_out_dir(out)
    columns = metric_columns(cfg.trainable)
    # rows past the checkpoint (a crash between the two writes) are recomputed
    state.rows = [r for r in read_metrics(out / METRICS) if r["iteration"] < state.iteration]
    write_metrics(out / METRICS, state.rows, columns)
    write_config(out / CONFIG, cfg.as_dict())
    scalars = Scalars(out / "tensorboard", columns, state.iteration)
    try:
        while state.iteration < cfg.iterations:
            row = train_iteration(state)
            state.rows.append(row)
            write_metrics(out / METRICS, state.rows, columns)
            save_checkpoint(ckpt_path, state)
            scalars.add(row)
            plot_training(state.rows, cfg.trainable, out / "figures")
            if log:
                log(_progress_line(row, cfg.iterations))
    finally:
        scalars.close()
    if state.rows:
        plot_training(state.rows, cfg.trainable, out / "figures")
    return state.rows


def _progress_line(row: dict, iterations: int) -> str:
    return (f"iteration {row['iteration'] + 1}/{iterations}: reward {row['mean_reward']:.4f}, "
            f"symbolic distance {row['mean_symbolic_distance']:.3f} (noiseless "
            f"{row['noiseless_symbolic_distance']:.3f}), {row['seconds']:.1f} s (nvm "
            f"{row['nvm_seconds']:.1f}, physics {row['physics_seconds']:.1f}, backward "
            f"{row['backward_seconds']:.1f})")


def train_repeats(cfg: TrainConfig, out: Path | str, repeats: int, resume: bool = False,
                  log: Log | None = None) -> list[list[dict]]:
    """``repeats`` independent runs with seeds seed, seed + 1, ... in ``out/repeat-<r>``;
    Figure 14 shows them together."""
    out = Path(out)
    runs = []
    for r in range(repeats):
        c = replace(cfg, seed=cfg.seed + r)
        if log:
            log(f"repeat {r + 1}/{repeats} (seed {c.seed})")
        runs.append(train(c, out / f"repeat-{r}", resume=resume, log=log))
    plot_repeats(runs, out / "figures" / FIGURE_14)
    return runs
