"""One blocks problem end to end: the machine side, then the world side (``--sim``)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

from neurovm.blocks.distance import on_top_pairs
from neurovm.blocks.machine import towers_from_memory
from neurovm.blocks.problem import Problem, symbolic_distance
from neurovm.blocks.symbolic_world import SymbolicWorld
from neurovm.episode.machine import machine_commands
from neurovm.episode.rollout import rollout
from neurovm.rvm import RunResult
from neurovm.sim.perturb import DEFAULT_WORLD, WorldSetting, checked_setting

if TYPE_CHECKING:
    from neurovm.sim.world import World


@dataclass
class EpisodeResult:
    machine: str
    sim: str
    ticks: int
    outcome: str
    symbolic_distance: int  # paper §3.4; in PyBullet from the final eq. 10 pairs
    final: list[list[str]]  # towers the world ends with (in PyBullet: read for pictures)
    program_final: list[list[str]]  # towers the program believes in (its obj_at)
    agrees: bool  # world and program agree: the same towers on the same bases and the same
    # on-top pairs (eq. 10), not only pictures
    missing_pairs: list[list[str]]  # goal pairs [below, above] the world does not hold
    motions: int
    movement_penalty: float | None
    seconds: float  # whole episode
    network_seconds: float  # the machine alone
    world_errors: list[str] = field(default_factory=list)
    poses: list[str] = field(default_factory=list)
    penalties: list[float] = field(default_factory=list)  # per motion (eq. 12)
    physics_steps: int = 0
    message: str = ""

    def to_json(self) -> dict:
        return asdict(self)


def _check_world_arguments(problem: Problem, sim: str, world, record, world_seed,
                           setting) -> None:
    """fuzz28 B2: with ``sim="none"`` a recording asked for was silently not made, and a
    junk world or world_seed went unread; in PyBullet each is checked for its type (sim30
    A5: the setting too, and a world of other bases before the machine runs)."""
    import os

    from neurovm.trace import checked_seed

    checked_setting(setting)  # (sim30 A5)
    if sim == "none":
        for name, value in (("record", record), ("world", world), ("world_seed", world_seed),
                            ("setting", None if setting.is_default else setting)):
            if value is not None:
                raise ValueError(f"{name} is for sim='pybullet': the symbolic world has none")
        return
    if world is not None:
        from neurovm.sim.world import World

        if not isinstance(world, World):
            raise TypeError(f"world must be a World or None, got {type(world).__name__}")
        if world.num_bases != problem.bases:
            raise ValueError(f"world has {world.num_bases} bases, the problem {problem.bases}")
    if record is not None and not isinstance(record, (str, os.PathLike)):
        raise TypeError(f"record must be a file path (.gif or .mp4), got {type(record).__name__}")
    if record is not None:  # (rec33 X7: a .png, no folder, a FIFO: found after the episode)
        from neurovm.out_paths import check_out_file
        from neurovm.sim.render import VIDEO_SUFFIXES, video_backend

        video_backend(check_out_file(record, VIDEO_SUFFIXES, "record"), f"record {record}")
    if world_seed is not None:
        checked_seed(world_seed, "world_seed")


def solve(problem: Problem, machine: str = "rvm", sim: str = "none", *, seed: int = 0,
          dtype: str = "float32", device: str = "cpu", world: World | None = None,
          record: str | None = None, trace: bool = False,
          setting: WorldSetting = DEFAULT_WORLD,
          world_seed: int | None = None) -> tuple[EpisodeResult, RunResult]:
    """Solve ``problem`` with ``machine`` in the world ``sim``; returns the episode and the run.

    ``world`` (PyBullet only) is reused when given (with its own setting), else one is made
    under ``setting`` and closed; ``world_seed`` draws the episode's perturbations
    (:mod:`neurovm.sim.perturb`); ``record`` writes the episode as a .gif or .mp4.
    """
    if not isinstance(problem, Problem):  # (fuzz16 B1: AttributeError deep inside)
        raise TypeError(f"problem must be one of the Problem objects (Problem.from_json, "
                        f"load_problem), got {type(problem).__name__}")
    _check_world_arguments(problem, sim, world, record, world_seed, setting)
    t0 = time.perf_counter()
    run = machine_commands([problem], machine, sim=sim, trace=trace, dtype=dtype, device=device,
                           seed=seed)
    res, commands = run.result(0), run.commands[0]
    program_final = towers_from_memory(res.memories.get("obj_at", {}), problem.bases,
                                       problem.max_height)
    penalties: list[float] = []
    errors: list[str] = []
    steps = 0
    penalty = None
    if sim == "none":
        w = SymbolicWorld(problem)
        errors = [str(e) for e in w.apply_all(commands.poses)]
        final = w.towers()
        dist = symbolic_distance(problem.goal, final)
        pairs = on_top_pairs(final)
    else:
        from neurovm.sim.world import World

        own = world is None
        physical = World(problem.bases, setting=setting) if own else world
        try:
            ro = rollout(physical, problem, commands.joints, frames=record is not None,
                         world_seed=world_seed)
        finally:
            if own:
                physical.close()
        if ro.recording is not None and record is not None:
            ro.recording.save(record)
        final, penalties, steps = ro.final, ro.penalties.tolist(), ro.physics_steps
        penalty = float(sum(penalties))
        dist = ro.symbolic_distance(problem.goal)  # eq. 10 pairs, not the towers reading
        pairs = set(ro.pairs)
    ep = EpisodeResult(
        machine=machine, sim=sim, ticks=res.ticks, outcome=res.outcome,
        symbolic_distance=dist, final=final, program_final=program_final,
        agrees=([list(t) for t in final] == program_final
                and pairs == on_top_pairs(program_final)),
        missing_pairs=[list(p) for p in sorted(on_top_pairs(problem.goal) - pairs)],
        motions=len(commands),
        movement_penalty=penalty, seconds=time.perf_counter() - t0,
        network_seconds=res.seconds, world_errors=errors, poses=list(commands.poses),
        penalties=penalties, physics_steps=steps, message=res.message,
    )
    return ep, res
