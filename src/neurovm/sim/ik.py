"""The pose table (the `ik` memory): joint angles for every gripper pose symbol.

For each base k and level h in 0..3 there are two poses: ``to{k}_{h}`` (gripper open,
fingertips at +-0.02 m along the base's local y axis around the grip point) and
``tc{k}_{h}`` (closed, +-0.01 m); plus ``rest`` (all joints 0). The table is solved once
per pose method, checked by PyBullet's forward kinematics, and cached on disk.

Pose methods (:data:`POSE_METHODS`):

- ``"exact"`` (the default): each pose is solved on its own with PyBullet's
  ``calculateInverseKinematics2`` on both fingertip links at once, to about 1e-7 m.
- ``"short"``: every fingertip within :data:`SHORT_TOLERANCE` (under 1 mm)
  of its target, the poses chosen so that the motions the restacking program makes
  between them are short in joint space. See :func:`shorten_poses` for why that pays.

Solver choice: PyBullet's damped least squares with its default damping (0.1) stalls a few
millimetres short of these targets however many iterations it is given (measured: 2-9 mm
after 1000 iterations). With damping 1e-3 it converges to about 1e-8 m in a few rounds.
Each round is one 1000-iteration call started from the previous round's answer; the
first round starts from the rest pose, so every pose lies on the same branch (m2..m6 do
not depend on k; m1 just turns with the base).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from neurovm.atomic import write_text
from neurovm.blocks.vocabulary import (
    DEFAULT_BASES,
    NUM_JOINTS,
    NUM_LEVELS,
    REST,
    location_symbol,
    pose_symbol,
)
from neurovm.blocks.vocabulary import pose_symbols as grip_poses
from neurovm.errors import NeurovmError
from neurovm.sim import world as w

IK_ITERATIONS = 1000  # per calculateInverseKinematics2 call
IK_DAMPING = 1e-3  # joint damping of the least-squares step
IK_ROUNDS = 20  # calls at most per pose
IK_RESIDUAL = 1e-7  # m, stop refining a pose once both fingertips are this close
IK_CACHE_VERSION = 2  # bump when a solver changes meaning

POSE_METHODS = ("exact", "short")
# "short" cuts physics steps per episode by 22-23 % with the same symbolic distances on 500
# problems, but raises the movement penalty by 13 % (benchmarks/results/
# pose_outcomes_exact_vs_short_centred.json); issue 11 asks for outcomes the same or better,
# so the default stays "exact" until that is fixed or accepted.
DEFAULT_POSE_METHOD = "exact"
SHORT_TOLERANCE = 0.9e-3  # m, how far a "short" pose may leave each fingertip from its target
# Relative weight of the motions into and out of a grip at level 0, 1, 2 in the cost that
# "short" minimises: about how often the restacking program grips at each level (measured
# on random 3..7-block problems: ground moves dominate, level 2 is rare).
SHORT_LEVEL_WEIGHTS = (2.0, 1.5, 0.5)
# Closed poses may not leave a fingertip further out than its target: the fingers are
# commanded 1.5 mm into the cube's faces (their boxes are 3 mm thick). A precaution, not
# measured on its own: the failures of the unconstrained shortening came from the lag at
# the perch (see shorten_poses), and scripted moves failed as often with it as without.
SHORT_KEEP_SQUEEZE = True
# The perch poses' fingertips at least this much above their targets (m): see shorten_poses.
# On 500 problems: 0.6 mm still lost 4 (RVM) / 1 (NVM) problems; 0.85 mm lost none.
SHORT_PERCH_RAISE = 0.85e-3
# Closed poses keep the fingertips' midpoint on the grip point (see shorten_poses).
SHORT_CENTRED_GRIP = True
SHORT_MAX_ITERATIONS = 600  # projected-gradient steps at most
SHORT_RELATIVE_GAIN = 1e-5  # stop once 100 steps shorten the motions by less than this

__all__ = ["REST", "location_symbol", "pose_symbol", "pose_symbols", "pose_table",
           "pose_table_report"]

# --------------------------------------------------------------------------- symbols


def pose_symbols(num_bases: int = DEFAULT_BASES) -> list[str]:
    """Every pose symbol: for each base, for each level, open then closed; then ``rest``."""
    return [*grip_poses(num_bases, NUM_LEVELS - 1), REST]


def pose_targets(symbol: str, num_bases: int = DEFAULT_BASES) -> np.ndarray:
    """The two fingertip targets (fixed tip, moving tip) of a pose symbol, shape [2, 3]."""
    try:
        kind, rest = symbol[:2], symbol[2:]
        k_text, h_text = rest.split("_")
        k, h = int(k_text), int(h_text)
        if kind not in ("to", "tc") or not (0 <= k < num_bases and 0 <= h < NUM_LEVELS):
            raise ValueError
    except ValueError:
        raise NeurovmError(
            f"not a pose symbol with targets: {symbol!r} (expected to{{k}}_{{h}} or "
            f"tc{{k}}_{{h}}, k < {num_bases}, h < {NUM_LEVELS})"
        ) from None
    delta = w.CLOSED_DELTA if kind == "tc" else w.OPEN_DELTA
    return w.fingertip_targets(k, h, delta, num_bases)


# --------------------------------------------------------------------------- solving


def _wrap(angles: np.ndarray) -> np.ndarray:
    """Angles into [-pi, pi]: the joints are continuous, and this is the shortest way round."""
    return np.array([math.remainder(float(a), 2 * math.pi) for a in angles])


def _fingertip_error(robot: int, client: int, angles: np.ndarray, targets: np.ndarray) -> float:
    w.set_joint_angles(robot, angles, client)
    tips = w.fingertip_positions(robot, client)
    return float(np.max(np.linalg.norm(tips - targets, axis=1)))


def solve_pose(robot: int, client: int, targets: np.ndarray) -> tuple[np.ndarray, float]:
    """Joint angles putting the fingertips on ``targets`` [2, 3]; and the worst error (m)."""
    angles = np.zeros(NUM_JOINTS)
    error = _fingertip_error(robot, client, angles, targets)
    for _ in range(IK_ROUNDS):
        solution = pb.calculateInverseKinematics2(
            robot,
            list(w.FINGERTIP_LINKS),
            targets.tolist(),
            jointDamping=[IK_DAMPING] * NUM_JOINTS,
            maxNumIterations=IK_ITERATIONS,
            residualThreshold=IK_RESIDUAL * 1e-3,
            physicsClientId=client,
        )
        angles = np.asarray(solution, dtype=float)  # [6]: the movable joints in order
        error = _fingertip_error(robot, client, angles, targets)
        if error < IK_RESIDUAL:
            break
    angles = _wrap(angles)
    return angles, _fingertip_error(robot, client, angles, targets)


# --------------------------------------------------------------------------- kinematics in numpy
#
# The "short" method needs fingertip positions and Jacobians in double precision many
# thousand times. PyBullet's link states carry about 1e-8 m of rounding (too coarse for
# finite differences), so the chain is read from the URDF and evaluated here; a test checks
# it against PyBullet's forward kinematics.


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
    robot = ET.fromstring(w.urdf_text())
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
    q = np.atleast_2d(np.asarray(angles, dtype=float))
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


def _solve_near(angles: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Newton from ``angles`` [n, 6] until the fingertips sit on ``targets`` [n, 2, 3]."""
    q = angles.copy()
    for _ in range(30):
        tips, jacobian = fingertip_kinematics(q)
        error = (targets - tips).reshape(-1, 6)
        if np.max(np.abs(error)) < 1e-12:
            break
        q = q + np.linalg.solve(jacobian, error[..., None])[..., 0]
    return q


# --------------------------------------------------------------------------- short motions

# The eight poses of one base in the order the shortening works on: to_0..to_3, tc_0..tc_3.
_TEMPLATE_LEVELS = tuple(range(NUM_LEVELS))
_PERCH = NUM_LEVELS - 1


def _template_symbols(k: int) -> list[str]:
    return [pose_symbol(k, h, closed=closed) for closed in (False, True) for h in _TEMPLATE_LEVELS]


def motion_edges() -> list[tuple[int, int, float]]:
    """The motions of one grip, as (pose, pose, weight) over the template order.

    The program's ``move`` makes, at each end, po -> to -> tc -> pc (pick) or the reverse
    (place): perch open to level h open, open to closed, level h closed to perch closed.
    """
    edges = []
    for h, weight in enumerate(SHORT_LEVEL_WEIGHTS):
        open_h, closed_h = h, NUM_LEVELS + h
        edges += [
            (_PERCH, open_h, weight),
            (open_h, closed_h, weight),
            (closed_h, NUM_LEVELS + _PERCH, weight),
        ]
    return edges


def motion_cost(poses: np.ndarray) -> float:
    """Weighted sum of joint-space lengths (radians) of the motion_edges, poses [8, 6]."""
    return float(sum(wt * np.linalg.norm(poses[a] - poses[b]) for a, b, wt in motion_edges()))


def _motion_cost_gradient(poses: np.ndarray) -> np.ndarray:
    gradient = np.zeros_like(poses)
    for a, b, weight in motion_edges():
        d = poses[a] - poses[b]
        unit = weight * d / max(float(np.linalg.norm(d)), 1e-12)
        gradient[a] += unit
        gradient[b] -= unit
    return gradient


def _feasible(
    offsets: np.ndarray, radius: float, outward: np.ndarray, floor: np.ndarray
) -> np.ndarray:
    """A feasible point near fingertip offsets [..., 3] in
    {o : o . outward <= 0, o_z >= floor, |o| <= radius}.

    ``outward`` [..., 3] is a unit vector along which a fingertip must not move (zero where
    it may); ``floor`` [...] the lowest z offset allowed (-inf for none, else at most
    ``radius``). The outward part is clipped, z raised to the floor, and the result shrunk
    into the ball, keeping z on the floor if shrinking would take it below.
    """
    excess = np.maximum(np.sum(offsets * outward, axis=-1, keepdims=True), 0.0)
    o = offsets - excess * outward
    o[..., 2] = np.maximum(o[..., 2], floor)
    norms = np.linalg.norm(o, axis=-1, keepdims=True)
    shrunk = o * np.minimum(1.0, radius / np.maximum(norms, 1e-300))
    low = shrunk[..., 2] < floor  # shrinking went below the floor: stay on the circle z = floor
    if np.any(low):
        z = np.broadcast_to(floor, low.shape)[low]
        flat = o[low].copy()
        flat[:, 2] = 0.0
        room = np.sqrt(np.maximum(radius**2 - z**2, 0.0))
        scale = np.minimum(1.0, room / np.maximum(np.linalg.norm(flat, axis=-1), 1e-300))
        flat *= scale[:, None]
        flat[:, 2] = z
        shrunk[low] = flat
    return shrunk


def _centred(
    offsets: np.ndarray, radius: float, outward: np.ndarray, lift: np.ndarray
) -> np.ndarray:
    """Offsets [n, 2, 3] of closed poses made to hold the cube centred: the two fingertips'
    midpoint at ``lift`` [n] above the grip point, the rest (a, -a) split evenly, with
    a . outward <= 0 and both |midpoint +- a| <= radius (a shrunk to fit)."""
    middle = np.zeros_like(offsets[:, 0])
    middle[:, 2] = lift
    half = (offsets[:, 0] - offsets[:, 1]) / 2  # [n, 3]
    u = outward[:, 0]
    half = half - np.maximum(np.sum(half * u, axis=-1, keepdims=True), 0.0) * u
    # |m +- s a|^2 = |m|^2 + s^2 |a|^2 +- 2 s m.a <= r^2: the largest s in [0, 1] that fits
    aa = np.sum(half * half, axis=-1)
    ma = np.abs(np.sum(middle * half, axis=-1))
    room = radius**2 - lift**2
    scale = np.where(aa > 0, (-ma + np.sqrt(ma**2 + aa * room)) / np.maximum(aa, 1e-300), 1.0)
    half = half * np.clip(scale, 0.0, 1.0)[:, None]
    return np.stack([middle + half, middle - half], axis=1)


def _feasible_poses(
    offsets: np.ndarray, radius: float, outward: np.ndarray, floor: np.ndarray, centred: np.ndarray
) -> np.ndarray:
    """:func:`_feasible` per fingertip, then :func:`_centred` for the poses marked
    ``centred`` [8] (their lift: the floor where one is set, else 0)."""
    result = _feasible(offsets, radius, outward, floor)
    if np.any(centred):
        lift = np.where(np.isfinite(floor[centred, 0]), np.maximum(floor[centred, 0], 0.0), 0.0)
        result[centred] = _centred(result[centred], radius, outward[centred], lift)
    return result


def shorten_poses(
    exact: np.ndarray,
    targets: np.ndarray,
    tolerance: float = SHORT_TOLERANCE,
    outward: np.ndarray | None = None,
    floor: np.ndarray | None = None,
    centred: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Move the eight poses of one base within ``tolerance`` of their targets so that the
    program's motions between them (:func:`motion_edges`) get short.

    Why it pays: with m6 fixed by the jaw width, m1..m5 have exactly as many degrees of
    freedom as the five remaining fingertip constraints, so an exact pose is isolated, and at
    these poses the arm is close to singular (m1 and m4 turn nearly the same way; the
    smallest singular value of the fingertip Jacobian is about 1.4 mm per radian). Exact
    closed and open poses therefore differ by 0.6-1.5 rad, mostly m1 against m4, to move the
    fixed fingertip 1 cm. Letting each fingertip sit anywhere within ``tolerance`` of its
    target frees that near-singular direction: open and closed then differ mostly in m6,
    and the vertical motions shrink too.

    What it must not break (measured with benchmarks/pose_outcomes.py on 500 problems):
    shorter joint paths at the same joint speed are faster in Cartesian space, and the
    joints lag their command by about 4 steps of motion (position gain 0.25, target
    velocity 0), so a lift into the perch ends a few millimetres lower than before, and the
    transfer after it sweeps the fingers or the carried cube through the top of a full
    tower (2 mm of clearance at the perch). The unconstrained shortening lost 5 of 500
    problems that way. Hence ``floor``: the perch poses are raised. And a closed pose whose
    fingertips' midpoint is off the cube's centre carries the cube off the gripper point,
    which eq. 11 charges on every step (``centred``).

    Method: each pose is the exact solution for its targets moved by offsets, one per
    fingertip, of length at most ``tolerance``. The offsets are found by accelerated
    projected gradient descent (FISTA, with a backtracking step and a momentum restart
    whenever the cost rises); the gradient reaches them through the inverse Jacobian.
    Deterministic.

    Args:
        exact: exact poses [8, 6] in template order (to_0..to_3, tc_0..tc_3), one base.
        targets: their fingertip targets [8, 2, 3].
        tolerance: the largest distance of a fingertip from its target, m.
        outward: [8, 2, 3] unit vectors along which a fingertip must not move (zero rows:
            free), e.g. away from the cube for the closed poses, so the grip's squeeze is
            kept; None for no such constraint.
        floor: [8, 2] the lowest z offset allowed per fingertip (-inf: none), e.g. to keep
            the perch poses above their nominal height; None for no floor.
        centred: [8] bool, poses whose fingertips' midpoint must stay on the grip point
            (lifted to the floor where one is set): a closed gripper then holds the cube
            where the gripper point is, so carrying it costs no movement penalty beyond
            the first build's. None: no pose.

    Returns:
        poses [8, 6] and the offsets [8, 2, 3] they realise (tips = targets + offsets).
    """

    def offset_gradient(poses: np.ndarray) -> np.ndarray:
        _, jacobian = fingertip_kinematics(poses)
        dcost_dq = _motion_cost_gradient(poses)[..., None]  # [8, 6, 1]
        return np.linalg.solve(np.transpose(jacobian, (0, 2, 1)), dcost_dq)[..., 0].reshape(
            targets.shape
        )

    outward = np.zeros_like(targets) if outward is None else outward
    floor = np.full(targets.shape[:-1], -np.inf) if floor is None else floor
    centred = np.zeros(targets.shape[0], dtype=bool) if centred is None else centred
    offsets, poses = np.zeros_like(targets), exact.copy()
    cost = motion_cost(poses)
    ahead, ahead_poses = offsets, poses  # the extrapolated point of the momentum step
    step, momentum = 1e-4, 1.0  # m of offset per unit gradient; FISTA's t_k
    history = [cost]
    for _ in range(SHORT_MAX_ITERATIONS):
        gradient = offset_gradient(ahead_poses)
        ahead_cost = motion_cost(ahead_poses)
        while True:  # backtrack until the step beats the gradient's quadratic model
            trial = _feasible_poses(ahead - step * gradient, tolerance, outward, floor, centred)
            trial_poses = _solve_near(ahead_poses, targets + trial)
            trial_cost = motion_cost(trial_poses)
            d = trial - ahead
            model = ahead_cost + np.sum(gradient * d) + np.sum(d * d) / (2 * step)
            if trial_cost <= model or step < 1e-14:
                break
            step *= 0.5
        if trial_cost >= cost:  # the momentum overshot: restart from the best point
            momentum, ahead, ahead_poses = 1.0, offsets, poses
            if np.array_equal(trial, offsets):
                break
            continue
        next_momentum = (1 + math.sqrt(1 + 4 * momentum**2)) / 2
        ahead = _feasible_poses(
            trial + (momentum - 1) / next_momentum * (trial - offsets),
            tolerance,
            outward,
            floor,
            centred,
        )
        ahead_poses = _solve_near(trial_poses, targets + ahead)
        offsets, poses, cost, momentum = trial, trial_poses, trial_cost, next_momentum
        step *= 1.2
        history.append(cost)
        if len(history) > 100 and history[-101] - cost < SHORT_RELATIVE_GAIN * cost:
            break
    return poses, offsets


def _checked_method(method: str) -> str:
    if method not in POSE_METHODS:
        raise NeurovmError(
            f"unknown pose method {method!r}: choose one of {', '.join(POSE_METHODS)}"
        )
    return method


def _grip_outward(symbols: list[str], targets: np.ndarray) -> np.ndarray:
    """Unit vectors from the grip point out through each fingertip, for the closed poses
    when SHORT_KEEP_SQUEEZE (zero elsewhere), shape [len(symbols), 2, 3]."""
    outward = np.zeros_like(targets)
    for i, symbol in enumerate(symbols):
        if SHORT_KEEP_SQUEEZE and symbol.startswith("tc"):
            away = targets[i] - targets[i].mean(axis=0)  # [2, 3]
            outward[i] = away / np.linalg.norm(away, axis=-1, keepdims=True)
    return outward


def _short_table(robot: int, client: int, num_bases: int) -> dict[str, np.ndarray]:
    """The "short" poses: one base shortened, the others the same arm turned by m1.

    Every base is the first one turned about the z axis through m1 (position, yaw and
    fingertip targets all rotate by theta_k - theta_0), so one set of eight poses serves all.
    """
    symbols = _template_symbols(0)
    targets = np.stack([pose_targets(symbol, num_bases) for symbol in symbols])  # [8, 2, 3]
    exact = np.stack([solve_pose(robot, client, t)[0] for t in targets])  # [8, 6]
    exact = _solve_near(exact, targets)  # to 1e-12 m in double precision
    floor = np.full(targets.shape[:-1], -np.inf)
    floor[[_PERCH, NUM_LEVELS + _PERCH]] = SHORT_PERCH_RAISE
    centred = np.array([SHORT_CENTRED_GRIP and symbol.startswith("tc") for symbol in symbols])
    poses, _ = shorten_poses(
        exact, targets, outward=_grip_outward(symbols, targets), floor=floor, centred=centred
    )
    table = {}
    for k in range(num_bases):
        turn = w.base_yaw(k, num_bases) - w.base_yaw(0, num_bases)
        for symbol, angles in zip(_template_symbols(k), poses):
            turned = angles.copy()
            turned[0] += turn
            table[symbol] = _wrap(turned)
    return table


def compute_pose_table(
    num_bases: int = DEFAULT_BASES, method: str = DEFAULT_POSE_METHOD
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Solve every pose (no cache): symbol -> angles [6], and symbol -> fingertip error (m).

    The errors are measured with PyBullet's forward kinematics, independently of the
    numpy kinematics the "short" method optimises with.
    """
    _checked_method(method)
    client = pb.connect(pb.DIRECT)
    try:
        robot = w.load_robot(client)
        table: dict[str, np.ndarray] = {REST: np.zeros(NUM_JOINTS)}
        errors: dict[str, float] = {REST: 0.0}
        short = _short_table(robot, client, num_bases) if method == "short" else {}
        for symbol in pose_symbols(num_bases):
            if symbol == REST:
                continue
            targets = pose_targets(symbol, num_bases)
            if method == "short":
                table[symbol] = short[symbol]
                errors[symbol] = _fingertip_error(robot, client, short[symbol], targets)
            else:
                table[symbol], errors[symbol] = solve_pose(robot, client, targets)
        return {s: table[s] for s in pose_symbols(num_bases)}, errors
    finally:
        pb.disconnect(physicsClientId=client)


# --------------------------------------------------------------------------- caching


def cache_dir() -> Path:
    """``$NEUROVM_CACHE`` if set, else ``$XDG_CACHE_HOME/neurovm``, else ``~/.cache/neurovm``."""
    if os.environ.get("NEUROVM_CACHE"):
        return Path(os.environ["NEUROVM_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "neurovm"


def cache_key(num_bases: int, method: str = DEFAULT_POSE_METHOD) -> str:
    """A hash of everything the table depends on: world geometry, pose method and its
    settings, solver and robot model."""
    short = [
        SHORT_TOLERANCE,
        list(SHORT_LEVEL_WEIGHTS),
        SHORT_KEEP_SQUEEZE,
        SHORT_PERCH_RAISE,
        SHORT_CENTRED_GRIP,
        SHORT_MAX_ITERATIONS,
        SHORT_RELATIVE_GAIN,
    ]
    parameters = {
        "version": IK_CACHE_VERSION,
        "num_bases": num_bases,
        "method": [_checked_method(method), short if method == "short" else None],
        "arc": [w.ARC_RADIUS, w.ARC_ANGLE],
        "levels": [NUM_LEVELS, w.GRIP_LEVEL_Z0, w.GRIP_LEVEL_PITCH],
        "deltas": [w.OPEN_DELTA, w.CLOSED_DELTA],
        "solver": [IK_ITERATIONS, IK_DAMPING, IK_ROUNDS, IK_RESIDUAL],
        "pybullet": pb.getAPIVersion(),
    }
    digest = hashlib.sha256(json.dumps(parameters, sort_keys=True).encode())
    digest.update(w.urdf_text().encode())
    return digest.hexdigest()[:16]


def _cache_path(num_bases: int, method: str) -> Path:
    return cache_dir() / f"ik-{cache_key(num_bases, method)}.json"


def _read_cache(
    path: Path, num_bases: int
) -> tuple[dict[str, np.ndarray], dict[str, float]] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        symbols = pose_symbols(num_bases)
        table = {s: np.array(data["poses"][s], dtype=float) for s in symbols}
        errors = {s: float(data["errors"][s]) for s in symbols}
    except (OSError, ValueError, KeyError, TypeError):
        return None  # missing or damaged: solve again and overwrite
    if any(angles.shape != (NUM_JOINTS,) for angles in table.values()):
        return None
    return table, errors


def _write_cache(
    path: Path, num_bases: int, method: str, table: dict[str, np.ndarray], errors: dict[str, float]
) -> None:
    data = {
        "num_bases": num_bases,
        "method": method,
        "max_error_m": max(errors.values()),
        "poses": {s: [float(a) for a in angles] for s, angles in table.items()},
        "errors": errors,
    }
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(path, json.dumps(data, indent=1))
    except (OSError, NeurovmError):
        pass  # an unwritable cache only costs the time to solve again


@functools.cache
def _cached_table(
    num_bases: int, method: str = DEFAULT_POSE_METHOD
) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    path = _cache_path(num_bases, method)
    cached = _read_cache(path, num_bases)
    if cached is not None:
        return cached
    table, errors = compute_pose_table(num_bases, method)
    _write_cache(path, num_bases, method, table, errors)
    return table, errors


def _checked_bases(num_bases: int) -> int:
    if isinstance(num_bases, bool) or not isinstance(num_bases, int) or num_bases < 2:
        raise NeurovmError(f"num_bases must be an integer of at least 2, got {num_bases!r}")
    return num_bases


def pose_table(num_bases: int = DEFAULT_BASES, method: str = DEFAULT_POSE_METHOD) -> dict[str, np.ndarray]:
    """Pose symbol -> joint angles m1..m6 [6] (radians), for every symbol of pose_symbols.

    ``method`` is one of :data:`POSE_METHODS` (module docstring). Solved once per process
    and cached on disk (see :func:`cache_dir`); the arrays returned are fresh copies.
    """
    table, _ = _cached_table(_checked_bases(num_bases), _checked_method(method))
    return {symbol: angles.copy() for symbol, angles in table.items()}


@dataclass(frozen=True)
class IKReport:
    """How well the pose table hits its fingertip targets (forward kinematics check).

    Attributes:
        max_error: the worst fingertip distance from its target over all poses, metres.
        worst_pose: the pose symbol where that happens.
        errors: pose symbol -> worst of its two fingertip errors, metres.
    """

    max_error: float
    worst_pose: str
    errors: dict[str, float]


def pose_table_report(num_bases: int = DEFAULT_BASES, method: str = DEFAULT_POSE_METHOD) -> IKReport:
    """The forward-kinematics check of :func:`pose_table` (same cache)."""
    _, errors = _cached_table(_checked_bases(num_bases), _checked_method(method))
    worst = max(errors, key=lambda symbol: errors[symbol])
    return IKReport(max_error=errors[worst], worst_pose=worst, errors=dict(errors))
