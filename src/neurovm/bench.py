"""Performance figures for `neurovm bench` (printed, never asserted).

All NVM figures run the restacking program (the largest program we have) on random 5-block
problems on 7 bases, one torch thread, float32, no autograd unless named. The problems
enter the network as the episode path's machine side builds them
(:func:`neurovm.blocks.encode.problem_weights`); the figures time ``NVM.run`` alone.
``episode_seconds_5_blocks`` is one whole episode through :func:`neurovm.episode.solve`.
"""

from __future__ import annotations

import time

import numpy as np

from neurovm.blocks.machine import problem_memories
from neurovm.blocks.problem import sample_problem
from neurovm.blocks.vocabulary import DEFAULT_BASES, MAX_HEIGHT

BLOCKS = 5


def _problems(n: int, blocks: int = BLOCKS, bases: int = DEFAULT_BASES, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [sample_problem(rng, blocks, bases) for _ in range(n)]


def rvm_rate(problems) -> float:
    from neurovm.episode import run_machine

    ticks, secs = 0, 0.0
    for p in problems:
        r = run_machine(p, "rvm")
        ticks += r.ticks
        secs += r.seconds
    return ticks / secs


def nvm_rate(problems, batch: int, repeats: int, grad: bool = False) -> float:
    import torch

    from neurovm.blocks.encode import problem_weights
    from neurovm.episode import restack_nvm

    nvm = restack_nvm(DEFAULT_BASES, MAX_HEIGHT, "none")
    w = problem_weights(nvm.compiled, [problem_memories(p) for p in problems[:batch]])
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


def episode_figures(repeats: int = 3) -> dict[str, float]:
    """Wall time of one 5-block NVM episode in PyBullet (network + physics), best of runs."""
    from neurovm.episode import solve
    from neurovm.sim.world import World

    problems = _problems(repeats, seed=5)
    best, steps = float("inf"), 0
    with World(DEFAULT_BASES) as world:
        solve(problems[0], "nvm", "pybullet", world=world)  # compile + IK cache, not timed
        for p in problems:
            ep, _ = solve(p, "nvm", "pybullet", world=world)
            if ep.seconds < best:
                best, steps = ep.seconds, ep.physics_steps
    return {"episode_seconds_5_blocks": round(best, 3), "episode_physics_steps_5_blocks": steps}


def run_bench(quick: bool = False, physics: bool = True, seed: int = 0) -> dict:
    import torch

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
            figs.update(episode_figures(1 if quick else 3))
    return figs
