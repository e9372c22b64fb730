"""The world side of an episode: world + joint commands (+ exploration noise) -> a rollout.

A rollout replays T joint commands in a PyBullet :class:`~neurovm.sim.world.World` from the
problem's start: each command is one motion (linear interpolation in joint space, eq. 11-12
movement penalty sampled along it). The symbolic distance (paper §3.4) is computed from the
eq. 10 on-top pairs of the final cube positions, never from a towers reading: a cube knocked
off its tower and lying beside it is on top of nothing. ``World.towers()`` is kept in the
rollout for pictures and messages only.

:func:`rollouts` runs one problem's noiseless episode and its noisy ones (training,
evaluation) in one process; :func:`run_rollouts` fans problems out to worker processes.

World settings (:mod:`neurovm.sim.perturb`): every episode may be given a *world seed*, which
draws its perturbations (servo offsets, cube placement, sizes...). Callers draw the seeds in
problem order from their run's seed (never depending on workers or backend), like the
exploration noise; episodes that share a world seed (the RVM's and the NVM's of one problem,
the compiled and the tuned weights' of one held-out problem) meet the same world. Under the
default setting the seeds change nothing.
"""

from __future__ import annotations

import atexit
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from neurovm.blocks.problem import Problem, pairs_of_relation, symbolic_distance_of_pairs
from neurovm.errors import NeurovmError, show
from neurovm.sim.perturb import DEFAULT_WORLD, WorldSetting, checked_setting
from neurovm.trace import checked_bool

if TYPE_CHECKING:
    from neurovm.sim.render import MotionRecorder
    from neurovm.sim.world import World


@dataclass
class Rollout:
    """What one episode did in the world.

    Attributes:
        penalties: movement penalty of every motion ``[T]`` (eq. 12).
        pairs: the on-top pairs ``(below, above)`` of eq. 10 on the final cube positions.
        final: the towers read from the final positions (pictures, messages; not the metric).
        physics_steps: physics steps simulated.
        trajectory: on request, the gripper point after every physics step ``[S, 3]`` (m).
        recording: on request, the recorder holding the frames (``recording.frames``,
            ``recording.save(path)``).
        motion_steps: ``[T + 1]`` where each motion starts: motion i ran physics steps
            ``motion_steps[i] .. motion_steps[i + 1] - 1`` (0-based, over the episode).
        cube_path: on request (``cubes=True``), every cube's centre ``[S + 1, n_cubes, 3]``
            (m): row 0 at the reset, row s + 1 after physics step s; cubes in
            :attr:`cube_names` order.
        cube_names: the blocks of ``cube_path``'s columns (block-number order).
    """

    penalties: np.ndarray
    pairs: frozenset[tuple[str, str]]
    final: list[list[str]]
    physics_steps: int
    trajectory: np.ndarray | None = None
    recording: MotionRecorder | None = None
    motion_steps: np.ndarray | None = None
    cube_path: np.ndarray | None = None
    cube_names: tuple[str, ...] = ()

    def symbolic_distance(self, goal: Sequence[Sequence[str]]) -> int:
        """Paper §3.4 from the eq. 10 pairs: goal pairs the world does not hold."""
        return symbolic_distance_of_pairs(goal, self.pairs)

    @property
    def frames(self) -> list[np.ndarray] | None:
        """Recorded frames ``[H, W, 3]`` uint8, when ``frames=True``."""
        return None if self.recording is None else self.recording.frames


def final_pairs(world: World) -> frozenset[tuple[str, str]]:
    """The on-top pairs of eq. 10 on the world's cube positions now (paper §3.4)."""
    from neurovm.sim import world as sim_world

    if not isinstance(world, sim_world.World):  # (api35 X12: "no attribute 'on_top'")
        raise TypeError(f"world must be a World, got {type(world).__name__}")
    return frozenset(pairs_of_relation(world.on_top()))


def rollout(world: World, problem: Problem, joints: np.ndarray, *,
            noise: np.ndarray | None = None, trajectory: bool = False,
            frames: bool = False, cubes: bool = False,
            recorder: MotionRecorder | None = None,
            world_seed: int | None = None) -> Rollout:
    """Reset ``world`` to ``problem.start`` and execute the joint commands.

    Args:
        world: a PyBullet world with ``problem.bases`` bases (reset here, so reusable).
        problem: gives the start towers (and the goal for the recording's strip).
        joints: the commands ``[T, 6]`` radians (``Commands.joints``).
        noise: exploration added to the commands ``[T, 6]`` (eq. 13: theta = v + eps z).
        trajectory: also record the gripper point after every physics step.
        frames: also record frames (every 8 physics steps, and one of the end) with start
            and goal drawn under.
        cubes: also record every cube's position after every physics step (``cube_path``).
        recorder: a recorder of one's own (anything with ``on_step(i)``, e.g. one that films
            a window of steps) instead of the one ``frames`` makes; it is returned as
            ``recording``.
        world_seed: draws the episode's perturbations under ``world.setting`` (ignored by the
            default setting).
    """
    if not isinstance(problem, Problem):  # (fuzz16 B1: AttributeError deep inside)
        raise TypeError(f"problem must be a Problem, got {type(problem).__name__}")
    from neurovm.sim import world as sim_world

    if not isinstance(world, sim_world.World):  # (fuzz22 C2: None failed deep inside)
        raise TypeError(f"world must be a World, got {type(world).__name__}")
    if world.num_bases != problem.bases:  # (sim30 A4: "towers must be a list of 5 towers")
        raise ValueError(f"world has {world.num_bases} bases, the problem {problem.bases}")
    from neurovm.sim.motion import angle_array

    given = joints
    joints = angle_array(joints, "joints")  # (api35 X5: bools, complex; torch with grad)
    z = None if noise is None else angle_array(noise, "noise")
    try:  # (fuzz22 C2: None, 0.5, "abc" or a ragged list failed in numpy)
        if joints is None or (z is None and noise is not None):
            raise TypeError  # (no command: a machine that faulted, [0, 6])
        joints = joints.reshape(len(joints), 6) if joints.size else joints.reshape(0, 6)
        z = None if z is None else z.reshape(joints.shape)
    except (TypeError, ValueError):
        joints = given
        raise ValueError(f"joints must be [T, 6] angles and noise None or [T, 6] (the same "
                         f"T), real numbers (no bools, complex or text), got "
                         f"{str(joints)[:40]!r} and noise {str(noise)[:40]!r}") from None
    trajectory, frames, cubes = (checked_bool(trajectory, "trajectory"),  # (fuzz28 F1:
                                 checked_bool(frames, "frames"), checked_bool(cubes, "cubes"))
    if recorder is not None and not callable(getattr(recorder, "on_step", None)):
        raise TypeError(f"recorder must have an on_step(i) method (a MotionRecorder) or be "
                        f"None, got {show(recorder)}")  # (fuzz28 F1: failed after the reset)
    targets = joints if z is None else joints + z
    start = [list(t) for t in problem.start]
    world.reset(start, seed=world_seed)
    own_recorder = recorder is None and frames
    if own_recorder:
        from neurovm.sim.render import MotionRecorder

        recorder = MotionRecorder(world, start_towers=start,
                                  goal_towers=[list(t) for t in problem.goal])
        recorder.capture()
    path: list[np.ndarray] | None = [] if trajectory else None
    names = tuple(world.cube_ids) if cubes else ()
    cube_rows: list[np.ndarray] | None = [_cube_row(world, names)] if cubes else None
    hook = _hook(world, recorder, path, cube_rows, names)
    penalties = np.zeros(len(targets))
    starts = np.zeros(len(targets) + 1, dtype=np.int64)
    steps = 0
    for i, target in enumerate(targets):
        motion = world.move_to(tuple(float(a) for a in target), on_step=hook)
        penalties[i] = float(motion.movement_penalty)
        steps += motion.steps
        starts[i + 1] = steps
    if own_recorder and steps % recorder.every:  # (rec33 X4: the last frame was up to 7
        recorder.capture()  # physics steps before the end, not the final towers)
    return Rollout(penalties, final_pairs(world), world.towers(), steps,
                   None if path is None else np.array(path).reshape(-1, 3), recorder, starts,
                   None if cube_rows is None else np.array(cube_rows).reshape(-1, len(names), 3),
                   names)


def _cube_row(world: World, names: tuple[str, ...]) -> np.ndarray:
    positions = world.block_positions()
    return np.array([positions[n] for n in names]).reshape(len(names), 3)


def _hook(world: World, recorder: MotionRecorder | None, path: list | None,
          cube_rows: list | None = None, names: tuple[str, ...] = ()):
    if recorder is None and path is None and cube_rows is None:
        return None

    def on_step(i: int) -> None:
        if path is not None:
            path.append(world.gripper_point())
        if cube_rows is not None:
            cube_rows.append(_cube_row(world, names))
        if recorder is not None:
            recorder.on_step(i)

    return on_step


# --------------------------------------------------------------------------- many episodes

_WORLDS: dict[tuple, Any] = {}  # per process: (num_bases, setting) -> World, made on first use


def process_world(num_bases: int, setting: WorldSetting = DEFAULT_WORLD) -> World:
    """This process's PyBullet world with ``num_bases`` bases under ``setting`` (worker
    processes reuse it)."""
    world = _WORLDS.get((num_bases, setting))
    if world is None or world.closed:  # (sim30 A8: one closed by a caller was handed
        # out, closed, for the rest of the process)
        from neurovm.sim.world import World

        if not _WORLDS:  # close them before interpreter teardown half-unloads pybullet
            atexit.register(_close_process_worlds)
        world = _WORLDS[num_bases, setting] = World(num_bases, setting=setting)
    return world


def _close_process_worlds() -> None:
    while _WORLDS:
        _WORLDS.popitem()[1].close()


@dataclass
class Rollouts:
    """One problem's episodes: row 0 noiseless, then one per noise matrix.

    Attributes:
        penalties: ``[1 + K, T]`` movement penalty per motion (eq. 12).
        distance: ``[1 + K]`` symbolic distance from the final eq. 10 pairs.
        steps: ``[1 + K]`` physics steps.
    """

    penalties: np.ndarray
    distance: np.ndarray
    steps: np.ndarray


def rollouts(problem: Problem, joints: np.ndarray, noise: np.ndarray, *,
             world: World | None = None, setting: WorldSetting = DEFAULT_WORLD,
             world_seeds: Sequence[int] | None = None) -> Rollouts:
    """The noiseless episode of ``joints`` ``[T, 6]``, then one per row of ``noise``
    ``[K, T, 6]`` (K may be 0), in ``world`` (default: this process's under ``setting``).

    ``world_seeds``: one world seed per episode ``[1 + K]`` (None: every episode seed None).
    """
    if not isinstance(problem, Problem):  # (fuzz23 C2: None failed on problem.bases)
        raise TypeError(f"problem must be a Problem (Problem.from_json, load_problem), got "
                        f"{type(problem).__name__}")
    checked_setting(setting)  # (sim30 A9)
    world = world if world is not None else process_world(problem.bases, setting)
    joints, noise = episode_arrays(joints, noise)
    episodes = [None, *noise]
    seeds = [None] * len(episodes) if world_seeds is None else _seeds(world_seeds)
    if len(seeds) != len(episodes):
        raise NeurovmError(f"world_seeds: {len(episodes)} episodes need as many seeds, "
                           f"got {len(seeds)}")
    runs = [rollout(world, problem, joints, noise=z, world_seed=s)
            for z, s in zip(episodes, seeds)]
    return Rollouts(
        np.array([r.penalties for r in runs], dtype=np.float64).reshape(len(runs), len(joints)),
        np.array([r.symbolic_distance(problem.goal) for r in runs], dtype=np.float64),
        np.array([r.physics_steps for r in runs], dtype=np.int64),
    )


def episode_arrays(joints: object, noise: object, where: str = "") -> tuple[np.ndarray, np.ndarray]:
    """One problem's joints ``[T, 6]`` and noise ``[K, T, 6]`` as float64 arrays, else a
    TypeError or ValueError naming them (``where``: which problem; fuzz22 B3: one episode's
    [T, 6] ran T episodes; api35 X5: a torch tensor that requires grad failed in torch, and
    in run_rollouts' workers as a JobFailed)."""
    from neurovm.sim.motion import angle_array

    flat = angle_array(joints, f"joints{where}")
    if flat is None or flat.size % 6:
        raise ValueError(f"joints{where} must be [T, 6] angles, real numbers (no bools, "
                         f"complex or text), got {str(joints)[:40]!r}")
    flat, z = flat.reshape(-1, 6), angle_array(noise, f"noise{where}")
    if z is None or z.ndim != 3 or z.shape[1:] != flat.shape:
        raise ValueError(f"noise{where} must be [K, T, 6] for joints of {len(flat)} motions "
                         f"(K noisy episodes, K may be 0), got shape {np.shape(noise)}")
    return flat, z


def _seeds(world_seeds: Sequence[int]) -> list[int]:
    """Each a whole number from 0 to 2**63 - 1, as ``--seed`` (fuzz23 C3: ``int(s)`` took 1.7
    as 1, "12" as the seeds 1 and 2, and 2**70); a numpy array of them too (fuzz25 B1)."""
    if isinstance(world_seeds, np.ndarray) and world_seeds.ndim == 1:
        world_seeds = world_seeds.tolist()
    elif isinstance(world_seeds, Iterator):  # (a generator: taken once, as a list)
        world_seeds = list(world_seeds)
    if isinstance(world_seeds, (str, bytes)) or not isinstance(world_seeds, Sequence):
        raise TypeError(f"world_seeds must be a list of integers, got {show(world_seeds)}")
    from neurovm.trace import checked_seed

    return [checked_seed(s, "each of world_seeds") for s in world_seeds]


def _rollouts_job(problem, joints, noise, setting, seeds) -> Rollouts:
    return rollouts(problem, joints, noise, setting=setting, world_seeds=seeds)


def expected_steps(joints: np.ndarray, norm: str | None = None) -> int:
    """About how many physics steps a noiseless episode of ``joints`` [T, 6] takes: the
    motions' durations from the rest pose, each from the last command (an episode's motions
    start from the measured angles, a little off the command)."""
    from neurovm.sim.motion import DEFAULT_MOTION_NORM, MAX_JOINT_TARGET, motion_steps

    path = np.vstack([np.zeros((1, 6)), np.asarray(joints, dtype=float).reshape(-1, 6)])
    path = np.clip(np.nan_to_num(path), -MAX_JOINT_TARGET, MAX_JOINT_TARGET)  # (an estimate:
    # a command the world refuses is refused by the rollout, in its worker)
    deltas = np.diff(path, axis=0)  # [T, 6]
    return sum(motion_steps(d, norm or DEFAULT_MOTION_NORM) for d in deltas)


def run_rollouts(problems: Sequence[Problem], joints: Sequence[np.ndarray],
                 noise: Sequence[np.ndarray], *, workers: int | None = None,
                 backend: str = "local", address: str | None = None,
                 setting: WorldSetting = DEFAULT_WORLD,
                 world_seeds: Sequence[Sequence[int]] | None = None) -> list[Rollouts]:
    """:func:`rollouts` of every problem in parallel (:func:`neurovm.parallel.run_jobs`), in
    problem order; raises JobFailed if a problem's physics keeps failing. ``world_seeds``:
    per problem, one world seed per episode (None: no seeds)."""
    from neurovm.parallel import JobFailed, run_jobs

    if isinstance(problems, Problem):  # (fuzz23 C2, as machine_commands)
        raise TypeError("problems must be a list of Problem objects: one problem as [problem]")
    checked_setting(setting)  # (sim30 A9)
    if world_seeds is not None and len(world_seeds) != len(problems):
        raise NeurovmError(f"world_seeds: {len(problems)} problems need as many seed lists, "
                           f"got {len(world_seeds)}")
    if world_seeds is not None:  # (checked here, not in a worker)
        world_seeds = [None if s is None else _seeds(s) for s in (  # (None: no seeds there)
            list(world_seeds) if isinstance(world_seeds, np.ndarray) else world_seeds)]
    if not len(problems) == len(joints) == len(noise):  # (fuzz22 B3: zip dropped the rest)
        raise ValueError(f"{len(problems)} problems need as many joints and noise arrays, got "
                         f"{len(joints)} and {len(noise)}")
    pairs = [episode_arrays(j, z, f"[{i}]") for i, (j, z) in enumerate(zip(joints, noise))]
    joints, noise = [j for j, _ in pairs], [z for _, z in pairs]  # (checked here, api35 X5)
    if setting.is_default and world_seeds is None:
        jobs = list(zip(problems, joints, noise))
        fn = rollouts
    else:
        seeds = world_seeds if world_seeds is not None else [None] * len(problems)
        jobs = [(p, j, z, setting, s) for p, j, z, s in zip(problems, joints, noise, seeds)]
        fn = _rollouts_job
    # Longest first, so that no worker is left with a long problem while the others idle
    # (a 16-problem batch on 2 workers ends 3.4 % after its ideal in random order, 0.9 %
    # longest first); the results go back in problem order, so the order changes nothing else.
    order = sorted(range(len(jobs)), key=lambda i: -expected_steps(joints[i]))
    results: list = [None] * len(jobs)
    for k, res in run_jobs(fn, [jobs[i] for i in order], workers=workers, backend=backend,
                           address=address):
        i = order[k]
        if isinstance(res, JobFailed):  # a refused command is the caller's bad input
            raise (NeurovmError if res.bad_input else JobFailed)(f"physics of problem {i}: {res}")
        results[i] = res
    return results
