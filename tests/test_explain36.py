"""explain36: what `neurovm explain` says about a checkpoint, against oracles of its own (the
weights read back with torch.load, recalls decoded by dot product, poses placed in PyBullet
by hand)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from clihelp import invoke, tuned_checkpoint


def _tip_positions(w: np.ndarray, patterns: np.ndarray) -> np.ndarray:
    """Midpoints of the two fingertips (m) of every pose ``W x`` [S, 3], in a PyBullet of
    its own: the URDF loaded bare, its non-fixed joints set in order."""
    import pybullet as p

    from neurovm.sim.geometry import urdf_path

    cl = p.connect(p.DIRECT)
    try:
        robot = p.loadURDF(str(urdf_path()), useFixedBase=True, physicsClientId=cl)
        joints = [p.getJointInfo(robot, i, physicsClientId=cl)
                  for i in range(p.getNumJoints(robot, physicsClientId=cl))]
        movable = [j[0] for j in joints if j[2] != p.JOINT_FIXED]
        tips = [j[0] for j in joints if j[12] in (b"fixed_tip", b"moving_tip")]
        out = []
        for angles in (w @ patterns.T).T:
            for i, a in zip(movable, angles):
                p.resetJointState(robot, i, float(a), 0.0, physicsClientId=cl)
            out.append(np.mean([p.getLinkState(robot, t, computeForwardKinematics=1,
                                               physicsClientId=cl)[4] for t in tips], axis=0))
        return np.array(out)
    finally:
        p.disconnect(cl)


def test_an_unmoved_pose_reads_as_unmoved(tmp_path) -> None:
    """X1: a pose training left where it was (a frozen ``tc*`` pose; here every pose but
    ``to1_1``, whose joint m1 turns by 0.1 rad) read "gripper moved (+0.00, -0.00, +0.00)
    mm": float32's rounding of the weights moves it by a micrometre's fraction, and "-0.00"
    reads as a shift the other way. Every coordinate printed must be the hand-placed shift
    to 0.01 mm, and one that rounds to 0 is +0.00 (as the traces show a real 0), in the
    text and in --json."""
    import torch

    from neurovm.episode import compiled_restack

    c = compiled_restack(3, 3, "pybullet")
    codec = c.codecs[c.program.connection("ik").src]
    w0 = c.weights["ik"].double()
    turn = torch.zeros(6, dtype=torch.float64)
    turn[0] = 0.1
    x = torch.from_numpy(codec.encode("to1_1")).double()
    path = tuned_checkpoint(tmp_path, {"ik": w0 + torch.outer(turn, x) / x.numel()}, ("ik",))
    w1 = torch.load(path, weights_only=True)["weights"]["ik"].double().numpy()
    w0f = w0.float().double().numpy()  # the compiled W(0) as the checkpoint holds it
    shift = (_tip_positions(w1, codec.patterns) - _tip_positions(w0f, codec.patterns)) * 1000
    want = dict(zip(codec.symbols, shift))
    assert np.linalg.norm(want["to1_1"]) > 5  # the turned pose moved, by mm
    # the others did not, but for rounding; some of it negative, or the test shows nothing
    assert any(0 > v > -0.005 for s, d in want.items() if s != "to1_1" for v in d)
    code, out, err = invoke("explain", str(path), "--top", "100")
    assert code == 0, err
    rows = re.findall(r"(\S+): gripper moved \(([^)]*)\) mm", out)
    assert len(rows) == len(codec.symbols)
    for pose, text in rows:
        got = text.split(", ")
        for g, v in zip(got, want[pose]):
            assert float(g) == pytest.approx(v, abs=0.0051), (pose, text)
            assert g != "-0.00", (pose, text)  # a real 0 is +0.00, as everywhere
    vertical = re.search(r"\(([-+]\d+\.\d\d) mm vertically\)", out).group(1)
    assert float(vertical) == pytest.approx(shift[:, 2].mean(), abs=0.0051)
    assert vertical != "-0.00"
    code, out, err = invoke("explain", str(path), "--top", "100", "--json")
    assert code == 0, err
    import json

    for m in json.loads(out)["connections"]["ik"]["largest_gripper_shifts"]:
        for g, v in zip(m["gripper_shift_mm_xyz"], want[m["pose"]]):
            assert g == pytest.approx(v, abs=0.0051)
            assert not (g == 0 and np.signbit(g)), m  # -0.0 in the JSON too


def test_the_readme_reading_of_the_fan_in_run_holds_for_its_checkpoint() -> None:
    """X2: README's reading of `neurovm explain` on the fan-in run of seed 0 said every
    margin stays within 0.4 % of 1 (`next`'s t0 -> t1 is at 1.009) and that `ik` moves the
    gripper 1-5 mm per pose (0.35 to 5.15 mm). The ranges it states must hold all the
    checkpoint's tuned margins (decoded here) and every pose's shift (placed here)."""
    import math
    from pathlib import Path

    import torch

    from neurovm.blocks.vocabulary import MAX_HEIGHT
    from neurovm.episode import compiled_restack
    from neurovm.nvm.codec import DECODE_THRESHOLD

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    read = readme[readme.index("Read: no key of any symbolic connection"):]
    read = " ".join(read[:read.index("(`benchmarks/tuned_attribution.py`")].split())
    if m := re.search(r"every margin stays between ([\d.]+) and ([\d.]+)", read):
        lo, hi = float(m.group(1)), float(m.group(2))
    else:
        pct = float(re.search(r"every margin stays within ([\d.]+) % of 1", read).group(1))
        lo, hi = 1 - pct / 100, 1 + pct / 100
    m = re.search(r"([\d.]+)–([\d.]+) mm of gripper motion per pose", read)
    mm_lo, mm_hi = float(m.group(1)), float(m.group(2))
    ck = torch.load(root / "benchmarks/results/tuning/vpg-fanin/repeat-0/checkpoint.pt",
                    weights_only=True)
    c = compiled_restack(int(ck["config"]["bases"]), MAX_HEIGHT, "pybullet")
    margins = []
    for name, w1 in ck["weights"].items():
        conn = c.program.connection(name)
        if c.program.register(conn.dst).real:
            continue
        src, dst = c.codecs[conn.src], c.codecs[conn.dst]
        for w, keep in ((c.weights[name].double().numpy(), None), (w1.double().numpy(), 1)):
            sims = dst.patterns @ (np.tanh(w @ src.patterns.T) / math.tanh(1)) / dst.size
            top2 = -np.sort(-sims, axis=0)[:2]
            if keep is None:
                bound = top2[0] > DECODE_THRESHOLD  # the keys W(0) binds
            else:
                margins += list((top2[0] - top2[1])[bound])
    assert lo <= min(margins) and max(margins) <= hi, (min(margins), max(margins), lo, hi)
    codec = c.codecs[c.program.connection("ik").src]
    w0 = c.weights["ik"].float().double().numpy()
    shift = np.linalg.norm(_tip_positions(ck["weights"]["ik"].double().numpy(), codec.patterns)
                           - _tip_positions(w0, codec.patterns), axis=1) * 1000
    assert mm_lo <= shift.min() + 0.005 and shift.max() - 0.005 <= mm_hi, (shift.min(),
                                                                            shift.max())
