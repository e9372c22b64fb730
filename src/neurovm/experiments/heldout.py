"""The held-out check of a training run: compiled W(0) against the tuned weights on problems
no training run draws, with common random numbers, as paired differences with 95 % CIs.

Every run, every algorithm and every seed meets the same held-out problems (the evaluation
stream, seed :data:`HELDOUT_SEED`) and, problem by problem and episode by episode, the same
noise (:func:`~neurovm.experiments.evaluate.evaluation_noise`), so the difference between
two weight sets is not blurred by different luck. The episodes are run by
:func:`~neurovm.experiments.evaluate.evaluate_weights`, the one compiled-vs-tuned path.

The unit of the statistics is the problem: per problem p the tuned weights' figure minus
the compiled weights' figure (each averaged over that problem's noisy episodes), and a
Student t interval over the P differences. Lower is better for distance and penalty, higher
for reward (reward = -(movement penalty + symbolic distance), eq. 14 summed over motions).
"""

from __future__ import annotations

import copy
import functools
import hashlib
import time

import numpy as np
import torch

from neurovm.blocks.problem import sample_problem
from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.errors import NeurovmError
from neurovm.experiments.stats import mean_ci
from neurovm.experiments.train_config import TRAIN_STREAM, TrainConfig

HELDOUT_SEED = 0
#: draws in a row a training problem may take to miss the held-out ones (tune33 X1)
MAX_REDRAWS = 10_000
#: what the check reports, name -> (figure, episodes): noisy = the mean over the noisy ones
METRICS = {
    "reward": ("reward", "noisy"),
    "symbolic_distance": ("symbolic_distance", "noisy"),
    "movement_penalty": ("movement_penalty", "noisy"),
    "reward_noiseless": ("reward", "noiseless"),
    "symbolic_distance_noiseless": ("symbolic_distance", "noiseless"),
    "movement_penalty_noiseless": ("movement_penalty", "noiseless"),
}


@functools.lru_cache(maxsize=16)
def _held_out(problems: int, blocks: tuple[int, ...], bases: int) -> frozenset:
    from neurovm.experiments.evaluate import evaluation_problems

    return frozenset(evaluation_problems(problems, blocks, bases, HELDOUT_SEED))


def training_problems(cfg: TrainConfig, iteration: int) -> list:
    """The P problems of ``iteration`` (a function of the seed, the iteration and the
    problems of the run's held-out check): none is one of the check's problems, a draw that
    is one (the block count too) is drawn again from the same stream. (tune33 X1: the two
    streams differ, but on 3 blocks and 3 bases 55 of the 64 held-out problems were training
    problems too; where no draw met one, as at the paper's 5 blocks on 5 bases, the problems
    are those the plain stream gives.)"""
    # a seed past 2**32 is two words: [S, a + k 2**32, 0] was [S, a, k] (tune33 X2: its
    # first problems were seed a's of iteration k), so a last word 1 marks it
    mark = [1] if cfg.seed >= 2**32 else []  # (seeds below it: the words they always had)
    rng = np.random.default_rng([TRAIN_STREAM, cfg.seed, iteration, *mark])
    held = _held_out(cfg.heldout_problems, tuple(cfg.blocks), cfg.bases)
    out = []
    for _ in range(cfg.problems):
        for _ in range(MAX_REDRAWS):
            p = sample_problem(rng, int(rng.choice(cfg.blocks)), cfg.bases, MAX_HEIGHT)
            if p not in held:
                break
        else:
            raise NeurovmError(
                f"--blocks {','.join(map(str, cfg.blocks))} on {cfg.bases} bases: "
                f"{MAX_REDRAWS:,} training draws in a row were all problems of the "
                f"{cfg.heldout_problems} the held-out check keeps for itself (they hold "
                "nearly every problem there is): lower --heldout-problems, or use more "
                "blocks or bases")
        out.append(p)
    return out


def per_problem(episodes: dict) -> dict[str, np.ndarray]:
    """Per-problem figures [P] from per-episode numbers ``[P][1 + K]`` (column 0 noiseless)."""
    d = np.asarray(episodes["symbolic_distance"], dtype=np.float64)
    m = np.asarray(episodes["movement_penalty"], dtype=np.float64)
    d, m = d.reshape(len(d), -1), m.reshape(len(m), -1)
    r = -(d + m)
    out = {}
    for name, (fig, which) in METRICS.items():
        x = {"reward": r, "symbolic_distance": d, "movement_penalty": m}[fig]
        if which == "noiseless":
            out[name] = x[:, 0]
        elif x.shape[1] > 1:
            out[name] = x[:, 1:].mean(1)
    return out


def paired_statistics(compiled: dict, tuned: dict) -> dict:
    """Means of each weight set, and tuned - compiled per problem with its 95 % CI, for every
    figure of :data:`METRICS` the episodes allow (noisy ones need K >= 1)."""
    a, b = per_problem(compiled), per_problem(tuned)
    out: dict = {}
    for name in a:
        diff = (b[name] - a[name]).tolist()
        c0, c1 = float(a[name].mean()), float(b[name].mean())
        out[name] = {"compiled": c0, "tuned": c1, "difference": mean_ci(diff),
                     "relative_change": (c1 - c0) / abs(c0) if c0 else None}
    return out


_KEPT = 8  # weight sets a memo of heldout_check holds


def _check_key(cfg: TrainConfig, world: str, weights: dict) -> tuple:
    """What a weight set's held-out episodes depend on: the check's settings and the weights'
    every bit (a SHA-256 of each tensor's dtype, shape and bytes, in name order)."""
    h = hashlib.sha256()
    for name in sorted(weights):
        t = torch.as_tensor(weights[name]).detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return (cfg.heldout_problems, tuple(cfg.blocks), cfg.bases, cfg.heldout_noisy, cfg.epsilon,
            cfg.dtype, world, h.hexdigest())


def heldout_check(cfg: TrainConfig, initial: dict, tuned: dict, iteration: int,
                  memo: dict | None = None) -> dict:
    """Run the check for ``cfg``'s held-out sizes; per-episode numbers are kept in it.

    ``memo`` (a dict the caller keeps) holds the episodes of the weight sets checked with it:
    compiled W(0) meets the same problems, noise and worlds at every ``--heldout-every``
    check of a run and in every run of ``--repeats``, and its episodes are a function of
    those and its weights alone (physics is deterministic, whatever the workers or backend),
    so a weight set found there is not run again; its episodes are bit for bit the same."""
    memo = {} if memo is None else memo
    from neurovm.experiments.evaluate import evaluate_weights, evaluation_problems
    from neurovm.sim.perturb import parse_world

    t0 = time.perf_counter()
    probs = evaluation_problems(cfg.heldout_problems, cfg.blocks, cfg.bases, HELDOUT_SEED)
    episodes, stopped = {}, {}
    setting = parse_world(cfg.world)  # the same world seeds for both weight sets
    for name, w in (("compiled", initial), ("tuned", tuned)):
        key = _check_key(cfg, setting.spec, w)
        if key not in memo:
            res = evaluate_weights(w, probs, HELDOUT_SEED, cfg.heldout_noisy, cfg.epsilon,
                                   cfg.dtype, workers=cfg.workers, backend=cfg.backend,
                                   address=cfg.address, setting=setting)
            while len(memo) >= _KEPT:
                memo.pop(next(iter(memo)))
            memo[key] = res["episodes"], res.get("machine_outcomes", ())
        else:  # the most recently used last: W(0), met by every check, is never evicted
            memo[key] = memo.pop(key)  # (train31 X9: the 8th weight set pushed it out)
        episodes[name] = copy.deepcopy(memo[key][0])
        stopped[name] = sum(o != "halt" for o in memo[key][1])  # (valid22 B1)
    return {"iteration": iteration, "problems": cfg.heldout_problems,
            "machine_did_not_halt": stopped,
            "noisy_episodes": cfg.heldout_noisy, "blocks": list(cfg.blocks), "bases": cfg.bases,
            "seed": HELDOUT_SEED, "paired": paired_statistics(episodes["compiled"],
                                                              episodes["tuned"]),
            "episodes": episodes, "seconds": time.perf_counter() - t0}


def same_check(a: dict | None, cfg: TrainConfig, iteration: int) -> bool:
    """Whether a saved check ``a`` is the one ``cfg`` asks for after ``iteration``."""
    return bool(a) and (a.get("iteration"), a.get("problems"), a.get("noisy_episodes"),
                        a.get("blocks")) == (iteration, cfg.heldout_problems,
                                             cfg.heldout_noisy, list(cfg.blocks))


def report_lines(check: dict) -> list[str]:
    """The check as text: one line per figure, compiled -> tuned, difference [95 % CI]."""
    from neurovm.errors import counted  # (expl31 X8: "after 1 iterations: 1 problems")

    head = (f"held-out check after {counted(check['iteration'], 'iteration')}: "
            f"{counted(check['problems'], 'problem')} x (1 noiseless + "
            f"{check['noisy_episodes']} noisy) episodes, the same "
            f"noise for both weight sets (tuned - compiled, 95 % CI over problems):")
    lines = [head]
    for name, s in check["paired"].items():
        d = s["difference"]
        rel = f" ({s['relative_change']:+.0%})" if s["relative_change"] is not None else ""
        ci = "" if d["ci_low"] is None else f" [{d['ci_low']:+.4f}, {d['ci_high']:+.4f}]"
        lines.append(f"  {name:>28s}: {s['compiled']:.4f} -> {s['tuned']:.4f}{rel}, "
                     f"difference {d['mean']:+.4f}{ci}")
    stopped = check.get("machine_did_not_halt")
    for name, n in (stopped.items() if isinstance(stopped, dict) else ()):
        if type(n) is int and n > 0:
            lines.append(f"  the {name} weights' NVM did not halt on {n} of {check['problems']} "
                         "problems (a fault or the tick limit): their episodes end where it "
                         "stopped, so a smaller penalty there is no better motion")
    return lines
