"""One blocks problem, end to end: a machine (RVM or NVM) in closed loop with a world.

The machine's outputs are joint commands: every tick at which a recall into ``jnt`` is
gated open is one motion, and the new ``jnt`` vector is sent to the world (the pose symbol
``tar`` held at that tick names the motion for the symbolic world). The world never feeds
back into the machine (as in the paper), so the machine may run to completion first and the
world replay its motions; the result is the same as interleaving them.
"""

from __future__ import annotations

import functools
import time
from dataclasses import asdict, dataclass, field

import torch

from neurovm.blocks.machine import (
    PROBLEM_CONNECTIONS,
    placeholder_ik,
    problem_memories,
    restack_program,
    towers_from_memory,
)
from neurovm.blocks.problem import (
    Problem,
    pairs_of_relation,
    symbolic_distance,
    symbolic_distance_of_pairs,
)
from neurovm.blocks.symbolic_world import SymbolicWorld
from neurovm.errors import NeurovmError
from neurovm.rvm import RVM, RunResult

MACHINES = ("rvm", "nvm")
SIMS = ("none", "pybullet")


@dataclass
class Motion:
    tick: int
    pose: str
    joints: tuple[float, ...]


@dataclass
class EpisodeResult:
    machine: str
    sim: str
    ticks: int
    outcome: str
    symbolic_distance: int
    final: list[list[str]]  # towers the world ends with
    program_final: list[list[str]]  # towers the program believes in (its obj_at)
    agrees: bool  # world and program agree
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


def ik_table(sim: str, num_bases: int, max_height: int) -> dict[str, tuple[float, ...]]:
    if sim == "pybullet":
        from neurovm.sim.ik import pose_table

        if max_height != 3:
            raise NeurovmError("the PyBullet world has levels 0..3: problems need max_height 3")
        return {k: tuple(float(x) for x in v) for k, v in pose_table(num_bases).items()}
    return placeholder_ik(num_bases, max_height)


@functools.lru_cache(maxsize=8)
def compiled_restack(num_bases: int, max_height: int, sim: str, seed: int = 0):
    """The compiled (float64) NVM of the restacking program; cached per world."""
    from neurovm.nvm import compile_program

    program = restack_program(num_bases, max_height, ik_table(sim, num_bases, max_height))
    return compile_program(program, seed=seed)


@functools.lru_cache(maxsize=8)
def restack_nvm(num_bases: int, max_height: int, sim: str, dtype: str = "float32",
                device: str = "cpu", seed: int = 0):
    from neurovm.nvm import NVM

    return NVM(compiled_restack(num_bases, max_height, sim, seed), getattr(torch, dtype), device)


def problem_weights(nvm, problem: Problem) -> dict[str, torch.Tensor]:
    """The problem as initial weights of loc_of, obj_at, goal (float64, [N, M])."""
    mem = problem_memories(problem)
    return {c: nvm.compiled.compile_memory(c, mem[c]) for c in PROBLEM_CONNECTIONS}


def motions_of(result: RunResult) -> list[Motion]:
    """Joint commands with the pose each was recalled from."""
    tar_writes = sorted(result.outputs.get("tar", []))  # (tick, pose) in tick order
    out = []
    pose, i = "rest", 0
    for t, joints in result.outputs["jnt"]:
        # the pose a motion at tick t recalls is the last one written into tar before t
        while i < len(tar_writes) and tar_writes[i][0] < t:
            pose = tar_writes[i][1]
            i += 1
        out.append(Motion(t, str(pose), tuple(joints)))  # type: ignore[arg-type]
    return out


def run_machine(problem: Problem, machine: str = "rvm", sim: str = "none", *, trace: bool = False,
                dtype: str = "float32", device: str = "cpu", seed: int = 0,
                max_ticks: int = 100_000) -> RunResult:
    """Run the restacking program on one problem; outputs ``jnt`` and ``tar`` recorded."""
    if machine not in MACHINES:
        raise NeurovmError(f"unknown machine {machine!r}: choose rvm or nvm")
    if sim not in SIMS:
        raise NeurovmError(f"unknown sim {sim!r}: choose none or pybullet")
    mem = problem_memories(problem)
    if machine == "rvm":
        program = restack_program(problem.bases, problem.max_height,
                                  ik_table(sim, problem.bases, problem.max_height))
        return RVM(program, mem).run(max_ticks=max_ticks, trace=trace, outputs=("jnt", "tar"))
    nvm = restack_nvm(problem.bases, problem.max_height, sim, dtype, device, seed)
    with torch.no_grad():
        w = problem_weights(nvm, problem)
        run = nvm.run(1, weights=w, max_ticks=max_ticks, record=trace, outputs=("jnt", "tar"))
    res = run.result(0)
    # decode the recorded tar activity into pose symbols
    tar_codec = nvm.compiled.codecs["tar"]
    res.outputs["tar"] = [
        (t, tar_codec.decode(torch.tensor(v).numpy())[0] or "?") for t, v in res.outputs["tar"]
    ]
    return res


def solve(problem: Problem, machine: str = "rvm", sim: str = "none", *, seed: int = 0,
          dtype: str = "float32", device: str = "cpu", world=None, record: str | None = None,
          trace: bool = False) -> tuple[EpisodeResult, RunResult]:
    """Solve ``problem`` with ``machine`` in the world ``sim``; returns the episode and the run."""
    t0 = time.perf_counter()
    res = run_machine(problem, machine, sim, trace=trace, dtype=dtype, device=device, seed=seed)
    motions = motions_of(res)
    program_final = towers_from_memory(res.memories.get("obj_at", {}), problem.bases,
                                       problem.max_height)
    penalties: list[float] = []
    errors: list[str] = []
    steps = 0
    if sim == "none":
        w = SymbolicWorld(problem)
        for m in motions:
            e = w.apply(m.pose)
            if e is not None:
                errors.append(str(e))
        final = w.towers()
        penalty = None
        dist = symbolic_distance(problem.goal, final)
    else:
        final, penalties, steps, pairs = run_physics(problem, motions, world=world,
                                                     record=record)
        penalty = float(sum(penalties))
        dist = symbolic_distance_of_pairs(problem.goal, pairs)  # eq. 10, not the towers
    ep = EpisodeResult(
        machine=machine, sim=sim, ticks=res.ticks, outcome=res.outcome,
        symbolic_distance=dist, final=final, program_final=program_final,
        agrees=[list(t) for t in final] == program_final, motions=len(motions),
        movement_penalty=penalty, seconds=time.perf_counter() - t0,
        network_seconds=res.seconds, world_errors=errors, poses=[m.pose for m in motions],
        penalties=penalties, physics_steps=steps, message=res.message,
    )
    return ep, res


def final_pairs(world) -> set[tuple[str, str]]:
    """The on-top pairs of eq. 10 on the world's cube positions now (paper §3.4)."""
    return pairs_of_relation(world.on_top())


def run_physics(problem: Problem, motions: list[Motion], *, world=None, record: str | None = None,
                noise=None):
    """Replay joint commands in PyBullet.

    Returns (final towers, penalty per motion, steps, final on-top pairs): the symbolic
    distance is computed from the pairs (eq. 10 on the final cube positions); the towers
    reading is for pictures only.

    ``noise`` (optional) is added to each command, as the policy's exploration in training.
    """
    from neurovm.sim.world import World

    own = world is None
    w = World(problem.bases) if own else world
    recorder = None
    try:
        w.reset([list(t) for t in problem.start])
        if record is not None:
            from neurovm.sim.render import MotionRecorder

            recorder = MotionRecorder(w, start_towers=[list(t) for t in problem.start],
                                      goal_towers=[list(t) for t in problem.goal])
            recorder.capture()
        penalties = []
        steps = 0
        for i, m in enumerate(motions):
            target = m.joints if noise is None else tuple(float(a + b) for a, b in zip(m.joints, noise[i]))
            r = w.move_to(target, on_step=recorder.on_step if recorder else None)
            penalties.append(float(r.movement_penalty))
            steps += r.steps
        final = w.towers()
        pairs = final_pairs(w)
        if recorder is not None:
            recorder.save(record)
        return final, penalties, steps, pairs
    finally:
        if own:
            w.close()
