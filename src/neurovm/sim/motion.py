"""Moving the arm as the paper's system does, and what a motion costs (eqs. 11-12).

A motion goes linearly in joint space from the current angles to the target over
``|target - current| / JOINT_SPEED`` seconds (at least one step), one position-control
command per physics step. ``|.|`` is the motion norm (MOTION_NORMS): ``"linf"``, the
largest joint distance, so the fastest joint turns at JOINT_SPEED, as in the paper
authors' public code (their blocks-world env's trajectory code, in a commented-out version:
``distance = np.fabs(target_position - actual_position).max(); velocity = 1.5;
duration = distance / velocity``), the default; or ``"l2"``, the Euclidean joint distance
(the first build's). By default (DEFAULT_FEEDFORWARD) each command also carries the
interpolation's joint velocity as its target velocity (0 at the motion's last step), so the
joints follow without the ~4 steps of lag a 0.25 position gain gives at target velocity 0
(catching up with the first waypoint, a step ahead, the fastest joint then peaks at
1.6-2.0 rad/s within the motion's first 3 steps, back under 1.55 after about 7: kin32 X7);
Linf alone (faster in Cartesian space, more lag) ended 5-7 of 500 problems worse, Linf with
the feed-forward none worse and the movement penalty unchanged (benchmarks/results/
motion_norm_solver_outcomes.json, feedforward_outcomes.json). The movement penalty of eq. 11 (sum over cubes of
``|velocity| * |cube - gripper point|``) is sampled every PENALTY_STRIDE steps and
multiplied by PENALTY_STRIDE; its sum over the motion is eq. 12.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from neurovm.blocks.vocabulary import NUM_JOINTS
from neurovm.errors import NeurovmError
from neurovm.sim._pybullet import pb
from neurovm.sim.geometry import FINGERTIP_LINKS

TIME_STEP = 1.0 / 240.0  # s
JOINT_SPEED = 1.5  # rad/s, speed of the joint-space interpolation
POSITION_GAIN = 0.25  # PyBullet position-control gain
PENALTY_STRIDE = 5  # physics steps between samples of the movement penalty
MOTION_NORMS = ("l2", "linf")  # joint-space distance that sets a motion's duration
DEFAULT_MOTION_NORM = "linf"
DEFAULT_FEEDFORWARD = True  # command the interpolation's velocity too (see above)
MAX_JOINT_TARGET = 2 * math.pi  # rad: no servo command is more than a turn from 0


@dataclass(frozen=True)
class MotionResult:
    """What one :meth:`World.move_to` did.

    Attributes:
        steps: physics steps simulated (one control step each).
        movement_penalty: eq. 12, the sum over the motion of eq. 11, sampled every
            PENALTY_STRIDE steps and multiplied by PENALTY_STRIDE (m^2/s summed over steps).
        joints: joint angles when the interpolation ended, shape [6], radians.
    """

    steps: int
    movement_penalty: float
    joints: np.ndarray


StepHook = Callable[[int], None]


def angle_array(value: object, name: str, ragged: np.ndarray | None = None) -> np.ndarray | None:
    """``value`` as a float64 array of angles, or None where it holds no numbers: text, a
    dict, bools, complex or object values, a ragged list (api35 X5: the rollout's joints and
    noise took True as 1 rad and complex with a warning, and a torch tensor that requires
    grad, such as ``Commands.means``, failed in torch: it is a TypeError here)."""
    if getattr(value, "requires_grad", False):
        raise TypeError(f"{name} is a torch tensor that requires grad: the physics carries no "
                        "gradient; pass Commands.joints, or the tensor's .detach()")
    try:
        raw = None if isinstance(value, (str, bytes)) else np.asarray(value)
    except ValueError:  # ragged (``ragged``: what stands for it)
        return ragged
    except (TypeError, RuntimeError):  # a tensor on another device
        return None
    return raw.astype(np.float64) if raw is not None and raw.dtype.kind in "iuf" else None


def joint_target(target: Sequence[float]) -> np.ndarray:
    """``target`` as a [6] array of radians; NeurovmError unless six finite angles within
    MAX_JOINT_TARGET (a motion lasts as long as its largest joint distance, so a diverged
    command of 1e6 rad would be days of motion and millions of waypoints)."""
    # (gym31 G6: "0.1" and True were taken as angles, complex with a warning, and a string
    # or a dict said numpy's "could not convert string to float")
    goal = angle_array(target, "a joint target", ragged=np.zeros(0))  # (ragged: its shape)
    if goal is None:
        raise TypeError(f"a joint target must be {NUM_JOINTS} angles in radians (numbers), got "
                        f"{target!r:.60}")
    if goal.shape != (NUM_JOINTS,) or not np.all(np.isfinite(goal)):
        raise NeurovmError(
            f"a joint target must be {NUM_JOINTS} finite angles in radians, got {target!r}"
        )
    if np.abs(goal).max() > MAX_JOINT_TARGET:
        raise NeurovmError(
            f"a joint target must lie within +-{MAX_JOINT_TARGET:.2f} rad (one turn), got "
            f"{np.array2string(goal, precision=4, max_line_width=10**6)}: diverged weights, or a "
            "damaged pose table?"
        )
    return goal


def checked_motion_norm(norm: str) -> str:
    """``norm`` if it is one of MOTION_NORMS; NeurovmError otherwise."""
    if norm not in MOTION_NORMS:
        raise NeurovmError(f"motion norm must be one of {', '.join(MOTION_NORMS)}, got {norm!r}")
    return norm


def motion_steps(delta: np.ndarray, norm: str = DEFAULT_MOTION_NORM) -> int:
    """Physics steps of a motion by ``delta`` [6] radians: distance / JOINT_SPEED, >= 1."""
    distance = float(np.abs(delta).max()) if norm == "linf" else float(np.linalg.norm(delta))
    return max(1, math.ceil(distance / JOINT_SPEED / TIME_STEP))


def waypoints(start: np.ndarray, goal: np.ndarray,
              norm: str = DEFAULT_MOTION_NORM) -> list[list[float]]:
    """The commanded angles of a motion from ``start`` to ``goal`` [6], one per step."""
    delta = goal - start
    steps = motion_steps(delta, norm)
    fractions = np.arange(1, steps + 1) / steps  # [steps]
    return (start + fractions[:, None] * delta).tolist()  # [steps, 6]


def movement_penalty(client: int, robot: int, cube_ids: Sequence[int]) -> float:
    """Paper eq. 11 now: sum over cubes of |velocity| * |cube - gripper point|."""
    # computeForwardKinematics: the link poses cached by stepSimulation are those of
    # the step's start, a step behind the cubes' positions.
    tips = pb.getLinkStates(robot, FINGERTIP_LINKS, computeForwardKinematics=1,
                            physicsClientId=client)
    a, b = tips[0][4], tips[1][4]
    gripper = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2)
    total = 0.0
    for body in cube_ids:
        position = pb.getBasePositionAndOrientation(body, physicsClientId=client)[0]
        velocity = pb.getBaseVelocity(body, physicsClientId=client)[0]
        total += math.hypot(*velocity) * math.dist(position, gripper)
    return total


def path_velocity(path: list[list[float]], start: np.ndarray) -> list[float]:
    """The joint velocities [6] rad/s of the interpolation ``path`` from ``start``."""
    return ((np.asarray(path[-1]) - start) / (len(path) * TIME_STEP)).tolist()


def drive(client: int, robot: int, cube_ids: Sequence[int], path: list[list[float]],
          command: Callable[[list[float], list[float] | None], None],
          on_step: StepHook | None = None, velocity: list[float] | None = None,
          ran: list[int] | None = None) -> float:
    """Command each angle vector of ``path`` and step once; eq. 12 over the motion.

    ``command(angles, velocities)`` sends one position-control command (velocities None:
    target velocity 0); ``velocity``, if given, is the target velocity of every step but the
    last (which stops at 0); ``on_step(i)`` runs after step i. ``ran[0]``, if given, is kept
    at the number of steps simulated so far (right even when ``on_step`` raises).
    """
    step = pb.stepSimulation
    penalty = 0.0
    last = len(path) - 1
    for i, angles in enumerate(path):
        command(angles, velocity if i < last else None)
        step(physicsClientId=client)
        if ran is not None:
            ran[0] = i + 1
        if i % PENALTY_STRIDE == 0:
            penalty += PENALTY_STRIDE * movement_penalty(client, robot, cube_ids)
        if on_step is not None:
            on_step(i)
    return penalty
