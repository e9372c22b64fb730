"""The Poppy Ergo Jr's fingertip kinematics in numpy, double precision (read from the URDF).

The "short" pose method (:mod:`neurovm.sim.short_poses`) needs fingertip positions and
Jacobians in double precision many thousand times. PyBullet's link states carry about 1e-8 m
of rounding (too coarse for finite differences), so the chain is read from the URDF and
evaluated here; a test checks it against PyBullet's forward kinematics.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from neurovm.blocks.vocabulary import NUM_JOINTS
from neurovm.errors import NeurovmError
from neurovm.sim.geometry import checked_angles, urdf_text


@dataclass(frozen=True)
class _ChainJoint:
    """One joint on the path from the base to a fingertip (URDF semantics)."""

    xyz: np.ndarray  # [3] origin in the parent frame, m
    rotation: np.ndarray  # [3, 3] origin rpy as a matrix
    axis: np.ndarray | None  # [3] in the child frame; None for a fixed joint
    index: int  # position among m1..m6, -1 for a fixed joint


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


@functools.cache
def _fingertip_chains() -> tuple[tuple[_ChainJoint, ...], ...]:
    """For each fingertip link (fixed, moving), its joints from the base outwards."""
    robot = ET.fromstring(urdf_text())
    joints = robot.findall("joint")
    movable = [j.get("name") for j in joints if j.get("type") != "fixed"]  # m1..m6 in order
    by_child = {j.find("child").get("link"): j for j in joints}  # type: ignore[union-attr]
    base = robot.findall("link")[0].get("name")
    chains = []
    for tip in ("fixed_tip", "moving_tip"):
        path = []
        link = tip
        while link in by_child:
            joint = by_child[link]
            origin = joint.find("origin")
            axis = joint.find("axis")
            fixed = joint.get("type") == "fixed"
            path.append(
                _ChainJoint(
                    xyz=_floats(None if origin is None else origin.get("xyz"), "0 0 0"),
                    rotation=_rpy_matrix(
                        *_floats(None if origin is None else origin.get("rpy"), "0 0 0")
                    ),
                    axis=None
                    if fixed
                    else _floats(None if axis is None else axis.get("xyz"), "1 0 0"),
                    index=-1 if fixed else movable.index(joint.get("name")),
                )
            )
            link = joint.find("parent").get("link")  # type: ignore[union-attr]
        if link != base:
            raise NeurovmError(f"robot description: {tip} does not hang from the base link")
        chains.append(tuple(reversed(path)))
    return tuple(chains)


def _axis_rotation(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues: rotations by ``angles`` [n] about a unit ``axis`` [3], shape [n, 3, 3]."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def fingertip_kinematics(angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fingertip positions and their Jacobian for a batch of joint angles.

    Args:
        angles: m1..m6, shape [n, 6], radians.

    Returns:
        tips [n, 2, 3] (fixed tip, moving tip; link frames, as world.fingertip_positions)
        and jacobian [n, 6, 6]: d(tips.reshape(n, 6)) / d(angles), metres per radian.
    """
    q = np.atleast_2d(checked_angles(angles))  # (kin32 X8: [n, 7] dropped a column, [5] and
    # None failed on an index, NaN gave NaN fingertips)
    n = q.shape[0]
    tips = np.empty((n, 2, 3))
    jacobian = np.zeros((n, 6, NUM_JOINTS))
    for t, chain in enumerate(_fingertip_chains()):
        rotation = np.broadcast_to(np.eye(3), (n, 3, 3))
        position = np.zeros((n, 3))
        axes = []  # (joint index, world position [n, 3], world axis [n, 3])
        for joint in chain:
            position = position + rotation @ joint.xyz
            rotation = rotation @ joint.rotation
            if joint.axis is not None:
                axes.append((joint.index, position, rotation @ joint.axis))
                rotation = rotation @ _axis_rotation(joint.axis, q[:, joint.index])
        tips[:, t] = position
        for index, origin, axis in axes:
            jacobian[:, 3 * t : 3 * t + 3, index] = np.cross(axis, position - origin)
    return tips, jacobian


def solve_near(angles: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Newton from ``angles`` [n, 6] until the fingertips sit on ``targets`` [n, 2, 3]."""
    q = angles.copy()
    for _ in range(30):
        tips, jacobian = fingertip_kinematics(q)
        error = (targets - tips).reshape(-1, 6)
        if np.max(np.abs(error)) < 1e-12:
            break
        q = q + np.linalg.solve(jacobian, error[..., None])[..., 0]
    return q
