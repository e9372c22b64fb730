"""What did training change? Read a training checkpoint back in symbolic terms.

For every tuned connection, every key is recalled through the compiled W(0) and the tuned
W, and the two recalls are compared where a person can read them:

- a symbolic destination (``above``, ``to``, ``po`` ...): does the key still decode to the
  same symbol (``keys_decoding_differently``: another symbol, or none; or a symbol where it
  recalled none), and how clean is
  its recall: the margin, best minus second-best similarity after sigma (1 = a clean ±1
  pattern, near 0 a near tie). The margin is never negative: a key rewired cleanly to
  another symbol keeps a margin of 1 and is named among the keys decoding differently
  (expl31 X1: this said a margin below 0 would name another symbol)?
- ``ik`` (joint angles): how far each pose's joint vector moved (degrees), and where the
  gripper ends up instead (millimetres, by forward kinematics of the URDF; + z is up), the
  paper's Figure 12 in numbers.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from neurovm.blocks.vocabulary import MAX_HEIGHT
from neurovm.experiments.explain_symbolic import explain_associations
from neurovm.nvm.learning import sigma


def explain_checkpoint(path, top: int = 5) -> dict:
    """Per tuned connection of the checkpoint at ``path``: how far it moved, and what that
    means as symbols (keys decoding differently, margins) or as poses (``ik``)."""
    from neurovm.episode import compiled_restack
    from neurovm.experiments.checkpoint import load_checkpoint
    from neurovm.trace import checked_count

    if checked_count(top, "top", 1) > 100:  # the command line's 1..100 (fuzz16 A4: -3 cut)
        raise ValueError(f"top must be at most 100, got {top}")
    ckpt = load_checkpoint(path)
    bases = int(ckpt["config"]["bases"])
    compiled = compiled_restack(bases, MAX_HEIGHT, "pybullet")
    prog = compiled.program
    report: dict = {"checkpoint": str(path), "iterations": int(ckpt["iteration"]), "connections": {}}
    for name, tuned in ckpt["weights"].items():
        # this machine's compiled W(0), not the checkpoint's `initial`: that may be off by
        # the IK's tolerance (fuzz28 E3: a 0.01 shift was reported as training)
        w0 = compiled.weights[name].to(tuned.dtype).double()
        w1 = tuned.double()
        c = prog.connection(name)
        keys = compiled.codecs[c.src]
        x = torch.from_numpy(keys.patterns).T  # [N_src, S]
        entry = {
            "max_abs_change": float((w1 - w0).abs().max()),
            "relative_change": float((w1 - w0).norm() / max(w0.norm(), 1e-12)),
        }
        if prog.register(c.dst).real:
            entry.update(_explain_ik(keys.symbols, (w0 @ x).numpy(), (w1 @ x).numpy(), bases, top))
        else:
            dst = compiled.codecs[c.dst]
            s0, m0 = dst.decode_symbols(sigma(w0 @ x).numpy().T)  # one row per key
            s1, m1 = dst.decode_symbols(sigma(w1 @ x).numpy().T)
            bound = [i for i, s in enumerate(s0) if s is not None]
            # a key W(0) leaves unbound but the tuned W binds decodes differently (sym33 X5)
            changed = [keys.symbols[i] for i in range(len(s0)) if s1[i] != s0[i]]
            entry.update({
                "keys": len(bound),
                "keys_decoding_differently": changed,
                "min_margin_compiled": float(m0[bound].min()) if bound else None,
                "min_margin_tuned": float(m1[bound].min()) if bound else None,
                "mean_margin_tuned": float(m1[bound].mean()) if bound else None,
                "associations": explain_associations(w0, w1, keys, dst, top),
            })
        report["connections"][name] = entry
    return report


def _explain_ik(poses, j0: np.ndarray, j1: np.ndarray, bases: int, top: int) -> dict:
    """Joint-angle and gripper-position changes of every pose (j: [6, S])."""
    from neurovm.sim.world import World, fingertip_positions, set_joint_angles

    deg = np.degrees(np.abs(j1 - j0)).max(0)  # [S]
    moves = []
    with World(bases) as w:
        w.reset([[] for _ in range(bases)])
        for i, pose in enumerate(poses):
            pts = []
            for j in (j0, j1):
                set_joint_angles(w.robot, j[:, i], w.client)
                pts.append(fingertip_positions(w.robot, w.client).mean(0))
            d = (pts[1] - pts[0]) * 1000.0
            # + 0.0: a -0.004 mm of FK rounding is 0.0, not -0.0 (explain36 X1)
            moves.append((pose, float(deg[i]), [round(float(v), 2) + 0.0 for v in d]))
    moves.sort(key=lambda m: -math.hypot(*m[2]))
    dz = [m[2][2] for m in moves]
    return {
        "max_joint_change_deg": float(deg.max()),
        "mean_gripper_shift_mm": float(np.mean([math.hypot(*m[2]) for m in moves])),
        "mean_vertical_shift_mm": float(np.mean(dz)),
        "largest_gripper_shifts": [{"pose": p, "max_joint_change_deg": round(a, 3),
                                    "gripper_shift_mm_xyz": d} for p, a, d in moves[:top]],
    }
