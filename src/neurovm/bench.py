"""Performance figures for `neurovm bench` (printed, never asserted).

All NVM figures run the restacking program (the largest program we have) on random 5-block
problems on 7 bases, one torch thread, float32, no autograd unless named.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from neurovm.blocks.problem import sample_problem


def _problems(n: int, blocks: int = 5, bases: int = 7, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [sample_problem(rng, blocks, bases) for _ in range(n)]


def batched_weights(nvm, problems) -> dict[str, torch.Tensor]:
    """Per-instance problem weights [B, N, M] for a batch of problems."""
    from neurovm.episode import problem_weights

    per = [problem_weights(nvm, p) for p in problems]
    return {k: torch.stack([w[k] for w in per]) for k in per[0]}


def rvm_rate(problems) -> float:
    from neurovm.episode import run_machine

    ticks, secs = 0, 0.0
    for p in problems:
        r = run_machine(p, "rvm")
        ticks += r.ticks
        secs += r.seconds
    return ticks / secs


def nvm_rate(problems, batch: int, repeats: int, grad: bool = False) -> float:
    from neurovm.episode import restack_nvm

    nvm = restack_nvm(7, 3, "none")
    w = batched_weights(nvm, problems[:batch])
    if batch == 1:
        w = {k: v[0] for k, v in w.items()}
    params = {}
    if grad:
        params = {k: nvm.weights[k].clone().requires_grad_(True) for k in ("ik", "above", "to")}
    best = float("inf")
    total_ticks = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        with torch.set_grad_enabled(grad):
            run = nvm.run(batch, weights={**w, **params}, outputs=("jnt",) if grad else ())
        dt = time.perf_counter() - t0
        total_ticks = sum(run.ticks)
        best = min(best, dt)
    return total_ticks / best


def run_bench(quick: bool = False, physics: bool = True, seed: int = 0) -> dict:
    torch.set_num_threads(1)
    probs = _problems(256, seed=seed)
    reps = 1 if quick else 3
    figs: dict = {
        "program": "restack.nasm",
        "torch_threads": torch.get_num_threads(),
        "rvm_ticks_per_s": round(rvm_rate(probs[:20])),
        "nvm_ticks_per_s_b1": round(max(nvm_rate([p], 1, reps) for p in probs[:3])),
        "nvm_ticks_per_s_b1_autograd": round(nvm_rate(probs, 1, reps, grad=True)),
        "nvm_ticks_per_s_b16": round(nvm_rate(probs, 16, reps)),
        "nvm_ticks_per_s_b256": round(nvm_rate(probs, 256, reps)),
        "reference_nvm_ticks_per_s": 1270,
    }
    from neurovm.nvm.compile_bench import compile_figures

    figs.update(compile_figures(lengths=(500, 1000) if quick else (500, 1000, 2000), seed=seed))
    if physics:
        try:
            from neurovm.sim.bench import physics_figures
        except ImportError:
            figs["physics"] = "unavailable"
        else:
            figs.update(physics_figures(quick=quick))
    return figs
