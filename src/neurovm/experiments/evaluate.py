"""Compiled W(0) against tuned weights on the same held-out problems (paper §4.2)."""

from __future__ import annotations

import numbers
from pathlib import Path

import numpy as np

from neurovm import limits
from neurovm.blocks.problem import sample_problem
from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.episode import machine_commands, run_rollouts
from neurovm.errors import NeurovmError
from neurovm.experiments.checkpoint import load_checkpoint
from neurovm.experiments.train_config import EVAL_STREAM
from neurovm.parallel import check_address, check_backend, checked_workers
from neurovm.sim.perturb import DEFAULT_WORLD, WorldSetting, parse_world, world_seed


def evaluation_problems(n: int, blocks: tuple[int, ...], bases: int, seed: int) -> list:
    """Held-out problems: a stream no training run draws from."""
    rng = np.random.default_rng([EVAL_STREAM, seed])
    return [sample_problem(rng, int(rng.choice(blocks)), bases, MAX_HEIGHT) for _ in range(n)]


def evaluation_noise(seed: int, problem: int, episodes: int, motions: int,
                     epsilon: float) -> np.ndarray:
    """eps * z for held-out episodes [K, T, 6]: motion t of episode n gets the same z
    whatever T is, so compiled and tuned weights face the same noise (common random numbers)."""
    rows = [np.random.default_rng([EVAL_STREAM, seed, problem, n]).standard_normal((motions, 6))
            for n in range(episodes)]
    return epsilon * np.asarray(rows).reshape(episodes, motions, 6)


def evaluation_world_seeds(seed: int, problems: int, noisy: int) -> list[list[int]]:
    """World seeds ``[P][1 + noisy]`` of held-out episode n of problem p: a function of
    (seed, p, n) only, so every weight set meets the same worlds (common random numbers)."""
    return [[world_seed(seed, EVAL_STREAM, p, n) for n in range(1 + noisy)]
            for p in range(problems)]


def evaluate(checkpoint: Path | str, problems: int = 64, blocks: tuple[int, ...] | None = None,
             seed: int = 0, *, noisy: int = 0, workers: int | None = None,
             backend: str = "local", address: str | None = None,
             world: WorldSetting | str | None = None) -> dict:
    """Compiled W(0) vs tuned weights on the same held-out problems, noiseless, in PyBullet.

    With ``noisy`` > 0 also that many episodes per problem with the training's exploration
    noise (the same noise for both weight sets): the objective the training optimises.
    ``world``: the world setting (None: the one the checkpoint was trained in); both weight
    sets meet the same world seeds (:func:`evaluation_world_seeds`).
    """
    from neurovm.trace import checked_count

    # (fuzz16 A4: noisy=-1 gave NaN statistics, problems=True one problem, seed=2**64 ran)
    if checked_count(problems, "problems", 1) > limits.MAX_PROBLEMS:
        raise NeurovmError(f"--problems must be at most {limits.MAX_PROBLEMS}, got {problems}")
    if checked_count(noisy, "noisy") > limits.MAX_EPISODES:
        raise NeurovmError(f"--noisy must be at most {limits.MAX_EPISODES}, got {noisy}")
    if checked_count(seed, "seed") > limits.MAX_SEED:
        raise NeurovmError(f"--seed must be at most {limits.MAX_SEED}, got {seed}")
    if blocks is not None and (isinstance(blocks, str) or not all(  # (fuzz23 C4: "2", 2.5)
            isinstance(b, numbers.Integral) and not isinstance(b, bool) for b in blocks)):
        raise TypeError(f"blocks must be block counts, e.g. (3, 5), got {blocks!r:.40}")
    if blocks is not None and not len(blocks):  # (ckpt32 X4: () ran the trained ones)
        raise ValueError("blocks must name at least one block count (None: as trained)")
    if blocks is not None and len(set(blocks)) != len(blocks):  # (fuzz24 C2: [2, 2] reported)
        raise ValueError(f"blocks must be distinct block counts, got {blocks!r:.40}")
    if blocks is not None:  # (plain ints: numpy's went into the JSON, an array into `if`)
        blocks = tuple(int(b) for b in blocks)
    world = parse_world(world) if isinstance(world, str) else world  # (fuzz23 C4: "hard")
    if not (world is None or isinstance(world, WorldSetting)):  # (fuzz24 C2: 5)
        raise TypeError(f"world must be a preset name, a spec or a WorldSetting, got "
                        f"{world!r:.40}")
    # (ray33 X5: workers and the backend were checked by the physics' first call, after
    # the checkpoint's load and the compiled weights' NVM runs)
    workers = checked_workers(workers)
    check_backend(backend)
    check_address(backend, address)
    ckpt = load_checkpoint(checkpoint)
    cfg = ckpt["config"]
    bases = int(cfg["bases"])
    blocks = blocks or tuple(cfg["blocks"])
    from neurovm.blocks.machine import check_blocks_fit

    check_blocks_fit(blocks, bases, " (the checkpoint's)")  # (world35 X2: survey's words)
    probs = evaluation_problems(problems, blocks, bases, seed)
    world = parse_world(cfg.get("world", "default")) if world is None else world
    out: dict = {"checkpoint": str(checkpoint), "iterations_trained": int(ckpt["iteration"]),
                 "problems": problems, "blocks": list(blocks), "bases": bases, "seed": seed,
                 "noisy_episodes": noisy}
    out["trained_on"] = trained_on(cfg, int(ckpt["iteration"]), probs)  # (tune33 X4)
    if not world.is_default:  # the world the episodes ran in (absent: the default)
        out["world"] = world.spec
    # and the checkpoint's (cmp34 X11: a hard-world checkpoint run with --world default read
    # exactly as one run in its own world, and the text named no world at all)
    out["trained_world"] = parse_world(cfg.get("world", "default")).spec
    for name, weights in (("compiled", ckpt["initial"]), ("tuned", ckpt["weights"])):
        out[name] = evaluate_weights(weights, probs, seed, noisy, float(cfg["epsilon"]),
                                     cfg["dtype"], workers=workers, backend=backend,
                                     address=address, setting=world)
    return out


#: training draws a count of :func:`trained_on` redraws at most (about 15 s)
MAX_RECOUNT = 2**16


def trained_on(cfg: dict, iterations: int, probs: list) -> int | None:
    """How many of ``probs`` the checkpoint's run (``cfg``, ``iterations`` done) drew as
    training problems: the evaluation stream is not the training's, but on a small problem
    space they meet (tune33 X4: on 3 blocks and 3 bases 56 of `--seed 1`'s 64 problems).
    None: not counted (a run of more than :data:`MAX_RECOUNT` training problems, or one whose
    problems this version does not draw)."""
    from neurovm.experiments.heldout import training_problems
    from neurovm.experiments.train_config import TrainConfig

    try:
        run = TrainConfig.from_dict(cfg)
        if iterations * run.problems > MAX_RECOUNT:
            return None
        drawn = {p for i in range(iterations) for p in training_problems(run, i)}
    except (NeurovmError, TypeError, KeyError):  # a config this version does not make
        return None
    return sum(p in drawn for p in probs)


def evaluate_weights(weights, probs: list, seed: int, noisy: int, epsilon: float, dtype: str,
                     *, workers: int | None = None, backend: str = "local",
                     address: str | None = None, setting: WorldSetting = DEFAULT_WORLD) -> dict:
    """One weight set on held-out problems: the noiseless episode and ``noisy`` noisy ones
    each (:func:`evaluation_noise`: the same noise for every weight set), in the world
    ``setting`` (:func:`evaluation_world_seeds`: the same worlds for every weight set).

    Besides the means, ``episodes`` holds every episode's numbers, ``[P][1 + noisy]``
    (column 0 noiseless), so paired statistics can be recomputed from the file.
    """
    from neurovm.experiments.train import MAX_TICKS, SIM  # train imports the held-out check

    run = machine_commands(probs, "nvm", sim=SIM, weights=weights, dtype=dtype,
                           max_ticks=MAX_TICKS)
    joints = [c.joints for c in run.commands]
    noise = [evaluation_noise(seed, p, noisy, len(j), epsilon) for p, j in enumerate(joints)]
    seeds = None if setting.is_default else evaluation_world_seeds(seed, len(probs), noisy)
    res = run_rollouts(probs, joints, noise, workers=workers, backend=backend, address=address,
                       setting=setting, world_seeds=seeds)
    # (valid22 B1: weights whose NVM faults before any motion read as distance 1 and a
    # movement penalty of 0, "-100 %"; how each machine run ended is said)
    return {**_figures(res, [len(j) for j in joints], noisy), "machine_outcomes": run.outcomes}


def _figures(res: list, motions: list[int], noisy: int) -> dict:
    dist = [float(r.distance[0]) for r in res]
    pen = [float(r.penalties[0].sum()) for r in res]
    out = {"mean_symbolic_distance": float(np.mean(dist)),
           "mean_movement_penalty": float(np.mean(pen)),
           "symbolic_distance": dist, "movement_penalty": pen, "motions": motions,
           "episodes": {"symbolic_distance": [r.distance.tolist() for r in res],
                        "movement_penalty": [r.penalties.sum(1).tolist() for r in res]}}
    if noisy:
        nd = np.array([r.distance[1:] for r in res])  # [P, K]
        npen = np.array([r.penalties[1:].sum(1) for r in res])
        out["noisy"] = {"mean_symbolic_distance": float(nd.mean()),
                        "mean_movement_penalty": float(npen.mean()),
                        "mean_reward": float(-(nd + npen).mean()),
                        "symbolic_distance": nd.mean(1).tolist(),  # per problem
                        "movement_penalty": npen.mean(1).tolist()}
    return out

