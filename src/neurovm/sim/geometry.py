"""Where things are (paper §3.1, reference-facts §1): the tower bases, cubes and grip
targets on the arc, and the Poppy Ergo Jr's description (URDF, joints, fingertips).

All lengths in metres and angles in radians: base k of ``num_bases`` sits on an arc at angle
``theta_k = (pi - alpha)/2 + alpha*k/(num_bases-1)``, position ``(r cos theta_k, r sin
theta_k, 0)`` with ``r = -0.16`` (in front of the robot, which faces -y) and yaw ``theta_k``;
``alpha = 1.57`` for up to 8 bases, wider beyond (:func:`arc_angle`).
"""

from __future__ import annotations

import importlib.resources
import math
import numbers
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from neurovm.blocks.vocabulary import MAX_HEIGHT, NUM_JOINTS, NUM_LEVELS
from neurovm.errors import NeurovmError, show
from neurovm.limits import MAX_BASES
from neurovm.sim._pybullet import pb

CUBE_SIDE = 0.02  # m
CUBE_PITCH = 0.0201  # m, vertical spacing of placed cubes (a hair of air between them)
ARC_RADIUS = -0.16  # m (negative: the arc lies on the robot's -y side)
ARC_ANGLE = 1.57  # rad, alpha: the angle the bases span
# NUM_LEVELS (h = 0..3; h = 3 is the perch above a full tower), MAX_HEIGHT (cubes per tower
# at most) and NUM_JOINTS (m1..m6) come from neurovm.blocks.vocabulary
GRIP_LEVEL_Z0 = 0.01  # m, fingertip height at level 0 (a cube's centre)
GRIP_LEVEL_PITCH = 0.02  # m, fingertip height step per level
OPEN_DELTA = 0.02  # m, fingertip offset from the grip point, gripper open
CLOSED_DELTA = 0.01  # m, same, gripper closed

MOVABLE_JOINTS = (0, 1, 2, 3, 4, 6)  # PyBullet joint indices of m1..m5, m6
FINGERTIP_LINKS = (5, 7)  # fixed_tip, moving_tip

# --------------------------------------------------------------------------- geometry


def arc_angle(num_bases: int) -> float:
    """alpha, the angle the bases span: the paper's 1.57 rad up to 8 bases; from 9, wider,
    so that neighbouring bases stand as far apart as the paper's 7 (4.2 cm centre to
    centre). On the paper's arc 9 and 10 bases stand 3.1 and 2.8 cm apart, about the open
    gripper's reach (2 cm either side of a cube's centre), and the RVM's 7-block episodes
    ended wrong in 11 and 49 of 60 random problems; on the wider arc in 4 and 2, and no
    problem ended worse (``benchmarks/wide_arc_outcomes.py``). 8 bases (3.6 cm) keep the
    paper's arc: there the wider one changed no distance but raised the movement penalty."""
    num_bases = _checked_num_bases(num_bases)  # (kin32 X1: "9" failed in a comparison)
    if num_bases <= 8:
        return ARC_ANGLE
    return ARC_ANGLE * (num_bases - 1) / 6


def _checked_num_bases(num_bases: object) -> int:
    # (sim30 A6: None, "7" and 7.0 failed in arithmetic or range())
    if isinstance(num_bases, bool) or not isinstance(num_bases, numbers.Integral):
        raise TypeError(f"num_bases must be an integer, got {num_bases!r:.40}")
    if num_bases < 2:
        raise NeurovmError(f"num_bases must be at least 2, got {num_bases}")
    if num_bases > MAX_BASES:  # (kin32 X1: 10**9 bases ran out of memory building the arc)
        raise NeurovmError(f"num_bases must be at most {MAX_BASES}, got {num_bases}")
    return int(num_bases)


def _checked_level(h: object, levels: int) -> int:
    """A level argument: an integer from 0 to ``levels - 1`` (kin32 X1: 99 gave a target
    2 m up, -1 one under the ground, 1.5 one between levels, "1" numpy's error)."""
    if isinstance(h, bool) or not isinstance(h, numbers.Integral):
        raise TypeError(f"level h must be an integer, got {h!r:.40}")
    if not 0 <= h < levels:
        raise ValueError(f"level h must be from 0 to {levels - 1}, got {h}")
    return int(h)


def base_yaw(k: int, num_bases: int) -> float:
    """theta_k, the angle (and the cube yaw) of base k, in radians."""
    num_bases = _checked_num_bases(num_bases)
    if isinstance(k, bool) or not isinstance(k, numbers.Integral):  # (sim30 A6: "0" failed
        raise TypeError(f"base k must be an integer, got {k!r:.40}")  # in numpy, 1.5 ran)
    if not 0 <= k < num_bases:  # (sim30 A6: -1 and num_bases gave bases off the arc)
        raise ValueError(f"base k must be from 0 to {num_bases - 1}, got {k}")
    alpha = arc_angle(num_bases)
    return (math.pi - alpha) / 2 + alpha * k / (num_bases - 1)


def base_position(k: int, num_bases: int) -> np.ndarray:
    """(x, y, 0) of base k, shape [3], metres."""
    theta = base_yaw(k, num_bases)
    return np.array([ARC_RADIUS * math.cos(theta), ARC_RADIUS * math.sin(theta), 0.0])


def base_positions(num_bases: int) -> np.ndarray:
    """All bases, shape [num_bases, 3]."""
    num_bases = _checked_num_bases(num_bases)  # (sim30 A6: 0 said "need at least one array")
    return np.stack([base_position(k, num_bases) for k in range(num_bases)])


def cube_position(k: int, h: int, num_bases: int) -> np.ndarray:
    """Where a cube placed at level h (0 to MAX_HEIGHT - 1) of base k starts (its centre),
    shape [3]."""
    h = _checked_level(h, MAX_HEIGHT)
    return base_position(k, num_bases) + np.array([0.0, 0.0, CUBE_SIDE / 2 + h * CUBE_PITCH])


def fingertip_targets(k: int, h: int, delta: float, num_bases: int) -> np.ndarray:
    """The two fingertip targets of a grip at level h of base k, shape [2, 3].

    Row 0 is for the fixed tip (link 5), row 1 for the moving tip (link 7): ``-delta`` and
    ``+delta`` along the base's local y axis around ``(x_k, y_k, 0.01 + 0.02 h)``. This way
    round the jaws open the natural way (m6 turns by about +0.13 rad to open and -0.16 rad to
    close from rest); the other assignment is also reachable, but only with the moving finger
    swung right through the fixed one (m6 near -1 rad), which cannot grip a cube.
    ``h`` is 0 to NUM_LEVELS - 1 (the perch), ``delta`` a length > 0 in metres.
    """
    h = _checked_level(h, NUM_LEVELS)
    if isinstance(delta, (bool, np.bool_)) or not isinstance(delta, numbers.Real):
        raise TypeError(f"delta must be a length in metres, got {delta!r:.40}")
    if not (math.isfinite(delta) and delta > 0):  # (kin32 X1: NaN gave NaN targets, a
        raise ValueError(f"delta must be a finite length > 0, got {delta!r:.40}")  # negative
    theta = base_yaw(k, num_bases)  # one swapped the fingers)
    centre = base_position(k, num_bases)
    centre[2] = GRIP_LEVEL_Z0 + GRIP_LEVEL_PITCH * h
    local_y = np.array([-math.sin(theta), math.cos(theta), 0.0])
    return np.stack([centre - delta * local_y, centre + delta * local_y])


# --------------------------------------------------------------------------- the robot model

_URDF_RESOURCE = importlib.resources.files("neurovm.sim") / "assets" / "poppy_ergo_jr.urdf"


def urdf_text() -> str:
    """The robot description, as text (it keys the IK cache)."""
    return _URDF_RESOURCE.read_text(encoding="utf-8")


def urdf_path() -> Path:
    """Absolute path of the robot description (the package is installed as files)."""
    path = Path(str(_URDF_RESOURCE))
    if not path.is_file():
        raise NeurovmError(f"robot description missing: {path}; reinstall neurovm")
    return path


def load_robot(client: int) -> int:
    """Load the Poppy Ergo Jr at the origin, base fixed, into ``client``; its body id.

    URDF_USE_INERTIA_FROM_FILE: take the inertias written in the URDF (see its comment)
    rather than PyBullet's estimate from the collision shapes.
    """
    return pb.loadURDF(
        str(urdf_path()),
        basePosition=(0.0, 0.0, 0.0),
        useFixedBase=True,
        flags=pb.URDF_USE_INERTIA_FROM_FILE,
        physicsClientId=client,
    )


def checked_angles(angles: object, name: str = "angles") -> np.ndarray:
    """``angles`` as float64, if it is m1..m6 (shape [6], or [n, 6] rows of them) of finite
    radians; else a one-line TypeError or ValueError naming it (kin32 X8)."""
    try:
        raw = None if isinstance(angles, (str, bytes)) else np.asarray(angles)
    except ValueError:  # ragged
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be joint angles m1..m6 in radians (numbers), got "
                        f"{show(angles)}")
    if raw.shape[-1:] != (NUM_JOINTS,) or raw.ndim > 2 or not np.isfinite(raw).all():
        raise ValueError(f"{name} must be {NUM_JOINTS} finite joint angles (m1..m6) in "
                         f"radians, got {show(angles)}")
    return raw.astype(float)


def set_joint_angles(robot: int, angles: Sequence[float], client: int) -> None:
    """Teleport the six joints to ``angles`` with zero velocity (no physics)."""
    angles = checked_angles(angles)  # (kin32 X8: one angle set m1 alone, eight dropped two,
    if angles.ndim != 1:  # NaN made every joint NaN)
        raise ValueError(f"angles must be {NUM_JOINTS} joint angles, got shape {angles.shape}")
    for index, angle in zip(MOVABLE_JOINTS, angles):
        pb.resetJointState(robot, index, float(angle), 0.0, physicsClientId=client)


def fingertip_positions(robot: int, client: int, *, forward_kinematics: bool = True) -> np.ndarray:
    """World positions of the two fingertip link frames, shape [2, 3]."""
    states = pb.getLinkStates(
        robot,
        FINGERTIP_LINKS,
        computeForwardKinematics=int(forward_kinematics),
        physicsClientId=client,
    )
    return np.array([states[0][4], states[1][4]])  # [4]: URDF link frame, not the COM
