"""Performance figures for `neurovm bench` (printed, never asserted).

All NVM figures run the restacking program (the largest program we have) on random 5-block
problems on 7 bases, one torch thread, float32, no autograd unless named;
``nvm_traced_run_ms`` is one recorded run with its trace decoded (:func:`traced_seconds`). The problems
enter the network as the episode path's machine side builds them
(:func:`neurovm.blocks.encode.problem_weights`); the figures time ``NVM.run`` alone.
``episode_steps_<n>_blocks`` and ``episode_seconds_<n>_blocks`` (n = 3..7) are means over
whole episodes through :func:`neurovm.episode.solve` (:func:`episode_figures`).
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


def traced_seconds(problems) -> float:
    """Mean seconds of one recorded NVM run with its trace decoded (what ``compare``,
    ``trace`` and ``validate``'s trace check do per problem), best of two passes."""
    from neurovm.episode import run_machine

    run_machine(problems[0], "nvm", trace=True)  # compile and warm up, untimed
    best = float("inf")
    for _ in range(2):
        t0 = time.perf_counter()
        for p in problems:
            run_machine(p, "nvm", trace=True)
        best = min(best, (time.perf_counter() - t0) / len(problems))
    return best


EPISODE_BLOCKS = (3, 4, 5, 6, 7)
# The paper's implementation, physics steps per episode (reference-facts §5), for comparison.
REFERENCE_EPISODE_STEPS = {3: 833, 4: 1155, 5: 1521, 6: 1805, 7: 2071}


def episode_figures(problems_per_count: int = 2, seed: int = 0) -> dict[str, float]:
    """Physics steps and wall seconds of whole NVM episodes in PyBullet, 7 bases, by blocks.

    For each block count n in EPISODE_BLOCKS, ``problems_per_count`` random problems are
    solved by :func:`neurovm.episode.solve` (``"nvm"``, ``"pybullet"``) in one World, and
    the means are reported as ``episode_steps_<n>_blocks`` and ``episode_seconds_<n>_blocks``
    (network + physics; compiling and the IK table are done first, untimed), next to
    ``reference_episode_steps_<n>_blocks``. The problems depend only on ``seed``.
    """
    from neurovm.episode import solve
    from neurovm.sim.world import World

    rng = np.random.default_rng(seed)
    problems = {n: [sample_problem(rng, n, DEFAULT_BASES) for _ in range(problems_per_count)]
                for n in EPISODE_BLOCKS}
    figures: dict[str, float] = {}
    with World(DEFAULT_BASES) as world:
        solve(problems[EPISODE_BLOCKS[0]][0], "nvm", "pybullet", world=world)  # warm-up
        for n, group in problems.items():
            episodes = [solve(p, "nvm", "pybullet", world=world)[0] for p in group]
            figures[f"episode_steps_{n}_blocks"] = round(
                float(np.mean([ep.physics_steps for ep in episodes])), 1)
            figures[f"episode_seconds_{n}_blocks"] = round(
                float(np.mean([ep.seconds for ep in episodes])), 3)
            figures[f"reference_episode_steps_{n}_blocks"] = REFERENCE_EPISODE_STEPS[n]
    return figures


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
        "nvm_traced_run_ms": round(1000 * traced_seconds(probs[:5 if quick else 20]), 1),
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
            # (expl31 X3: the episodes' problems ignored --seed: seed 5 whatever was asked)
            figs.update(episode_figures(1 if quick else 2, seed=seed))
    return figs
