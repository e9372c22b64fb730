"""Outcomes on more than 7 bases: the paper's arc (1.57 rad whatever the number of bases)
against a wider arc that keeps neighbouring bases as far apart as on the paper's 7 (what
:func:`neurovm.sim.geometry.arc_angle` ships from 9 bases on).

For each base count, N random 7-block problems, the RVM's commands in PyBullet under both
arcs (each arc in a process of its own, with its own IK table), paired: mean symbolic
distance (eq. 10), episodes with any error, movement penalty, and the paired difference (wide - paper) with its 95 %
CI. Up to 7 bases the two arcs are the same number (1.57 rad), so 7 is a control. Prints JSON.

Usage: python benchmarks/wide_arc_outcomes.py [N] [BASES,...]   (default 60 7,8,9,10)

The "wide" arc here is the 7-base spacing for every count; the shipped rule uses it from 9.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from neurovm.experiments.bench_cli import arg, count, guard


def episodes(arc: str, n: int, counts: list[int]) -> dict:
    """Distances and penalties of the RVM's episodes under one arc (a process of its own:
    pose tables and compiled programs are cached per number of bases in a process)."""
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import solve
    from neurovm.sim import geometry, world

    def paper(num_bases: int) -> float:
        return geometry.ARC_ANGLE

    def seven_spacing(num_bases: int) -> float:
        return geometry.ARC_ANGLE * max(1.0, (num_bases - 1) / 6)

    # base_yaw reads geometry's, the IK cache key world's
    geometry.arc_angle = world.arc_angle = paper if arc == "paper" else seven_spacing
    got = {}
    for bases in counts:
        rng = np.random.default_rng(100 + bases)
        d, pen = [], []
        for _ in range(n):
            r, _ = solve(sample_problem(rng, 7, bases), machine="rvm", sim="pybullet")
            d.append(float(r.symbolic_distance))
            pen.append(float(r.movement_penalty))
        got[str(bases)] = {"angle": geometry.arc_angle(bases), "distance": d, "penalty": pen}
    return got


def main() -> None:
    from neurovm.experiments.stats import mean_ci

    if sys.argv[1:2] == ["--arc"]:  # the child: one arc
        arc, n, counts = sys.argv[2], int(sys.argv[3]), [int(x) for x in sys.argv[4].split(",")]
        print(json.dumps(episodes(arc, n, counts)))
        return
    n = count(arg(sys.argv, 1, "N", "60"), "N")
    spec = arg(sys.argv, 2, "BASES", "7,8,9,10")
    for part in spec.split(","):
        count(part, "each of BASES", 2)
    runs = {}
    for arc in ("paper", "wide"):
        child = subprocess.run([sys.executable, __file__, "--arc", arc, str(n), spec],
                               capture_output=True, text=True, check=True)
        runs[arc] = json.loads(child.stdout)
    out: dict = {"problems_per_count": n, "blocks": 7, "machine": "rvm"}
    for bases in spec.split(","):
        a, b = runs["paper"][bases], runs["wide"][bases]
        d0, d1, p0, p1 = a["distance"], b["distance"], a["penalty"], b["penalty"]
        out[f"bases_{bases}"] = {
            "arc_angle_rad": {"paper": a["angle"], "wide": b["angle"]},
            "mean_distance": {"paper": float(np.mean(d0)), "wide": float(np.mean(d1))},
            "episodes_with_errors": {"paper": int(np.sum(np.array(d0) > 0)),
                                     "wide": int(np.sum(np.array(d1) > 0))},
            "mean_penalty": {"paper": float(np.mean(p0)), "wide": float(np.mean(p1))},
            "distance_difference": mean_ci([y - x for x, y in zip(d0, d1)]),
            "penalty_difference": mean_ci([y - x for x, y in zip(p0, p1)]),
            "problems_worse": int(sum(y > x for x, y in zip(d0, d1))),
            "problems_better": int(sum(y < x for x, y in zip(d0, d1))),
        }
    with open("/proc/loadavg") as f:
        out["load"] = f.read().split()[:3]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
