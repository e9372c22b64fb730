"""Which of the tuned poses carry the noiseless cost: the closed-gripper poses or the open ones?

For a training checkpoint, sets the `ik` columns of one group of pose symbols (tc* or to* at
the towers' levels or at the perch, or `rest`) to their tuned values, everything else
compiled, and runs the training's held-out problems: per group the noiseless movement
penalty's paired difference against W(0) (95 % t interval), and with K > 0 noisy episodes
each (the held-out check's noise) the noisy distance and penalty differences. A column set
is W(0) + (W - W(0)) P_G, P_G the projection onto the group's codes, so each group's recall
is the tuned one and every other recall the compiled one.

    PYTHONPATH=src python benchmarks/ik_group_attribution.py CHECKPOINT PROBLEMS [K] > out.json
"""
import json
import sys

import numpy as np
import torch

from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.episode import compiled_restack, machine_commands, rollout
from neurovm.experiments.checkpoint import load_checkpoint
from neurovm.experiments.evaluate import evaluation_noise, evaluation_problems
from neurovm.experiments.heldout import HELDOUT_SEED
from neurovm.experiments.stats import mean_ci
from neurovm.sim.world import World

ck = load_checkpoint(sys.argv[1]); P = int(sys.argv[2]); K = int(sys.argv[3]) if len(sys.argv) > 3 else 0
cfg = ck["config"]; bases = int(cfg["bases"])
comp = compiled_restack(bases, MAX_HEIGHT, "pybullet")
c = comp.program.connection("ik"); codec = comp.codecs[c.src]
X = torch.from_numpy(codec.patterns).double()  # [S, N]
syms = list(codec.symbols)
def group(s):
    if s.startswith(("tc", "to")):
        h = int(s.split("_")[1]); kind = s[:2]
        return f"{kind} perch" if h == MAX_HEIGHT else f"{kind} low"
    return "other"
groups = sorted(set(map(group, syms)))
print({g: [s for s in syms if group(s) == g][:6] for g in groups}, file=sys.stderr)
w0, w1 = ck["initial"]["ik"].double(), ck["weights"]["ik"].double()
N = X.shape[1]
def variant(keys):
    idx = [i for i, s in enumerate(syms) if s in keys]
    if not idx: return ck["initial"]
    Xg = X[idx]; Pg = Xg.T @ Xg / N
    w = dict(ck["initial"]); w["ik"] = (w0 + (w1 - w0) @ Pg).to(ck["initial"]["ik"].dtype)
    return w
probs = evaluation_problems(P, tuple(cfg["blocks"]), bases, HELDOUT_SEED)
world = World(bases)
def run(weights):
    cmds = machine_commands(probs, "nvm", sim="pybullet", weights=weights, dtype="float32", max_ticks=100000).commands
    pen, dist = [], []
    for p, (prob, cm) in enumerate(zip(probs, cmds)):
        zs = [None, *evaluation_noise(HELDOUT_SEED, p, K, len(cm.joints), float(cfg["epsilon"]))]
        rs = [rollout(world, prob, cm.joints, noise=z) for z in zs]
        pen.append([float(r.penalties.sum()) for r in rs]); dist.append([float(r.symbolic_distance(prob.goal)) for r in rs])
    return np.array(pen), np.array(dist)
base_p, base_d = run(ck["initial"])
out = {}
variants = {g: {s for s in syms if group(s) == g} for g in groups}
variants["all ik"] = set(syms)
for name, keys in variants.items():
    p, d = run(variant(keys))
    r = {"noiseless_penalty": mean_ci((p[:, 0] - base_p[:, 0]).tolist())["mean"],
         "noiseless_penalty_ci": [round(mean_ci((p[:, 0] - base_p[:, 0]).tolist())[k], 4) for k in ("ci_low", "ci_high")]}
    if K:
        dd = (d[:, 1:].mean(1) - base_d[:, 1:].mean(1)).tolist(); pp = (p[:, 1:].mean(1) - base_p[:, 1:].mean(1)).tolist()
        r["noisy_distance"] = [round(mean_ci(dd)[k], 4) for k in ("mean", "ci_low", "ci_high")]
        r["noisy_penalty"] = [round(mean_ci(pp)[k], 4) for k in ("mean", "ci_low", "ci_high")]
    out[name] = r; print(name, r, flush=True)
print(json.dumps({"base_noiseless_penalty": float(base_p[:, 0].mean()), "base_noisy_distance": float(base_d[:, 1:].mean()) if K else None, "variants": out}))
