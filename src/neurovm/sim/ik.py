"""The pose table (the `ik` memory): joint angles for every gripper pose symbol.

For each base k and level h in 0..3 there are two poses: ``to{k}_{h}`` (gripper open,
fingertips at +-0.02 m along the base's local y axis around the grip point) and
``tc{k}_{h}`` (closed, +-0.01 m); plus ``rest`` (all joints 0). The table is solved once
per pose method, checked by PyBullet's forward kinematics, and cached on disk.

Pose methods (:data:`POSE_METHODS`):

- ``"exact"`` (the default): each pose is solved on its own with PyBullet's
  ``calculateInverseKinematics2`` on both fingertip links at once, to about 1e-7 m.
- ``"short"``: every fingertip within ``SHORT_TOLERANCE`` (under 1 mm) of its target, the
  poses chosen so that the motions the restacking program makes between them are short in
  joint space (:mod:`neurovm.sim.short_poses`).
- ``"paper"``: what the paper's implementation stores (reference-facts §1): one
  ``calculateInverseKinematics2`` call of 1000 iterations from the rest pose with PyBullet's
  default damping, which stalls 0.5-4.0 mm short of the targets on 2-8 bases, up to 5.2 mm
  on 9 and 5.7 mm on 10 (:func:`solve_pose_paper`).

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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neurovm.atomic import write_text
from neurovm.blocks.vocabulary import (
    DEFAULT_BASES,
    NUM_JOINTS,
    NUM_LEVELS,
    REST,
    location_symbol,
    parse_pose,
    pose_symbol,
)
from neurovm.blocks.vocabulary import pose_symbols as grip_poses
from neurovm.errors import NeurovmError, show
from neurovm.sim import short_poses as sp
from neurovm.sim import world as w
from neurovm.sim._pybullet import pb
from neurovm.sim.short_poses import short_template, template_symbols

IK_ITERATIONS = 1000  # per calculateInverseKinematics2 call
IK_DAMPING = 1e-3  # joint damping of the least-squares step
IK_ROUNDS = 20  # calls at most per pose
IK_RESIDUAL = 1e-7  # m, stop refining a pose once both fingertips are this close
IK_CACHE_VERSION = 2  # bump when a solver changes meaning

POSE_METHODS = ("exact", "short", "paper")
# "short" cuts physics steps per episode by 22-23 % with the same symbolic distances on 500
# problems, but raises the movement penalty by 13 % (benchmarks/results/
# pose_outcomes_exact_vs_short_centred.json); issue 11 asks for outcomes the same or better,
# so the default stays "exact" until that is fixed or accepted. With the Linf motion norm and
# velocity feed-forward (the default motion since) it still raises it by 18 % (+0.041;
# benchmarks/results/feedforward_outcomes.json).
# "paper" (the paper implementation's solver) cuts steps by 40 %, below the paper's own
# figures, with the same distances on 500 problems, but raises the penalty by 56 % (+0.125;
# benchmarks/results/pose_outcomes_exact_vs_paper.json).
DEFAULT_POSE_METHOD = "exact"

__all__ = ["REST", "location_symbol", "pose_symbol", "pose_symbols", "pose_table",
           "pose_table_report"]

# --------------------------------------------------------------------------- symbols


def pose_symbols(num_bases: int = DEFAULT_BASES) -> list[str]:
    """Every pose symbol: for each base, for each level, open then closed; then ``rest``."""
    num_bases = w.checked_bases(num_bases)  # (kin32 X1: 0 gave [rest], 10**9 ran for ever)
    return [*grip_poses(num_bases, NUM_LEVELS - 1), REST]


def pose_targets(symbol: str, num_bases: int = DEFAULT_BASES) -> np.ndarray:
    """The two fingertip targets (fixed tip, moving tip) of a pose symbol, shape [2, 3]."""
    if not isinstance(symbol, str):  # (fuzz28 F1: a list failed on .split, inf bases gave NaN)
        raise TypeError(f"symbol must be a pose symbol (a str such as 'to0_0'), got {show(symbol)}")
    num_bases = w.checked_bases(num_bases)
    try:  # (kin32 X5: int() took "to 1_1", "to+1_1", "to01_1" and other scripts' digits)
        place = parse_pose(symbol, num_bases, NUM_LEVELS - 1)
        if place is None:  # rest
            raise ValueError
        k, h, closed = place
    except ValueError:
        raise NeurovmError(
            f"not a pose symbol with targets: {symbol!r} (expected to{{k}}_{{h}} or "
            f"tc{{k}}_{{h}}, k < {num_bases}, h < {NUM_LEVELS})"
        ) from None
    delta = w.CLOSED_DELTA if closed else w.OPEN_DELTA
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


def solve_pose_paper(robot: int, client: int, targets: np.ndarray) -> tuple[np.ndarray, float]:
    """The paper implementation's pose: one 1000-iteration call from the rest pose with
    PyBullet's default damping and residual; and the worst fingertip error (m)."""
    w.set_joint_angles(robot, np.zeros(NUM_JOINTS), client)
    solution = pb.calculateInverseKinematics2(robot, list(w.FINGERTIP_LINKS), targets.tolist(),
                                              maxNumIterations=IK_ITERATIONS,
                                              physicsClientId=client)
    angles = _wrap(np.asarray(solution, dtype=float))
    return angles, _fingertip_error(robot, client, angles, targets)


def _checked_method(method: str) -> str:
    if method not in POSE_METHODS:
        raise NeurovmError(
            f"unknown pose method {method!r}: choose one of {', '.join(POSE_METHODS)}"
        )
    return method


def _short_table(robot: int, client: int, num_bases: int) -> dict[str, np.ndarray]:
    """The "short" poses (:mod:`neurovm.sim.short_poses`): one base shortened, the others
    the same arm turned by m1.

    Every base is the first one turned about the z axis through m1 (position, yaw and
    fingertip targets all rotate by theta_k - theta_0), so one set of eight poses serves all.
    """
    symbols = template_symbols(0)
    targets = np.stack([pose_targets(symbol, num_bases) for symbol in symbols])  # [8, 2, 3]
    exact = np.stack([solve_pose(robot, client, t)[0] for t in targets])  # [8, 6]
    poses = short_template(exact, targets, symbols)
    table = {}
    for k in range(num_bases):
        turn = w.base_yaw(k, num_bases) - w.base_yaw(0, num_bases)
        for symbol, angles in zip(template_symbols(k), poses):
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
            elif method == "paper":
                table[symbol], errors[symbol] = solve_pose_paper(robot, client, targets)
            else:
                table[symbol], errors[symbol] = solve_pose(robot, client, targets)
        return {s: table[s] for s in pose_symbols(num_bases)}, errors
    finally:
        pb.disconnect(physicsClientId=client)


# --------------------------------------------------------------------------- caching


def cache_dir() -> Path:
    """``$NEUROVM_CACHE`` if set (``~`` expanded, fuzz20 C3: a literal ``./~/`` was made; a
    relative one is from the working folder, as any relative path), else
    ``$XDG_CACHE_HOME/neurovm``, else ``~/.cache/neurovm``."""
    # (cli33 X12: a `~user` with no home here, or no home at all, HOME unset and no password
    # entry, was pathlib's RuntimeError "Could not determine home directory", a traceback)
    if raw := os.environ.get("NEUROVM_CACHE"):
        path = os.path.expanduser(raw)
        if path.startswith("~"):
            raise NeurovmError(f"NEUROVM_CACHE={show(raw)}: {show(path.split('/')[0])} has no "
                               "home folder here; give the pose cache's folder as a path")
        return Path(path).absolute()
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    # the XDG spec: a relative path is invalid and ignored
    home = os.path.expanduser("~")
    if not os.path.isabs(xdg) and home.startswith("~"):
        raise NeurovmError("the pose cache has no folder: this user has no home folder (HOME "
                           "is unset, no password entry); set NEUROVM_CACHE or XDG_CACHE_HOME")
    base = xdg if os.path.isabs(xdg) else os.path.join(home, ".cache")
    return Path(base) / "neurovm"


def cache_key(num_bases: int, method: str = DEFAULT_POSE_METHOD) -> str:
    """A hash of everything the table depends on: world geometry, pose method and its
    settings, solver and robot model."""
    short = [
        sp.SHORT_TOLERANCE,
        list(sp.SHORT_LEVEL_WEIGHTS),
        sp.SHORT_KEEP_SQUEEZE,
        sp.SHORT_PERCH_RAISE,
        sp.SHORT_CENTRED_GRIP,
        sp.SHORT_MAX_ITERATIONS,
        sp.SHORT_RELATIVE_GAIN,
    ]
    parameters = {
        "version": IK_CACHE_VERSION,
        "num_bases": num_bases,
        "method": [_checked_method(method), short if method == "short" else None],
        "arc": [w.ARC_RADIUS, w.arc_angle(num_bases)],  # (1.57 up to 8 bases: keys kept)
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


WRAPPED = math.pi + 1e-12  # rad: a solved pose's angles lie in [-pi, pi] (:func:`_wrap`)


def _number(x, bound: float) -> bool:
    """``x`` is a JSON number (not a bool or a string) with ``|x| <= bound``."""
    return (isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            and abs(x) <= bound)


def _read_cache(
    path: Path, num_bases: int, method: str
) -> tuple[dict[str, np.ndarray], dict[str, float]] | None:
    """The cached table, or None (solve again and overwrite) unless the file is a regular
    file written for these bases and method, every pose six numeric angles within
    [-pi, pi] (the solver wraps them so: fuzz28 D1, a joint turned by 2 pi kept every
    fingertip where it was, and the arm turned a full revolution on the way, knocking the
    tower) and every error a finite length >= 0."""
    try:
        if not path.is_file():  # missing, or a FIFO or device that would block
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
        if data["num_bases"] != num_bases or data["method"] != method:
            return None
        symbols = pose_symbols(num_bases)
        poses = [data["poses"][s] for s in symbols]
        errors = {s: data["errors"][s] for s in symbols}
    except (OSError, ValueError, KeyError, TypeError, RecursionError):  # (fuzz17 A1: nesting)
        return None  # missing or damaged: solve again and overwrite
    if not all(isinstance(p, list) and len(p) == NUM_JOINTS
               and all(_number(a, WRAPPED) for a in p) for p in poses):
        return None
    if not all(_number(e, 1.0) and e >= 0 for e in errors.values()):  # metres
        return None
    table = {s: np.array(p, dtype=float) for s, p in zip(symbols, poses)}
    if not _poses_hold(table, errors, num_bases, method):
        return None
    return table, {s: float(e) for s, e in errors.items()}


#: How far the numpy forward kinematics may put a fingertip from where PyBullet's put it
#: when the table was solved (they agree to about 1e-8 m), and how far from its targets an
#: "exact" pose may leave one (they are solved to IK_RESIDUAL).
CACHE_FK_TOLERANCE = 1e-6  # m
CACHE_EXACT_BOUND = 1e-5  # m


def _poses_hold(table: dict[str, np.ndarray], errors: dict[str, float], num_bases: int,
                method: str) -> bool:
    """Whether every cached pose still puts the fingertips where its recorded error says
    (forward kinematics, here, of every pose at once), ``rest`` is all zeros, and an exact
    pose hits its targets: a file with poses in range but wrong (fuzz15 F6: all zeros, with
    the errors of before) would have moved the arm elsewhere with no word."""
    from neurovm.sim.kinematics import fingertip_kinematics

    grips = [s for s in table if s != REST]
    if np.any(table[REST] != 0) or errors[REST] != 0:
        return False
    tips, _ = fingertip_kinematics(np.stack([table[s] for s in grips]))
    targets = np.stack([pose_targets(s, num_bases) for s in grips])
    fk = np.linalg.norm(tips - targets, axis=2).max(1)
    recorded = np.array([errors[s] for s in grips])
    if np.max(np.abs(fk - recorded)) > CACHE_FK_TOLERANCE:
        return False
    return method != "exact" or float(fk.max()) <= CACHE_EXACT_BOUND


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
    cached = _read_cache(path, num_bases, method)
    if cached is not None:
        return cached
    table, errors = compute_pose_table(num_bases, method)
    _write_cache(path, num_bases, method, table, errors)
    return table, errors


def pose_table(num_bases: int = DEFAULT_BASES, method: str = DEFAULT_POSE_METHOD) -> dict[str, np.ndarray]:
    """Pose symbol -> joint angles m1..m6 [6] (radians), for every symbol of pose_symbols.

    ``method`` is one of :data:`POSE_METHODS` (module docstring). Solved once per process
    and cached on disk (see :func:`cache_dir`); the arrays returned are fresh copies.
    """
    table, _ = _cached_table(w.checked_bases(num_bases), _checked_method(method))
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
    _, errors = _cached_table(w.checked_bases(num_bases), _checked_method(method))
    worst = max(errors, key=lambda symbol: errors[symbol])
    return IKReport(max_error=errors[worst], worst_pose=worst, errors=dict(errors))
