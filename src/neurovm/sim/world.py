"""The embodied world (paper §3.1, §3.4): a Poppy Ergo Jr and coloured cubes in PyBullet.

One :class:`World` owns one PyBullet client. It places cubes on tower bases, moves the
arm to joint targets the way the paper's system does (linear interpolation in joint space,
one position-control step per physics step) and reads the symbolic state back from cube
positions with the on-top relation of eq. 10. The movement penalty of eqs. 11-12 is
accumulated during each motion.

Geometry (reference-facts §1), all lengths in metres and angles in radians: base k of
``num_bases`` sits on an arc at angle ``theta_k = (pi - alpha)/2 + alpha*k/(num_bases-1)``,
position ``(r cos theta_k, r sin theta_k, 0)`` with ``r = -0.16`` (in front of the robot,
which faces -y) and yaw ``theta_k``.
"""

from __future__ import annotations

import contextlib
import importlib.resources
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Self

import numpy as np
import pybullet as pb
import pybullet_data

from neurovm.blocks.vocabulary import MAX_HEIGHT, NUM_JOINTS, check_towers
from neurovm.blocks.vocabulary import checked_block_number as block_number
from neurovm.errors import NeurovmError

# --------------------------------------------------------------------------- constants

TIME_STEP = 1.0 / 240.0  # s
GRAVITY = -9.81  # m/s^2
CUBE_SIDE = 0.02  # m
CUBE_MASS = 2.0  # kg
CUBE_PITCH = 0.0201  # m, vertical spacing of placed cubes (a hair of air between them)
ARC_RADIUS = -0.16  # m (negative: the arc lies on the robot's -y side)
ARC_ANGLE = 1.57  # rad, alpha: the angle the bases span
# NUM_LEVELS (h = 0..3; h = 3 is the perch above a full tower), MAX_HEIGHT (cubes per tower
# at most) and NUM_JOINTS (m1..m6) come from neurovm.blocks.vocabulary
GRIP_LEVEL_Z0 = 0.01  # m, fingertip height at level 0 (a cube's centre)
GRIP_LEVEL_PITCH = 0.02  # m, fingertip height step per level
OPEN_DELTA = 0.02  # m, fingertip offset from the grip point, gripper open
CLOSED_DELTA = 0.01  # m, same, gripper closed
JOINT_SPEED = 1.5  # rad/s, speed of the joint-space interpolation
POSITION_GAIN = 0.25  # PyBullet position-control gain
PENALTY_STRIDE = 5  # physics steps between samples of the movement penalty

# Bullet keeps contact points (and pads every bounding box) out to this distance. Its
# default, 0.02 m, is a whole cube: a finger hovering over a tower keeps contacts with
# every cube near it, which costs narrow-phase and solver time and keeps resting cubes
# from sleeping. 5 mm still finds every contact well before bodies touch: nothing here
# moves more than about 5 mm in one step (1.2 m/s, a cube falling from the perch level).
DEFAULT_CONTACT_BREAKING_THRESHOLD = 0.02  # m, Bullet's built-in value
FAST_CONTACT_BREAKING_THRESHOLD = 0.005  # m

# Bullet's sequential-impulse solver: iterations per step (its default, 50) and the residual
# below which it stops early (PyBullet's default, 1e-7).
DEFAULT_SOLVER_ITERATIONS = 50
DEFAULT_SOLVER_RESIDUAL = 1e-7

MOVABLE_JOINTS = (0, 1, 2, 3, 4, 6)  # PyBullet joint indices of m1..m5, m6
FINGERTIP_LINKS = (5, 7)  # fixed_tip, moving_tip

# One colour per block, in block-number order; cycled beyond ten blocks.
BLOCK_COLOURS = (
    (0.90, 0.10, 0.10, 1.0),  # red
    (0.95, 0.85, 0.10, 1.0),  # yellow
    (0.15, 0.45, 0.95, 1.0),  # blue
    (0.10, 0.75, 0.25, 1.0),  # green
    (0.95, 0.50, 0.05, 1.0),  # orange
    (0.60, 0.20, 0.80, 1.0),  # purple
    (0.10, 0.10, 0.10, 1.0),  # black
    (0.10, 0.80, 0.80, 1.0),  # cyan
    (0.95, 0.45, 0.70, 1.0),  # pink
    (0.55, 0.35, 0.15, 1.0),  # brown
)

# --------------------------------------------------------------------------- geometry


def base_yaw(k: int, num_bases: int) -> float:
    """theta_k, the angle (and the cube yaw) of base k, in radians."""
    if num_bases < 2:
        raise NeurovmError(f"num_bases must be at least 2, got {num_bases}")
    return (math.pi - ARC_ANGLE) / 2 + ARC_ANGLE * k / (num_bases - 1)


def base_position(k: int, num_bases: int) -> np.ndarray:
    """(x, y, 0) of base k, shape [3], metres."""
    theta = base_yaw(k, num_bases)
    return np.array([ARC_RADIUS * math.cos(theta), ARC_RADIUS * math.sin(theta), 0.0])


def base_positions(num_bases: int) -> np.ndarray:
    """All bases, shape [num_bases, 3]."""
    return np.stack([base_position(k, num_bases) for k in range(num_bases)])


def cube_position(k: int, h: int, num_bases: int) -> np.ndarray:
    """Where a cube placed at level h of base k starts (its centre), shape [3]."""
    return base_position(k, num_bases) + np.array([0.0, 0.0, CUBE_SIDE / 2 + h * CUBE_PITCH])


def fingertip_targets(k: int, h: int, delta: float, num_bases: int) -> np.ndarray:
    """The two fingertip targets of a grip at level h of base k, shape [2, 3].

    Row 0 is for the fixed tip (link 5), row 1 for the moving tip (link 7): ``-delta`` and
    ``+delta`` along the base's local y axis around ``(x_k, y_k, 0.01 + 0.02 h)``. This way
    round the jaws open the natural way (m6 turns by about +0.13 rad to open and -0.16 rad to
    close from rest); the other assignment is also reachable, but only with the moving finger
    swung right through the fixed one (m6 near -1 rad), which cannot grip a cube.
    """
    theta = base_yaw(k, num_bases)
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


def set_joint_angles(robot: int, angles: Sequence[float], client: int) -> None:
    """Teleport the six joints to ``angles`` with zero velocity (no physics)."""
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


# --------------------------------------------------------------------------- towers

Towers = list[list[str]]


def on_top_relation(positions: dict[str, np.ndarray]) -> dict[str, str | None]:
    """Paper eq. 10: for each block, the lowest block above it within s/2 in x and y.

    ``positions`` maps block names to centres, shape [3]. Blocks with nothing on top map to
    None. Ties in z are broken by name so the result never depends on dict order.
    """
    names = sorted(positions, key=block_number)
    xyz = np.array([positions[name] for name in names]).reshape(-1, 3)  # [n, 3]
    result: dict[str, str | None] = {}
    for i, name in enumerate(names):
        near = np.max(np.abs(xyz[:, :2] - xyz[i, :2]), axis=1) < CUBE_SIDE / 2
        above = near & (xyz[:, 2] > xyz[i, 2])
        candidates = np.flatnonzero(above)
        if candidates.size == 0:
            result[name] = None
        else:
            result[name] = names[int(candidates[np.argmin(xyz[candidates, 2])])]
    return result


def towers_from_positions(positions: dict[str, np.ndarray], num_bases: int) -> Towers:
    """Read towers (one list per base, bottom to top) from cube centres.

    The rule, which places every block exactly once:

    1. Chains: a block that no other block is on top of (eq. 10) starts a chain, which
       follows ``on_top`` upwards. Chains start lowest first (ties by name); a block that
       two chains would both reach (two blocks under one tilted block) stays in the first.
    2. Each chain goes to the base nearest (in x, y) to its bottom block, however far that
       is: a cube knocked off the arc, or a chain standing on a fallen cube, still shows up
       at the nearest base rather than vanishing.
    3. Chains sent to the same base are stacked in the order of their bottoms' heights.

    Only the on-top pairs matter to the symbolic distance; this reading exists for
    observations and pictures. A tower read this way may be taller than MAX_HEIGHT.
    """
    on_top = on_top_relation(positions)
    supported = {upper for upper in on_top.values() if upper is not None}
    bottoms = sorted(
        (name for name in on_top if name not in supported),
        key=lambda name: (float(positions[name][2]), block_number(name)),
    )
    bases_xy = base_positions(num_bases)[:, :2]  # [k, 2]
    chains_at: list[list[tuple[float, list[str]]]] = [[] for _ in range(num_bases)]
    placed: set[str] = set()
    for bottom in bottoms:
        chain: list[str] = []
        block: str | None = bottom
        while block is not None and block not in placed:
            chain.append(block)
            placed.add(block)
            block = on_top[block]
        xy = np.asarray(positions[bottom][:2])
        k = int(np.argmin(np.linalg.norm(bases_xy - xy, axis=1)))
        chains_at[k].append((float(positions[bottom][2]), chain))
    towers: Towers = []
    for chains in chains_at:
        chains.sort(key=lambda item: item[0])
        towers.append([name for _, chain in chains for name in chain])
    return towers


# --------------------------------------------------------------------------- the world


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


class World:
    """A PyBullet scene: ground plane, Poppy Ergo Jr at the origin, cubes on ``num_bases``.

    Args:
        num_bases: tower bases on the arc (7 in the paper's validation, 5 in training).
        gui: open a PyBullet GUI window instead of a DIRECT (headless) client.
        fast: speed-ups that do not change which towers result (the tests check this on
            scripted pick-and-place runs):

            - the fixed robot base and the static plane never need their contact resolved,
              so that pair is filtered out of collision detection;
            - cubes may sleep (Bullet's deactivation: still for 2 s), so resting towers
              cost nothing until something touches them, which wakes them;
            - contacts are kept out to FAST_CONTACT_BREAKING_THRESHOLD instead of Bullet's
              0.02 m (see the constant's comment).

            ``fast=False`` keeps PyBullet's defaults. Bullet holds the contact threshold in
            a process-wide variable, so each World sets its own value whenever it steps;
            Worlds of both kinds can share a process.
        solver_iterations: iterations of Bullet's constraint solver per step (its default
            DEFAULT_SOLVER_ITERATIONS).
        solver_residual: the solver stops iterating once its residual is below this.
        sleep_at_reset: with ``fast``, cubes start asleep instead of sleeping after 2 s of
            stillness: they are placed at rest, and a touch wakes them (and the cubes in
            contact with them). Bullet still integrates the first step, so an upper cube
            drops its 0.1 mm of air before it sleeps.

    One World owns one client; create it inside the process that uses it (a PyBullet
    client does not survive fork or pickling).
    """

    def __init__(
        self,
        num_bases: int = 7,
        *,
        gui: bool = False,
        fast: bool = True,
        solver_iterations: int = DEFAULT_SOLVER_ITERATIONS,
        solver_residual: float = DEFAULT_SOLVER_RESIDUAL,
        sleep_at_reset: bool = False,
    ) -> None:
        if isinstance(num_bases, bool) or not isinstance(num_bases, int) or num_bases < 2:
            raise NeurovmError(f"num_bases must be an integer of at least 2, got {num_bases!r}")
        self.num_bases = num_bases
        self.fast = fast
        self.gui = gui
        self.solver_iterations = solver_iterations
        self.solver_residual = solver_residual
        self.sleep_at_reset = sleep_at_reset
        self._client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self._client < 0:
            raise NeurovmError("cannot start PyBullet (GUI mode needs a display; use gui=False)")
        self._robot = -1
        self._plane = -1
        self._cubes: dict[str, int] = {}  # block name -> body id, in block-number order
        self._cube_ids: tuple[int, ...] = ()
        self.physics_steps = 0  # total steps since the last reset
        self._zeros = [0.0] * NUM_JOINTS
        self._gains = [POSITION_GAIN] * NUM_JOINTS
        self._contact_threshold = (
            FAST_CONTACT_BREAKING_THRESHOLD if fast else DEFAULT_CONTACT_BREAKING_THRESHOLD
        )
        self.reset([[] for _ in range(num_bases)])

    # ------------------------------------------------------------------ lifecycle

    @property
    def client(self) -> int:
        """The PyBullet client id (for rendering and tests)."""
        self._check_open()
        return self._client

    @property
    def robot(self) -> int:
        """The robot's body id."""
        return self._robot

    @property
    def cube_ids(self) -> dict[str, int]:
        """Block name -> PyBullet body id."""
        return dict(self._cubes)

    def close(self) -> None:
        """Disconnect the client; the World is unusable afterwards. Safe to call twice."""
        if self._client >= 0:
            with contextlib.suppress(pb.error):
                pb.disconnect(physicsClientId=self._client)
            self._client = -1

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        # At interpreter exit pybullet may already be half torn down.
        with contextlib.suppress(pb.error, AttributeError, TypeError):
            self.close()

    def _check_open(self) -> None:
        if self._client < 0:
            raise NeurovmError("this World is closed; create a new one")

    # ------------------------------------------------------------------ scene

    def reset(self, start_towers: Sequence[Sequence[str]]) -> None:
        """Rebuild the scene: robot at rest (all joints 0), cubes placed on the towers.

        The whole simulation is rebuilt from scratch, so the same towers and the same joint
        targets afterwards always give the same trajectory, whatever ran before.

        Args:
            start_towers: one list per base, bottom to top, of block names ``b0``, ``b1``...
                (at most MAX_HEIGHT each).
        """
        self._check_open()
        towers = check_towers(start_towers, self.num_bases, MAX_HEIGHT)
        c = self._client
        pb.resetSimulation(physicsClientId=c)
        if self.gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 0, physicsClientId=c)
        pb.setGravity(0.0, 0.0, GRAVITY, physicsClientId=c)
        pb.setTimeStep(TIME_STEP, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            numSolverIterations=self.solver_iterations,
            solverResidualThreshold=self.solver_residual,
            physicsClientId=c,
        )
        self._plane = pb.loadURDF(
            str(Path(pybullet_data.getDataPath()) / "plane.urdf"), physicsClientId=c
        )
        self._robot = load_robot(c)
        set_joint_angles(self._robot, self._zeros, c)
        # Hold the rest pose until the first motion (PyBullet's default motors would let go).
        self._command(self._zeros)
        if self.fast:
            # Both bodies are immovable: their contact costs time every step and does nothing.
            pb.setCollisionFilterPair(self._plane, self._robot, -1, -1, 0, physicsClientId=c)

        cubes = []
        shape = pb.createCollisionShape(
            pb.GEOM_BOX, halfExtents=[CUBE_SIDE / 2] * 3, physicsClientId=c
        )
        for k, tower in enumerate(towers):
            orientation = pb.getQuaternionFromEuler((0.0, 0.0, base_yaw(k, self.num_bases)))
            for h, name in enumerate(tower):
                colour = BLOCK_COLOURS[block_number(name) % len(BLOCK_COLOURS)]
                visual = pb.createVisualShape(
                    pb.GEOM_BOX,
                    halfExtents=[CUBE_SIDE / 2] * 3,
                    rgbaColor=colour,
                    physicsClientId=c,
                )
                body = pb.createMultiBody(
                    baseMass=CUBE_MASS,
                    baseCollisionShapeIndex=shape,
                    baseVisualShapeIndex=visual,
                    basePosition=cube_position(k, h, self.num_bases).tolist(),
                    baseOrientation=orientation,
                    physicsClientId=c,
                )
                if self.fast:
                    pb.changeDynamics(
                        body,
                        -1,
                        activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                        physicsClientId=c,
                    )
                    if self.sleep_at_reset:
                        pb.changeDynamics(
                            body, -1, activationState=pb.ACTIVATION_STATE_SLEEP, physicsClientId=c
                        )
                cubes.append((block_number(name), name, body))
        cubes.sort()
        self._cubes = {name: body for _, name, body in cubes}
        self._cube_ids = tuple(body for _, _, body in cubes)
        self.physics_steps = 0
        if self.gui:
            pb.configureDebugVisualizer(pb.COV_ENABLE_RENDERING, 1, physicsClientId=c)

    # ------------------------------------------------------------------ reading the state

    def joint_angles(self) -> np.ndarray:
        """Current angles of m1..m6, shape [6], radians."""
        self._check_open()
        states = pb.getJointStates(self._robot, MOVABLE_JOINTS, physicsClientId=self._client)
        return np.array([state[0] for state in states])

    def fingertips(self) -> np.ndarray:
        """World positions of the two fingertips (fixed, moving), shape [2, 3]."""
        self._check_open()
        return fingertip_positions(self._robot, self._client)

    def gripper_point(self) -> np.ndarray:
        """The point midway between the fingertips, shape [3] (where a held cube sits)."""
        return self.fingertips().mean(axis=0)

    def block_positions(self) -> dict[str, np.ndarray]:
        """Block name -> centre position, shape [3], metres."""
        self._check_open()
        c = self._client
        return {
            name: np.array(pb.getBasePositionAndOrientation(body, physicsClientId=c)[0])
            for name, body in self._cubes.items()
        }

    def on_top(self) -> dict[str, str | None]:
        """Paper eq. 10 on the current cube positions: block -> block on top of it, or None."""
        return on_top_relation(self.block_positions())

    def towers(self) -> Towers:
        """The towers read from cube positions (rule in :func:`towers_from_positions`)."""
        return towers_from_positions(self.block_positions(), self.num_bases)

    # ------------------------------------------------------------------ moving

    def _prepare_to_step(self) -> None:
        # Process-wide in Bullet (see the class docstring): set ours before stepping.
        pb.setPhysicsEngineParameter(
            contactBreakingThreshold=self._contact_threshold, physicsClientId=self._client
        )

    def _command(self, angles: Sequence[float]) -> None:
        pb.setJointMotorControlArray(
            self._robot,
            MOVABLE_JOINTS,
            pb.POSITION_CONTROL,
            targetPositions=angles,
            targetVelocities=self._zeros,
            positionGains=self._gains,
            physicsClientId=self._client,
        )

    def movement_penalty(self) -> float:
        """Paper eq. 11 now: sum over cubes of |velocity| * |cube - gripper point|."""
        c = self._client
        # computeForwardKinematics: the link poses cached by stepSimulation are those of
        # the step's start, a step behind the cubes' positions.
        tips = pb.getLinkStates(
            self._robot, FINGERTIP_LINKS, computeForwardKinematics=1, physicsClientId=c
        )
        a, b = tips[0][4], tips[1][4]
        gripper = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2)
        total = 0.0
        for body in self._cube_ids:
            position = pb.getBasePositionAndOrientation(body, physicsClientId=c)[0]
            velocity = pb.getBaseVelocity(body, physicsClientId=c)[0]
            total += math.hypot(*velocity) * math.dist(position, gripper)
        return total

    def move_to(self, target: Sequence[float], *, on_step: StepHook | None = None) -> MotionResult:
        """Drive the joints to ``target`` (shape [6], radians) as the paper's system does.

        The commanded angles go linearly in joint space from the current angles to
        ``target`` over ``|target - current| / JOINT_SPEED`` seconds (at least one step),
        one position-control command per physics step. The motion ends with the
        interpolation; the joints lag the command a little and are not waited for.

        Args:
            target: joint angles m1..m6.
            on_step: called as ``on_step(i)`` after physics step i (0-based) of this motion,
                e.g. to record frames.

        Returns:
            The steps taken and the movement penalty (eq. 12), sampled at steps
            0, 5, 10, ... of the motion and multiplied by PENALTY_STRIDE.
        """
        self._check_open()
        goal = np.asarray(target, dtype=float)
        if goal.shape != (NUM_JOINTS,) or not np.all(np.isfinite(goal)):
            raise NeurovmError(
                f"a joint target must be {NUM_JOINTS} finite angles in radians, got {target!r}"
            )
        start = self.joint_angles()
        delta = goal - start
        steps = max(1, math.ceil(float(np.linalg.norm(delta)) / JOINT_SPEED / TIME_STEP))
        fractions = np.arange(1, steps + 1) / steps  # [steps]
        waypoints = (start + fractions[:, None] * delta).tolist()  # [steps, 6]
        self._prepare_to_step()
        command = self._command
        step = pb.stepSimulation
        c = self._client
        penalty = 0.0
        for i, angles in enumerate(waypoints):
            command(angles)
            step(physicsClientId=c)
            if i % PENALTY_STRIDE == 0:
                penalty += PENALTY_STRIDE * self.movement_penalty()
            if on_step is not None:
                on_step(i)
        self.physics_steps += steps
        return MotionResult(steps=steps, movement_penalty=penalty, joints=self.joint_angles())

    def settle(self, steps: int = 240) -> None:
        """Simulate ``steps`` physics steps holding the last command (cubes come to rest)."""
        self._check_open()
        self._prepare_to_step()
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=self._client)
        self.physics_steps += steps
