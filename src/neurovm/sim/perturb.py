"""Perturbations of the PyBullet world: a world as hard as the paper's (issue 14, part 3).

Our world is cleaner than the paper's: the cubes sit exactly on their bases and the servos
follow the joint commands as the IK computed them, so the compiled program rarely fails. A
:class:`WorldSetting` names physically plausible departures from that, each a float whose
neutral value (0, or 1 for a scale) changes nothing:

============================  ======  =======  ==================================================
field                         unit    neutral  what
============================  ======  =======  ==================================================
``size_spread``               1       0        each cube's side is s (1 + u), u uniform in +-spread
``mass_spread``               1       0        each cube's mass is m (1 + u), u uniform in +-spread
``friction_scale``            1       1        every cube's lateral friction times this
``servo_bias``                rad     0        per episode, every arm joint target m1..m5 is
                                               offset by its own u uniform in +-bias (a servo that
                                               does not reach the IK pose exactly: calibration)
``grip_bias``                 rad     0        the same for the gripper m6 (the jaws close a
                                               little more or less than the IK says)
``servo_gain_scale``          1       1        the servos' position gain times this (more lag)
``base_jitter``               m       0        each cube starts offset by u, v uniform in +-jitter
                                               in x and y (misaligned towers)
``yaw_jitter``                rad     0        each cube starts turned by u uniform in +-jitter
``servo_offset``              rad     0        every arm joint target m1..m5 offset by a fixed
                                               u uniform in +-offset, the same in every episode
                                               (one robot's calibration error, which the compiled
                                               IK does not know and tuning can learn)
============================  ======  =======  ==================================================

An episode's perturbation is drawn from its *world seed* (:func:`draw`): the joint offsets
from ``[WORLD_STREAM, seed]`` (plus ``servo_offset``'s fixed vector, drawn once from
``[WORLD_STREAM, 2]``, whatever the seed), each cube's own numbers from ``[WORLD_STREAM, seed, n]`` for
block ``b<n>``, so a cube's perturbation does not depend on where it stands or which other
cubes exist. The RVM's and the NVM's episode of one problem under one world seed therefore
meet the same world. With the default setting nothing is drawn and the world is bit for bit
the one of before settings existed.

Standard library and numpy only (the CLI parses settings without loading PyBullet).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields, replace

import numpy as np

from neurovm.errors import NeurovmError, show
from neurovm.limits import MAX_WORLD_SPEC, WORLD_BOUNDS, decimal, typed_misfit

#: First word of every world seed's numpy seed sequence (no other stream starts with it).
WORLD_STREAM = 16_180


@dataclass(frozen=True)
class WorldSetting:
    """Named perturbations of the world (module docstring: units, meaning); neutral values
    change nothing. Bounds: :data:`neurovm.limits.WORLD_BOUNDS`."""

    size_spread: float = 0.0
    mass_spread: float = 0.0
    friction_scale: float = 1.0
    servo_bias: float = 0.0
    grip_bias: float = 0.0
    servo_gain_scale: float = 1.0
    base_jitter: float = 0.0
    yaw_jitter: float = 0.0
    servo_offset: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            lo, hi = WORLD_BOUNDS[f.name]
            # (kin32 X9: numpy's float32 and int64 were "not a number")
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
                raise NeurovmError(f"--world: {f.name} must be a number, got {show(value)}")
            try:
                number = float(value)
            except OverflowError:  # (kin32 X9: 10**400 was float()'s traceback)
                number = math.inf
            if not (math.isfinite(number) and lo <= number <= hi):
                raise NeurovmError(f"--world: {f.name} must be a finite number in "
                                   f"[{lo:g}, {hi:g}], got {show(value)}")
            object.__setattr__(self, f.name, number)

    @property
    def is_default(self) -> bool:
        """Whether every field is neutral (the world of before settings existed)."""
        return self == DEFAULT_WORLD

    @property
    def spec(self) -> str:
        """The canonical text: ``default``, or the non-neutral fields as ``key=value,...`` in
        field order (a preset is written out, so a recorded spec keeps its meaning when a
        preset is recalibrated); ``parse_world(s.spec) == s``."""
        if self.is_default:
            return "default"
        return ",".join(f"{f.name}={getattr(self, f.name)!r}" for f in fields(self)
                        if getattr(self, f.name) != getattr(DEFAULT_WORLD, f.name))


DEFAULT_WORLD = WorldSetting()

#: ``hard``: calibrated so that the compiled NVM's mean symbolic distance per block count
#: lies within +-50 % of the paper's (README "A world as hard as the paper's";
#: benchmarks/calibrate_world.py). Servo offsets alone: every other perturbation tried beside
#: them (jitter, lower friction, lower gain) multiplied the failures of weakly gripped cubes,
#: which raised 3 blocks past the paper's band long before 5 blocks reached it; a gripper
#: offset smaller than the arm's keeps the 3-block failures (mostly jaws closing too little)
#: down while the arm's offsets fail the crowded problems.
HARD_WORLD = WorldSetting(servo_bias=0.04, grip_bias=0.025)

PRESETS = {"default": DEFAULT_WORLD, "hard": HARD_WORLD}
KEYS = tuple(f.name for f in fields(WorldSetting))


def parse_world(text: str) -> WorldSetting:
    """A setting from text: a preset name (``default``, ``hard``), ``key=value,...`` (the
    others neutral), or ``preset,key=value,...`` (the preset, then overrides). One-line
    NeurovmError for unknown names or keys, non-numbers, nan/inf and out-of-range values."""
    if isinstance(text, WorldSetting):
        return text
    if not isinstance(text, str):
        raise NeurovmError(f"--world must be text, got {show(text)}")
    if len(text) > MAX_WORLD_SPEC:
        raise NeurovmError(f"--world: a setting of {len(text):,} characters is too long "
                           f"(at most {MAX_WORLD_SPEC})")
    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in parts):
        raise NeurovmError(f"--world: expected a preset ({', '.join(PRESETS)}) and/or "
                           f"KEY=VALUE items separated by commas, got {show(text)}")
    setting = DEFAULT_WORLD
    if "=" not in parts[0]:
        if parts[0] not in PRESETS:
            raise NeurovmError(f"--world: unknown preset {show(parts[0])} (presets: "
                               f"{', '.join(PRESETS)}; or KEY=VALUE with keys {', '.join(KEYS)})")
        setting, parts = PRESETS[parts[0]], parts[1:]
    changes: dict[str, float] = {}
    for part in parts:
        key, eq, value = (s.strip() for s in part.partition("="))
        if not eq:
            raise NeurovmError(f"--world: {show(part)} is not KEY=VALUE (a preset comes "
                               f"first only)")
        if key not in KEYS:
            raise NeurovmError(f"--world: unknown key {show(key)} (keys: {', '.join(KEYS)})")
        if key in changes:
            raise NeurovmError(f"--world: {key} is given twice; give each key once")
        number = decimal(value)
        if number is None:
            raise NeurovmError(f"--world: {key} must be a number (ASCII digits, e.g. 0.01), "
                               f"got {show(value)}")
        misfit = None if not math.isfinite(number) else typed_misfit(value, *WORLD_BOUNDS[key])
        if misfit == "rounds to 0":  # (fuzz23 C6: size_spread=1e-400 ran as 0)
            raise NeurovmError(f"--world: {key}={value} is too small: it rounds to 0")
        if misfit:  # (and friction_scale=4.0000000000000000001 ran as 4)
            lo, hi = WORLD_BOUNDS[key]
            raise NeurovmError(f"--world: {key} must be a finite number in [{lo:g}, {hi:g}], "
                               f"got {value}")
        changes[key] = number
    return replace(setting, **changes)


# --------------------------------------------------------------------------- one episode's draw


@dataclass(frozen=True)
class CubeDraw:
    """One cube's perturbation: offset (m) in x and y, yaw offset (rad), side (m), mass (kg)."""

    dx: float
    dy: float
    dyaw: float
    side: float
    mass: float


@dataclass(frozen=True)
class Perturbation:
    """One episode's draw from a setting and a world seed."""

    setting: WorldSetting
    seed: int
    joint_bias: np.ndarray  # [6] rad, added to every joint target of the episode

    def cube(self, block: int, side: float, mass: float) -> CubeDraw:
        """Block ``b<block>``'s draw (``side`` and ``mass``: the unperturbed values)."""
        s = self.setting
        u = np.random.default_rng([WORLD_STREAM, self.seed, block]).uniform(-1.0, 1.0, 5)
        return CubeDraw(dx=float(s.base_jitter * u[0]), dy=float(s.base_jitter * u[1]),
                        dyaw=float(s.yaw_jitter * u[2]),
                        side=float(side * (1.0 + s.size_spread * u[3])),
                        mass=float(mass * (1.0 + s.mass_spread * u[4])))


def checked_setting(setting) -> WorldSetting:
    """``setting`` if it is a WorldSetting, else a one-line TypeError (every entry point that
    takes one: draw, solve, rollouts, run_rollouts)."""
    if not isinstance(setting, WorldSetting):
        raise TypeError(f"setting must be a WorldSetting (parse_world), got {show(setting)}")
    return setting


def draw(setting: WorldSetting, seed: int | None, joints: int = 6) -> Perturbation:
    """The perturbation of an episode with world seed ``seed`` (None: 0) under ``setting``."""
    from neurovm.trace import checked_count, checked_seed

    checked_setting(setting)
    seed = 0 if seed is None else checked_seed(seed, "a world seed")
    joints = checked_count(joints, "joints", 1)  # (fuzz26 A13: 0 and -1 failed in numpy)
    u = np.random.default_rng([WORLD_STREAM, seed]).uniform(-1.0, 1.0, joints)
    scale = np.full(joints, setting.servo_bias)
    scale[-1] = setting.grip_bias  # m6, the gripper
    return Perturbation(setting, seed, scale * u + fixed_offset(setting, joints))


def fixed_offset(setting: WorldSetting, joints: int = 6) -> np.ndarray:
    """``servo_offset``'s calibration error [joints] rad: the same in every episode (m6: 0)."""
    from neurovm.trace import checked_count

    checked_setting(setting)  # (kin32 X9: joints=0 failed on an index, -1 in numpy)
    joints = checked_count(joints, "joints", 1)
    u = np.random.default_rng([WORLD_STREAM, 2]).uniform(-1.0, 1.0, joints)
    u[-1] = 0.0
    return setting.servo_offset * u


def world_seed(seed: int, *keys: int) -> int:
    """A world seed for the episode(s) identified by ``keys`` under a run's ``seed`` (e.g.
    ``(blocks, index)`` of a validation trial): a function of these numbers only, never of
    workers or backend."""
    from neurovm.trace import checked_count, checked_seed

    seed = checked_seed(seed)  # (kin32 X9: -1 was numpy's "expected non-negative integer",
    keys = tuple(checked_count(k, "a world seed key") for k in keys)  # True a key, 1.5 its
    return int(np.random.default_rng([WORLD_STREAM, 1, seed, *keys]).integers(2**63 - 1))  # error
