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
