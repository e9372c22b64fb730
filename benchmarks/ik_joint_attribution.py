"""Which joint of the tuned closed-gripper poses carries the noiseless cost, and which the gain?

For a training checkpoint, takes the tuned weights and puts one joint (m1..m6) of the
closed-gripper poses (`tc*`, every level) back to its compiled angle, every other joint and
pose tuned: W_ik[j] <- W_ik[j] - ((W_ik - W_ik(0))[j]) P, P the projection onto the closed
poses' codes (:func:`neurovm.experiments.tuning.key_projection`), so the other poses' recalls
are untouched. Runs the training's held-out problems (noiseless, and K noisy episodes each
with the held-out check's noise) for W(0), the tuned weights and each variant, and prints per
variant the paired differences against W(0) (95 % t interval over problems): noiseless
movement penalty, noisy symbolic distance and noisy penalty. A joint whose restoring removes
the noiseless cost but keeps the noisy gain would be one to freeze in training.

    PYTHONPATH=src python benchmarks/ik_joint_attribution.py CHECKPOINT PROBLEMS [K [VARIANTS]] > out.json

VARIANTS: a comma-separated choice of "all tuned", "tc* mJ compiled" (J = 1..6), "tc* m2+m6
compiled", "tc* all joints compiled" (default: all of them).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

from neurovm.experiments.bench_cli import UsageError, guard
from neurovm.experiments.tuning import key_projection
from neurovm.sim.world import World

_spec = importlib.util.spec_from_file_location(
    "ik_group_attribution", Path(__file__).with_name("ik_group_attribution.py"))
_groups = importlib.util.module_from_spec(_spec)  # type: ignore[arg-type]
_spec.loader.exec_module(_groups)  # type: ignore[union-attr]
episodes, ci = _groups.episodes, _groups.ci


def main() -> None:
    ck, noisy, codec, w0, w1, probs = _groups.setup(sys.argv)
    cfg, initial = ck["config"], ck["initial"]
    bases, problems = int(cfg["bases"]), len(probs)
    closed = [i for i, s in enumerate(codec.symbols) if s.startswith("tc")]
    proj = key_projection(codec.patterns, closed)
    world = World(bases)
    eps = float(cfg["epsilon"])
    with open("/proc/loadavg") as f:
        load = f.read().split()[:3]
    base_p, base_d = episodes(world, probs, initial, noisy, eps)
    variants = {"all tuned": None, **{f"tc* m{j + 1} compiled": (j,) for j in range(6)},
                "tc* m2+m6 compiled": (1, 5), "tc* all joints compiled": tuple(range(6))}
    if len(sys.argv) > 4:  # a comma-separated choice of the variants above
        unknown = [k for k in sys.argv[4].split(",") if k not in variants]
        if unknown:
            raise UsageError(f"unknown variant {unknown[0]!r}: choose from {', '.join(variants)}")
        variants = {k: variants[k] for k in sys.argv[4].split(",")}
    out = {}
    for name, joints in variants.items():
        ik = w1.clone()
        for j in joints or ():
            ik[j] = w1[j] - (w1 - w0)[j] @ proj
        weights = {**ck["weights"], "ik": ik.to(initial["ik"].dtype)}
        p, d = episodes(world, probs, {**initial, **weights}, noisy, eps)
        r = {"noiseless_penalty": ci(p[:, 0] - base_p[:, 0]),
             "noiseless_distance": ci(d[:, 0] - base_d[:, 0])}
        if noisy:
            r["noisy_distance"] = ci(d[:, 1:].mean(1) - base_d[:, 1:].mean(1))
            r["noisy_penalty"] = ci(p[:, 1:].mean(1) - base_p[:, 1:].mean(1))
            r["noisy_reward"] = ci(-(d[:, 1:] + p[:, 1:]).mean(1) + (base_d[:, 1:] + base_p[:, 1:]).mean(1))
        out[name] = r
        print(name, r, file=sys.stderr, flush=True)
    print(json.dumps({"checkpoint": sys.argv[1], "problems": problems, "noisy": noisy,
                      "load_at_start": load,
                      "base_noiseless_penalty": float(base_p[:, 0].mean()),
                      "base_noisy_distance": float(base_d[:, 1:].mean()) if noisy else None,
                      "variants": out}, indent=1))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
