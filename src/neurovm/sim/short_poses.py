"""The "short" pose method: poses within SHORT_TOLERANCE of their fingertip targets, chosen
so that the motions the restacking program makes between them are short in joint space
(:func:`shorten_poses` says why that pays and what it must not break).

One base's eight poses are shortened (:func:`short_template`); :mod:`neurovm.sim.ik` turns
them to every other base by m1 and caches the table. Not the default: on 500 problems it cut
physics steps by 22-23 % with the same symbolic distances but raised the movement penalty.
"""

from __future__ import annotations

import math

import numpy as np

from neurovm.blocks.vocabulary import NUM_LEVELS, pose_symbol
from neurovm.sim.kinematics import fingertip_kinematics, solve_near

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

# The eight poses of one base in the order the shortening works on: to_0..to_3, tc_0..tc_3.
_TEMPLATE_LEVELS = tuple(range(NUM_LEVELS))
_PERCH = NUM_LEVELS - 1


def template_symbols(k: int) -> list[str]:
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
            trial_poses = solve_near(ahead_poses, targets + trial)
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
        ahead_poses = solve_near(trial_poses, targets + ahead)
        offsets, poses, cost, momentum = trial, trial_poses, trial_cost, next_momentum
        step *= 1.2
        history.append(cost)
        if len(history) > 100 and history[-101] - cost < SHORT_RELATIVE_GAIN * cost:
            break
    return poses, offsets


def _grip_outward(symbols: list[str], targets: np.ndarray) -> np.ndarray:
    """Unit vectors from the grip point out through each fingertip, for the closed poses
    when SHORT_KEEP_SQUEEZE (zero elsewhere), shape [len(symbols), 2, 3]."""
    outward = np.zeros_like(targets)
    for i, symbol in enumerate(symbols):
        if SHORT_KEEP_SQUEEZE and symbol.startswith("tc"):
            away = targets[i] - targets[i].mean(axis=0)  # [2, 3]
            outward[i] = away / np.linalg.norm(away, axis=-1, keepdims=True)
    return outward


def short_template(exact: np.ndarray, targets: np.ndarray, symbols: list[str]) -> np.ndarray:
    """The shortened poses [8, 6] of one base from its exact poses [8, 6] (refined here to
    1e-12 m), their fingertip targets [8, 2, 3] and pose ``symbols`` (template order), with
    the perch raised, the squeeze kept and closed grips centred as the SHORT_ settings say."""
    exact = solve_near(exact, targets)
    floor = np.full(targets.shape[:-1], -np.inf)
    floor[[_PERCH, NUM_LEVELS + _PERCH]] = SHORT_PERCH_RAISE
    centred = np.array([SHORT_CENTRED_GRIP and symbol.startswith("tc") for symbol in symbols])
    poses, _ = shorten_poses(
        exact, targets, outward=_grip_outward(symbols, targets), floor=floor, centred=centred
    )
    return poses
