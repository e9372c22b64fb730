"""The embodied world (paper §3.1, §3.4): a Poppy Ergo Jr and coloured cubes in PyBullet.

One :class:`World` owns one PyBullet client. It places cubes on tower bases, moves the
arm to joint targets the way the paper's system does and reads the symbolic state back
from cube positions with the on-top relation of eq. 10. The pieces live in modules of
their own and are re-exported here, so ``from neurovm.sim.world import ...`` gives them all:

- :mod:`neurovm.sim.geometry`: the arc of bases, cube and grip positions (reference-facts
  §1), the robot description and its fingertips;
- :mod:`neurovm.sim.motion`: joint-space interpolation and the movement penalty
  (eqs. 11-12);
- :mod:`neurovm.sim.readings`: eq. 10 on-top pairs and towers read from cube positions.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from pathlib import Path
from typing import Self

import numpy as np
import pybullet_data

from neurovm.blocks.vocabulary import MAX_HEIGHT, NUM_JOINTS, check_towers
from neurovm.blocks.vocabulary import checked_block_number as block_number
from neurovm.errors import NeurovmError, show
from neurovm.sim._pybullet import pb
from neurovm.sim.display import check_display
from neurovm.sim.geometry import (
    ARC_ANGLE,
    ARC_RADIUS,
    CLOSED_DELTA,
    CUBE_PITCH,
    CUBE_SIDE,
    FINGERTIP_LINKS,
    GRIP_LEVEL_PITCH,
    GRIP_LEVEL_Z0,
    MOVABLE_JOINTS,
    OPEN_DELTA,
    arc_angle,
    base_position,
    base_positions,
    base_yaw,
    cube_position,
    fingertip_positions,
    fingertip_targets,
    load_robot,
    set_joint_angles,
    urdf_path,
    urdf_text,
)
from neurovm.sim.motion import (
    DEFAULT_FEEDFORWARD,
    DEFAULT_MOTION_NORM,
    JOINT_SPEED,
    MOTION_NORMS,
    PENALTY_STRIDE,
    POSITION_GAIN,
    TIME_STEP,
    MotionResult,
    StepHook,
    checked_motion_norm,
    drive,
    joint_target,
    movement_penalty,
    path_velocity,
    waypoints,
)
from neurovm.sim.perturb import DEFAULT_WORLD, Perturbation, WorldSetting, draw
from neurovm.sim.readings import Towers, on_top_relation, towers_from_positions
from neurovm.sim.scene import BLOCK_COLOURS, CUBE_MASS, SETTLE_STEPS, place_cubes, settle_cubes
from neurovm.sim.world_checks import MAX_SETTLE_STEPS, check_settings, checked_bases

__all__ = [
    "ARC_ANGLE", "ARC_RADIUS", "BLOCK_COLOURS", "CLOSED_DELTA", "CUBE_MASS", "CUBE_PITCH",
    "CUBE_SIDE", "DEFAULT_CONTACT_BREAKING_THRESHOLD", "DEFAULT_FEEDFORWARD",
    "DEFAULT_MOTION_NORM", "DEFAULT_SOLVER_ITERATIONS", "DEFAULT_SOLVER_RESIDUAL",
    "DEFAULT_WORLD", "FAST_CONTACT_BREAKING_THRESHOLD", "FINGERTIP_LINKS", "GRAVITY",
    "GRIP_LEVEL_PITCH", "GRIP_LEVEL_Z0", "JOINT_SPEED", "MAX_HEIGHT", "MOTION_NORMS",
    "MOVABLE_JOINTS", "NUM_JOINTS", "OPEN_DELTA", "PENALTY_STRIDE", "POSITION_GAIN", "TIME_STEP",
    "MotionResult", "StepHook", "Towers", "World", "WorldSetting", "arc_angle", "base_position",
    "base_positions", "base_yaw", "block_number", "cube_position", "fingertip_positions",
    "fingertip_targets", "load_robot", "on_top_relation", "set_joint_angles",
    "towers_from_positions", "urdf_path", "urdf_text",
]

# --------------------------------------------------------------------------- physics

GRAVITY = -9.81  # m/s^2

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



# --------------------------------------------------------------------------- the world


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

            ``fast=False`` keeps PyBullet's defaults. Bullet's contact threshold is
            process-wide, so each World sets its own whenever it steps.
        solver_iterations: iterations of Bullet's constraint solver per step (its default
            DEFAULT_SOLVER_ITERATIONS).
        solver_residual: the solver stops iterating once its residual is below this.
        sleep_at_reset: with ``fast``, cubes start asleep instead of sleeping after 2 s of
            stillness: they are placed at rest, and a touch wakes them (and the cubes in
            contact with them). Bullet still integrates the first step, so an upper cube
            drops its 0.1 mm of air before it sleeps.
        settle_steps: physics steps :meth:`reset` runs, the arm held at rest, before the
            episode, so the cubes have landed (scene.SETTLE_STEPS; 0: none, the scene of
            2026-12-24 and before, whose first step's settling eq. 11 charged as motion).
        motion_norm: what sets a motion's duration, ``"linf"`` or ``"l2"`` (sim.motion).
        feedforward: command the interpolation's joint velocity as the target velocity (the
            joints follow without lag) instead of 0 (they lag ~4 steps); default True.
        setting: perturbations of the world (:mod:`neurovm.sim.perturb`), drawn anew at every
            :meth:`reset` from its seed; the default perturbs nothing.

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
        settle_steps: int = SETTLE_STEPS,
        motion_norm: str = DEFAULT_MOTION_NORM,
        feedforward: bool = DEFAULT_FEEDFORWARD,
        setting: WorldSetting = DEFAULT_WORLD,
    ) -> None:
        self.num_bases = checked_bases(num_bases)
        check_settings(gui=gui, fast=fast, solver_iterations=solver_iterations,
                        solver_residual=solver_residual, sleep_at_reset=sleep_at_reset,
                        feedforward=feedforward, settle_steps=settle_steps)
        self.fast = fast
        self.gui = gui
        self.solver_iterations = solver_iterations
        self.solver_residual = solver_residual
        self.sleep_at_reset = sleep_at_reset
        self.settle_steps = settle_steps
        self.motion_norm = checked_motion_norm(motion_norm)
        self.feedforward = feedforward
        if not isinstance(setting, WorldSetting):
            raise NeurovmError(f"setting must be a WorldSetting, got {type(setting).__name__}")
        self.setting = setting
        self.perturbation: Perturbation | None = None  # this episode's draw (None: default)
        if gui:
            check_display()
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

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __reduce_ex__(self, protocol: object) -> object:
        """Not copied or pickled (fuzz26 A4: a copy shared the PyBullet client, and closing
        it disconnected the original; another process's copy named no client)."""
        raise TypeError("a World holds a PyBullet client and cannot be copied or pickled: "
                        "make a new World (in each process)")

    def __del__(self) -> None:
        # At interpreter exit pybullet may already be half torn down.
        with contextlib.suppress(pb.error, AttributeError, TypeError):
            self.close()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run (the World is then unusable)."""
        return self._client < 0

    def _check_open(self) -> None:
        if self._client < 0:
            raise NeurovmError("this World is closed; create a new one")

    # ------------------------------------------------------------------ scene

    def reset(self, start_towers: Sequence[Sequence[str]], seed: int | None = None) -> None:
        """Rebuild the scene: robot at rest (all joints 0), cubes placed on the towers.

        The whole simulation is rebuilt from scratch, so the same towers and the same joint
        targets afterwards always give the same trajectory, whatever ran before.

        Args:
            start_towers: one list per base, bottom to top, of block names ``b0``, ``b1``...
                (at most MAX_HEIGHT each).
            seed: the world seed that draws this episode's perturbations (None: 0); the same
                seed gives the same episode bit for bit. The default setting ignores it.
        """
        self._check_open()
        towers = check_towers(start_towers, self.num_bases, MAX_HEIGHT)
        numbers = sorted(block_number(name) for tower in towers for name in tower)
        if numbers != list(range(len(numbers))):  # (fuzz24 C5: a lone b5 was placed)
            raise NeurovmError(f"the blocks of a world of {len(numbers)} must be b0 to "
                               f"b{len(numbers) - 1}, as a problem's, got {show(towers)}")
        if seed is not None:  # (whatever the setting: fuzz24 C5)
            from neurovm.trace import checked_seed

            seed = checked_seed(seed, "a world seed")
        self.perturbation = None if self.setting.is_default else draw(self.setting, seed)
        self._gains = [POSITION_GAIN * self.setting.servo_gain_scale] * NUM_JOINTS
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

        cubes = place_cubes(c, towers, self.num_bases, fast=self.fast,
                            sleep_at_reset=self.sleep_at_reset, perturbation=self.perturbation)
        cubes.sort()
        self._cubes = {name: body for _, name, body in cubes}
        self._cube_ids = tuple(body for _, _, body in cubes)
        if cubes and self.settle_steps:
            self._prepare_to_step()  # (the contact threshold is process-wide)
            settle_cubes(c, self.settle_steps)
            set_joint_angles(self._robot, self._zeros, c)  # at rest exactly, as ever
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

    def cubes_touching_arm(self) -> list[str]:
        """The cubes in contact with the arm at the last physics step (held, or brushed)."""
        self._check_open()
        return [name for name, body in self._cubes.items() if pb.getContactPoints(
            bodyA=self._robot, bodyB=body, physicsClientId=self._client)]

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

    def _command(self, angles: Sequence[float], velocities: list[float] | None = None) -> None:
        pb.setJointMotorControlArray(
            self._robot,
            MOVABLE_JOINTS,
            pb.POSITION_CONTROL,
            targetPositions=angles,
            targetVelocities=self._zeros if velocities is None else velocities,
            positionGains=self._gains,
            physicsClientId=self._client,
        )

    def movement_penalty(self) -> float:
        """Paper eq. 11 now (:func:`neurovm.sim.motion.movement_penalty`)."""
        self._check_open()  # (sim30 A1: a closed World's was PyBullet's "Not connected")
        return movement_penalty(self._client, self._robot, self._cube_ids)

    def move_to(self, target: Sequence[float], *, on_step: StepHook | None = None) -> MotionResult:
        """Drive the joints to ``target`` (shape [6], radians) as the paper's system does.

        The commanded angles go linearly in joint space from the current angles to
        ``target`` over ``|target - current| / JOINT_SPEED`` seconds (at least one step;
        ``|.|`` the motion norm), one position-control command per physics step. The
        motion ends with the interpolation; the joints are not waited for.

        Args:
            target: joint angles m1..m6.
            on_step: called as ``on_step(i)`` after physics step i (0-based) of this motion.

        Returns:
            The steps taken and the movement penalty (eq. 12), sampled at steps
            0, 5, 10, ... of the motion and multiplied by PENALTY_STRIDE.
        """
        self._check_open()
        if on_step is not None and not callable(on_step):  # (sim30 A2: "'int' object is not
            raise TypeError(f"on_step must be a function of the step or None, got "  # callable"
                            f"{type(on_step).__name__}")  # after a step was simulated)
        start = self.joint_angles()
        goal = joint_target(target)
        p = self.perturbation
        if p is not None and p.joint_bias.any():
            goal = goal + p.joint_bias  # the servos' calibration error
        path = waypoints(start, goal, self.motion_norm)
        velocity = path_velocity(path, start) if self.feedforward else None
        self._prepare_to_step()
        ran = [0]  # steps simulated so far (gym31 G3: those before a raising on_step count)
        try:
            penalty = drive(self._client, self._robot, self._cube_ids, path, self._command,
                            on_step, velocity, ran)
        finally:
            self.physics_steps += ran[0]
        return MotionResult(steps=len(path), movement_penalty=penalty, joints=self.joint_angles())

    def settle(self, steps: int = 240) -> None:
        """Simulate ``steps`` physics steps holding the last command (cubes come to rest)."""
        from neurovm.trace import checked_count

        steps = checked_count(steps, "steps")  # (fuzz24 C5: -1 took 1 off physics_steps)
        if steps > MAX_SETTLE_STEPS:  # (fuzz28 F1: 2**63 ran for ever)
            raise ValueError(f"steps must be at most {MAX_SETTLE_STEPS}, got {steps}")
        self._check_open()
        self._prepare_to_step()
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=self._client)
        self.physics_steps += steps
