"""Why an episode failed, read from what the cubes did (paper §4.2, Figures 3C and 11-13).

A *failure* is a goal on-top pair ``(below, above)`` that the final cube positions do not
hold (eq. 10; the symbolic distance of §3.4 counts them). Each is classified by what
happened physically, from a rollout with ``cubes=True, trajectory=True`` (every cube's
centre and the gripper point after every physics step) and the program's motion labels
(``Commands.poses``):

1. Every motion gets a *phase* from its pose and the pose before it: the restacking
   program's ``move`` is ``po to tc pc`` at the source then ``pc tc to po`` at the
   destination, so the phases are ``approach`` (open, to the perch of a new base),
   ``descend`` (open, down to the grasp level), ``close``, ``lift`` (closed, up to the
   perch), ``carry`` (closed, perch to perch), ``lower``, ``release`` (open at the
   placement), ``retreat`` (open, back up) and ``rest``.
2. The *held* cube of each motion is the one the program means to hold (the symbolic
   world of :mod:`neurovm.blocks.symbolic_world` replaying the poses).
3. Events: a cube that should stand still and moves more than MOVED_M during a motion
   (measured from where it was when the motion began), a held cube that falls more than
   DROP_M away from the gripper point, a grasp after which the held cube never rose, and
   a released cube that moves more than SETTLE_M during its release or the retreat (or
   gets that far from where the gripper opened on it).
4. A failure's type is that of the earliest event of its two cubes since each cube was
   last carried successfully (a cube picked up and carried again afterwards was put
   right, so what happened to it before does not explain where it ended):

   - ``displaced``: a cube not held moved while the gripper was at a grasp or placement
     (descend, close, lift, lower; release for a cube outside the released cube's tower),
     e.g. a neighbour hit by the fingers (Figure 11) or the tower under the grasped cube;
   - ``unstable-release``: the released cube, or the tower it was put on, moved after the
     gripper opened on it (release, retreat);
   - ``knocked``: a cube not held moved while the arm moved between bases or to/from rest
     (approach, carry, retreat away from the released tower, rest);
   - ``dropped``: the held cube left the closed gripper during lift, carry or lower;
   - ``other``: anything else (no event of either cube, a grasp that never lifted its
     cube, a motion whose pose is undecodable).

The failure's ``step`` is the physics step (0-based, over the episode) of its event,
where the picture of the moment it went wrong is taken. Pure functions on arrays: no
PyBullet here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from neurovm.blocks.distance import on_top_pairs
from neurovm.blocks.problem import Problem
from neurovm.blocks.symbolic_world import SymbolicWorld
from neurovm.blocks.vocabulary import MAX_HEIGHT, parse_pose
from neurovm.sim.geometry import CUBE_SIDE

MOVED_M = 0.003  # a cube counts as moved once 3 mm from where it was (resting cubes: < 0.1)
SETTLE_M = 0.006  # a released cube, once 6 mm from where the gripper opened on it: the
#                  fingers opening shift a well placed cube by up to about 3.5 mm
DROP_M = 0.010  # a held cube is dropped once 10 mm further from the gripper than at its grasp
LIFT_M = 0.005  # a grasp that lifted its cube less than 5 mm never held it
SAME_TOWER_M = CUBE_SIDE  # a cube this close (x, y) to the released cube is in its tower

FAILURE_TYPES = ("displaced", "unstable-release", "knocked", "dropped", "other")
PHASES = ("approach", "descend", "close", "lift", "carry", "lower", "release", "retreat",
          "rest", "unknown")
_STILL_TYPE = {"descend": "displaced", "close": "displaced", "lift": "displaced",
               "lower": "displaced", "approach": "knocked", "carry": "knocked",
               "retreat": "knocked", "rest": "knocked", "release": "displaced",
               "unknown": "other"}


@dataclass(frozen=True)
class Event:
    """Something physical that should not have happened: ``cube`` at physics ``step``."""

    type: str
    cube: str
    step: int
    motion: int
    phase: str
    detail: str


@dataclass(frozen=True)
class Failure:
    """One goal pair missing at the end, with the event that explains it."""

    below: str
    above: str
    type: str
    step: int | None
    motion: int | None
    phase: str | None
    cube: str | None
    detail: str

    def to_json(self) -> dict:
        return asdict(self)


def motion_phases(poses: Sequence[str], bases: int) -> list[str]:
    """The phase of every motion (module docstring) from its pose and the previous one."""
    poses = _checked_poses(poses)
    if not isinstance(bases, (int, np.integer)) or isinstance(bases, bool) or bases < 1:
        raise TypeError(f"bases must be a whole number >= 1, got {bases!r:.40}")
    out, prev = [], None  # prev: (base, level, closed) or None at rest
    for pose in poses:
        try:
            cur = parse_pose(pose, bases, MAX_HEIGHT)
        except ValueError:
            out.append("unknown")
            prev = None
            continue
        out.append(_phase(prev, cur))
        prev = cur
    return out


def _phase(prev, cur) -> str:
    if cur is None:
        return "rest"
    base, level, closed = cur
    if prev is None:
        return "approach" if not closed else "unknown"
    pbase, plevel, pclosed = prev
    if base != pbase:
        return "carry" if closed and pclosed else "approach" if not closed else "unknown"
    if closed != pclosed:
        return "close" if closed else "release"
    if level < plevel:
        return "lower" if closed else "descend"
    if level > plevel:
        return "lift" if closed else "retreat"
    return "unknown"


def held_blocks(problem: Problem, poses: Sequence[str]) -> list[str | None]:
    """The block the program means to hold during every motion (None: gripper open).

    The close motion holds the block it closes on; the release motion still holds the
    block it lets go of. Undecodable poses leave the symbolic state as it was.
    """
    world = SymbolicWorld(_checked_problem(problem))
    out = []
    for pose in poses:
        before = world.holding
        try:
            world.apply(pose)
        except ValueError:
            out.append(before)
            continue
        out.append(world.holding if world.holding is not None else before)
    return out


def find_events(problem: Problem, poses: Sequence[str], motion_steps: np.ndarray,
                cube_path: np.ndarray, cube_names: Sequence[str],
                gripper: np.ndarray) -> list[Event]:
    """Every event of the episode (module docstring), in step order.

    Args:
        motion_steps: ``[T + 1]`` first physics step of each motion (``Rollout.motion_steps``).
        cube_path: ``[S + 1, n, 3]`` cube centres, row 0 at the reset (``Rollout.cube_path``).
        cube_names: the columns of ``cube_path``.
        gripper: ``[S, 3]`` gripper point after every step (``Rollout.trajectory``).
    """
    phases = motion_phases(poses, _checked_problem(problem).bases)
    held = held_blocks(problem, poses)
    motion_steps, cube_path, gripper = _checked_arrays(problem, len(phases), motion_steps,
                                                       cube_path, cube_names, gripper)
    col = {name: j for j, name in enumerate(cube_names)}
    events: list[Event] = []
    moved_already: set[str] = set()  # one still-cube event per cube until it is carried again
    released: str | None = None
    opened_at = np.zeros(3)  # where the released cube was when the gripper opened on it
    grasp_offset, lost = 0.0, False
    for i, phase in enumerate(phases):
        a, b = int(motion_steps[i]), int(motion_steps[i + 1])
        if b <= a:
            continue
        rows = cube_path[a + 1:b + 1]  # after steps a .. b-1
        start = cube_path[a]
        target = held[i] if phase in ("close", "lift", "carry", "lower", "release") else None
        if phase == "close" and target is not None:
            moved_already.discard(target)
        if phase == "release":
            released = target
            if target is not None:
                opened_at = start[col[target]]
        skip = {target} if target is not None else set()
        if phase in ("release", "retreat") and released is not None:
            skip.add(released)
            events += _release_events(i, phase, a, rows, start, opened_at, col, released)
        for name, j in col.items():
            if name in skip or name in moved_already:
                continue
            step = _first_moved(rows[:, j], start[j])
            if step is None:
                continue
            kind = _STILL_TYPE[phase]
            near = (released is not None and phase in ("release", "retreat") and
                    _near_xy(start[j], opened_at))  # (survey31 S4: not where it fell to)
            if near:
                kind = "unstable-release"
            moved_already.add(name)
            events.append(Event(kind, name, a + step, i, phase,
                                f"{name} moved {_shift_mm(rows[:, j], start[j]):.1f} mm "
                                f"while not held ({phase}, pose {poses[i]})"))
        if target is not None and phase in ("close", "lift", "carry", "lower"):
            here = np.linalg.norm(rows[:, col[target]] - gripper[a:b], axis=1)
            if phase == "close":
                grasp_offset, lost = float(here[-1]), False
            elif not lost:
                new = _held_events(i, phase, a, here, grasp_offset, rows, start, col, target,
                                   poses[i], gripper[max(a - 1, 0):b, 2])
                lost = bool(new)
                events += new
        if phase == "rest" or phase == "approach":
            released = None
    events.sort(key=lambda e: (e.step, FAILURE_TYPES.index(e.type), e.cube))
    return events


def _first_moved(track: np.ndarray, start: np.ndarray, limit: float = MOVED_M) -> int | None:
    far = np.linalg.norm(track - start, axis=1) > limit
    return int(np.argmax(far)) if far.any() else None


def _shift_mm(track: np.ndarray, start: np.ndarray) -> float:
    return 1000.0 * float(np.linalg.norm(track - start, axis=1).max())


def _near_xy(p: np.ndarray, q: np.ndarray) -> bool:
    return bool(np.max(np.abs(p[:2] - q[:2])) < SAME_TOWER_M)


def _release_events(i, phase, a, rows, start, opened_at, col, released) -> list[Event]:
    """The released cube once SETTLE_M from where this motion began or from where the
    gripper opened on it (survey31 S2: a cube sliding on over the release and the
    retreat, under SETTLE_M in each, was missed, and its fall taken for a knock)."""
    j = col[released]
    steps = [s for s in (_first_moved(rows[:, j], ref, SETTLE_M) for ref in (start[j], opened_at))
             if s is not None]
    if not steps:
        return []
    shift = max(_shift_mm(rows[:, j], start[j]), _shift_mm(rows[:, j], opened_at))
    return [Event("unstable-release", released, a + min(steps), i, phase,
                  f"{released} moved {shift:.1f} mm after the "
                  f"gripper opened on it ({phase})")]


def _rise_mm(rise: float) -> str:
    """A rise (m) in mm to 0.1, one that rounds to zero as 0.0 (prob34 X3: a cube that
    sank 0.04 mm was "-0.0 mm up")."""
    mm = 1000.0 * rise
    return f"{mm if round(mm, 1) != 0 else 0.0:.1f}"


def _held_events(i, phase, a, here, grasp_offset, rows, start, col, target, pose,
                 grip_z) -> list:
    far = here - grasp_offset > DROP_M
    if not far.any():
        # (survey31 S1) a cube away from the fingers (one the program only thinks is there)
        # is never further by DROP_M, but it stays where it is while the gripper goes up
        rise = float(rows[:, col[target], 2].max() - start[col[target], 2])
        if phase == "lift" and rise < LIFT_M and grip_z.max() - grip_z[0] - rise > LIFT_M:
            return [Event("other", target, a + len(here) - 1, i, phase,
                          f"missed grasp: {target} stayed behind ({_rise_mm(rise)} mm up)")]
        return []
    step = int(np.argmax(far))
    if phase == "lift":
        rise = float(rows[:step + 1, col[target], 2].max() - start[col[target], 2])
        if rise < LIFT_M:
            return [Event("other", target, a + step, i, phase,
                          f"missed grasp: {target} stayed behind ({_rise_mm(rise)} mm up)")]
    return [Event("dropped", target, a + step, i, phase,
                  f"{target} left the closed gripper ({phase}, pose {pose})")]


def classify(problem: Problem, poses: Sequence[str], pairs: frozenset[tuple[str, str]],
             events: Sequence[Event], motion_steps: np.ndarray) -> list[Failure]:
    """One :class:`Failure` per goal pair that ``pairs`` (the final eq. 10 pairs) lacks."""
    phases = motion_phases(poses, _checked_problem(problem).bases)
    if not isinstance(pairs, (set, frozenset, list, tuple)) or not all(
            isinstance(q, tuple) and len(q) == 2 for q in pairs):
        raise TypeError(f"pairs must be a set of (below, above) block pairs, got "
                        f"{type(pairs).__name__}")
    if isinstance(events, (str, bytes)) or not all(isinstance(e, Event) for e in events):
        raise TypeError("events must be a sequence of Event (find_events')")
    motion_steps = _checked_steps(motion_steps, len(phases))
    held = held_blocks(problem, poses)
    last_carry: dict[str, int] = {}  # cube -> first step of its last carry (close .. lower)
    for i, phase in enumerate(phases):
        if phase == "carry" and held[i] is not None:
            closes = [m for m in range(i) if phases[m] == "close" and held[m] == held[i]]
            close = closes[-1] if closes else i
            if not any(e.cube == held[i] and close <= e.motion <= i for e in events
                       if e.type in ("dropped", "other")):
                last_carry[held[i]] = int(motion_steps[close])
    out = []
    for below, above in sorted(on_top_pairs(problem.goal) - set(pairs)):
        relevant = [e for e in events if e.cube in (below, above)
                    and e.step >= last_carry.get(e.cube, 0)]
        if not relevant:
            out.append(Failure(below, above, "other", None, None, None, None,
                               "no event of either cube explains the missing pair"))
            continue
        e = relevant[0]
        out.append(Failure(below, above, e.type, e.step, e.motion, e.phase, e.cube, e.detail))
    return out


def failures_of(problem: Problem, poses: Sequence[str], ro) -> tuple[list[Failure], list[Event]]:
    """The failures and events of a rollout made with ``cubes=True, trajectory=True``."""
    if not all(hasattr(ro, k) for k in ("cube_path", "trajectory", "motion_steps", "pairs",
                                         "cube_names")):
        raise TypeError(f"ro must be a Rollout (neurovm.episode.rollout), got "
                        f"{type(ro).__name__}")
    if ro.cube_path is None or ro.trajectory is None:
        raise ValueError("failures_of needs a rollout made with cubes=True and trajectory=True")
    events = find_events(problem, poses, ro.motion_steps, ro.cube_path, ro.cube_names,
                         ro.trajectory)
    return classify(problem, poses, ro.pairs, events, ro.motion_steps), events


# --------------------------------------------------------------------------- argument checks
# (survey31 S3: a pose string was read as one pose per character, None an AttributeError)


def _checked_poses(poses: Sequence[str]) -> list[str]:
    if isinstance(poses, (str, bytes)) or not isinstance(poses, Sequence) or not all(
            isinstance(p, str) for p in poses):
        raise TypeError(f"poses must be a sequence of pose names, got {type(poses).__name__}")
    return list(poses)


def _checked_problem(problem: Problem) -> Problem:
    if not isinstance(problem, Problem):
        raise TypeError(f"problem must be a Problem, got {type(problem).__name__}")
    return problem


def _checked_steps(motion_steps: np.ndarray, motions: int) -> np.ndarray:
    steps = np.asarray(motion_steps)
    if (steps.shape != (motions + 1,) or not np.issubdtype(steps.dtype, np.integer)
            or steps[0] != 0 or np.any(np.diff(steps) < 0)):
        raise ValueError(f"motion_steps must be {motions + 1} rising whole numbers from 0 "
                         f"(one per motion and the end), got shape {steps.shape}")
    return steps


def _checked_arrays(problem, motions, motion_steps, cube_path, cube_names, gripper):
    steps = _checked_steps(motion_steps, motions)
    if isinstance(cube_names, (str, bytes)) or sorted(cube_names) != sorted(problem.blocks):
        raise ValueError(f"cube_names must name the problem's blocks once each, got "
                         f"{cube_names!r:.60}")
    path, grip, end = np.asarray(cube_path, float), np.asarray(gripper, float), int(steps[-1])
    if path.shape != (end + 1, len(problem.blocks), 3) or grip.shape != (end, 3):
        raise ValueError(f"cube_path must be [{end + 1}, {len(problem.blocks)}, 3] and gripper "
                         f"[{end}, 3] for {end} physics steps, got {path.shape} and "
                         f"{grip.shape}")
    return steps, path, grip
