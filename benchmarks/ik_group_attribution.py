"""Which of the tuned poses carry the noiseless cost: the closed-gripper poses or the open ones?

For a training checkpoint, sets the `ik` columns of one group of pose symbols (tc* or to* at
the towers' levels or at the perch, or `rest`) to their tuned values, everything else
compiled, and runs the training's held-out problems: per group the noiseless movement
penalty's paired difference against W(0) (95 % t interval), and with K > 0 noisy episodes
each (the held-out check's noise) the noisy distance and penalty differences. A column set
is W(0) + (W - W(0)) P_G, P_G the projection onto the group's codes
(:func:`neurovm.experiments.tuning.key_projection`), so each group's recall is the tuned one
and every other recall the compiled one.

    PYTHONPATH=src python benchmarks/ik_group_attribution.py CHECKPOINT PROBLEMS [K] > out.json
"""

from __future__ import annotations

import json
import sys

import numpy as np

from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.episode import compiled_restack, machine_commands, rollout
from neurovm.experiments.bench_cli import arg, count, guard
from neurovm.experiments.checkpoint import load_checkpoint
from neurovm.experiments.evaluate import evaluation_noise, evaluation_problems
from neurovm.experiments.heldout import HELDOUT_SEED
from neurovm.experiments.stats import mean_ci
from neurovm.experiments.tuning import key_projection
from neurovm.sim.world import World


def group(symbol: str) -> str:
    """'tc low', 'tc perch', 'to low', 'to perch' or 'other' (rest)."""
    if symbol.startswith(("tc", "to")):
        level = int(symbol.split("_")[1])
        return f"{symbol[:2]} {'perch' if level == MAX_HEIGHT else 'low'}"
    return "other"


def episodes(world, probs, weights, noisy: int, epsilon: float):
    """Penalties and distances [P, 1 + noisy] (column 0 noiseless)."""
    cmds = machine_commands(probs, "nvm", sim="pybullet", weights=weights, dtype="float32",
                            max_ticks=100_000).commands
    pen, dist = [], []
    for p, (prob, cm) in enumerate(zip(probs, cmds)):
        zs = [None, *evaluation_noise(HELDOUT_SEED, p, noisy, len(cm.joints), epsilon)]
        rs = [rollout(world, prob, cm.joints, noise=z) for z in zs]
        pen.append([float(r.penalties.sum()) for r in rs])
        dist.append([float(r.symbolic_distance(prob.goal)) for r in rs])
    return np.array(pen), np.array(dist)


def ci(xs) -> list[float]:
    s = mean_ci(list(xs))
    # one problem has no interval: null, not round(None) (bench32 X10)
    return [None if s[k] is None else round(s[k], 4) for k in ("mean", "ci_low", "ci_high")]


def setup(argv: list[str]):
    """From ``CHECKPOINT PROBLEMS [K]``: the checkpoint, K, the pose codec (the source of
    ``ik``), W_ik(0) and the tuned W_ik (float64), and the held-out problems."""
    checkpoint = arg(argv, 1, "CHECKPOINT")
    problems = count(arg(argv, 2, "PROBLEMS"), "PROBLEMS")
    noisy = count(arg(argv, 3, "K", "0"), "K", 0)
    ck = load_checkpoint(checkpoint)
    cfg, initial = ck["config"], ck["initial"]
    compiled = compiled_restack(int(cfg["bases"]), MAX_HEIGHT, "pybullet")
    codec = compiled.codecs[compiled.program.connection("ik").src]
    probs = evaluation_problems(problems, tuple(cfg["blocks"]), int(cfg["bases"]),
                                HELDOUT_SEED)
    return ck, noisy, codec, initial["ik"].double(), ck["weights"]["ik"].double(), probs


def main() -> None:
    ck, noisy, codec, w0, w1, probs = setup(sys.argv)
    cfg, initial = ck["config"], ck["initial"]
    bases = int(cfg["bases"])
    syms = list(codec.symbols)
    world = World(bases)
    base_p, base_d = episodes(world, probs, initial, noisy, float(cfg["epsilon"]))
    variants = {g: [i for i, s in enumerate(syms) if group(s) == g]
                for g in sorted(set(map(group, syms)))}
    variants["all ik"] = list(range(len(syms)))
    out = {}
    for name, rows in variants.items():
        weights = dict(initial)
        weights["ik"] = (w0 + (w1 - w0) @ key_projection(codec.patterns, rows)).to(initial["ik"].dtype)
        p, d = episodes(world, probs, weights, noisy, float(cfg["epsilon"]))
        noiseless = ci(p[:, 0] - base_p[:, 0])
        r = {"noiseless_penalty": mean_ci((p[:, 0] - base_p[:, 0]).tolist())["mean"],
             "noiseless_penalty_ci": noiseless[1:]}
        if noisy:
            r["noisy_distance"] = ci(d[:, 1:].mean(1) - base_d[:, 1:].mean(1))
            r["noisy_penalty"] = ci(p[:, 1:].mean(1) - base_p[:, 1:].mean(1))
        out[name] = r
        print(name, r, file=sys.stderr, flush=True)
    print(json.dumps({"base_noiseless_penalty": float(base_p[:, 0].mean()),
                      "base_noisy_distance": float(base_d[:, 1:].mean()) if noisy else None,
                      "variants": out}))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
