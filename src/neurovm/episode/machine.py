"""The machine side of an episode: problems + weights -> joint commands, batched over problems.

Every tick at which a recall into ``jnt`` is gated open is one *motion*: the new ``jnt``
vector v_jnt is a joint command ``[6]`` (radians) for the world, and the pose symbol last
written into ``tar`` before that tick names it (for the symbolic world). The world never
feeds back into the machine (as in the paper), so the machine runs to completion first.

The RVM runs each problem on its own and needs no torch; the NVM runs a batch of problems
at once, one instance each: the problem enters as per-instance weights of ``loc_of``,
``obj_at``, ``goal`` (:mod:`neurovm.blocks.encode`), built from one
:func:`~neurovm.blocks.machine.problem_memories` per problem and run.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from neurovm.blocks.machine import (
    PROBLEM_CONNECTIONS,
    checked_size,
    placeholder_ik,
    problem_memories,
    restack_program,
)
from neurovm.blocks.problem import Problem
from neurovm.blocks.vocabulary import MAX_HEIGHT, NUM_JOINTS, REST
from neurovm.errors import NeurovmError
from neurovm.runner import check_device  # (api35 X2: one check, run_program's too)
from neurovm.rvm import RVM, RunResult
from neurovm.trace import UNDECODABLE, checked_bool, checked_count, checked_seed

if TYPE_CHECKING:
    import torch

    from neurovm.nvm import NVM, CompiledNVM

MACHINES = ("rvm", "nvm")
SIMS = ("none", "pybullet")
DEFAULT_MAX_TICKS = 100_000  # a restacking run takes < 1,300 ticks


@dataclass(frozen=True)
class Commands:
    """One problem's joint commands, T motions.

    Attributes:
        joints: v_jnt at every motion ``[T, 6]`` float64, radians (what the world executes).
        ticks: the tick of each motion ``[T]``.
        poses: the pose symbol each motion was recalled from ``[T]`` (``"?"``: undecodable).
        means: the same ``[T, 6]`` as a torch tensor carrying the autograd graph back to
            the weights (NVM runs with ``grad=True``: the policy's means of eq. 13), else None.
    """

    joints: np.ndarray
    ticks: tuple[int, ...]
    poses: tuple[str, ...]
    means: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.ticks)


@dataclass
class MachineRun:
    """The machine side of a batch of episodes: per problem, its commands and its run.

    ``result(i)`` gives problem i's full :class:`~neurovm.rvm.RunResult` (final registers,
    plastic memories, trace when recorded; ``outputs["tar"]`` as pose symbols), decoded on
    first request: training needs only the commands.
    """

    machine: str
    problems: list[Problem]
    commands: list[Commands]
    ticks: list[int]
    outcomes: list[str]
    seconds: float  # the machine alone, whole batch
    _result: Callable[[int], RunResult] = field(repr=False)
    _results: dict[int, RunResult] = field(default_factory=dict, repr=False)

    def result(self, i: int = 0) -> RunResult:
        """Problem ``i``'s run: an int from 0 to P - 1, else a TypeError or IndexError (api35
        X4: the RVM's took -1 as the last and True as 1, "0" failed in its list)."""
        import numbers

        if isinstance(i, bool) or not isinstance(i, numbers.Integral):
            raise TypeError(f"problem index must be an int, got {type(i).__name__}")
        if not 0 <= i < len(self.problems):
            raise IndexError(f"problem {i} of a run of {len(self.problems)}")
        i = int(i)
        if i not in self._results:
            self._results[i] = self._result(i)
        return self._results[i]


# --------------------------------------------------------------------------- the programs


def check_pybullet_problem(num_bases: int, max_height: int, *,
                           instead: str = "with --sim none") -> None:
    """One NeurovmError line where a problem does not fit the PyBullet world: 2 bases or
    more, and ``max_height`` 3 (towers of up to 3 cubes, the perch one level above them).
    ``instead``: how the message says to run it without physics (prob30 A3: render, which
    has no --sim, was told "run it with --sim none")."""
    if max_height != MAX_HEIGHT:
        raise NeurovmError(f"the PyBullet world stacks towers of up to {MAX_HEIGHT} cubes (its "
                           f"perch is one level above them): problems need max_height "
                           f"{MAX_HEIGHT}, this one has {max_height} (lower towers may declare "
                           f"{MAX_HEIGHT}; taller ones run {instead})")
    if num_bases < 2:
        raise NeurovmError(f"the PyBullet world needs at least 2 bases: this problem has "
                           f"{num_bases} (run it {instead})")


def ik_table(sim: str, num_bases: int, max_height: int = MAX_HEIGHT, *,
             method: str | None = None) -> dict[str, tuple[float, ...]]:
    """The ``ik`` memory: PyBullet inverse kinematics with pose ``method`` (one of
    ``neurovm.sim.ik.POSE_METHODS``; None: its default), or placeholders for ``--sim none``."""
    num_bases, max_height = _checked_world(num_bases, max_height, sim)
    if sim == "pybullet":
        from neurovm.sim.ik import pose_table

        check_pybullet_problem(num_bases, max_height)
        table = pose_table(num_bases) if method is None else pose_table(num_bases, method)
        return {k: tuple(float(x) for x in v) for k, v in table.items()}
    return placeholder_ik(num_bases, max_height)


def compiled_restack(num_bases: int, max_height: int, sim: str, seed: int = 0, *,
                     pose_method: str | None = None) -> CompiledNVM:
    """The compiled (float64) NVM of the restacking program; cached per world and pose table
    (the seed checked first: fuzz28 B3, 0.0 and False found seed 0's entry in the cache)."""
    seed = checked_seed(seed)
    num_bases, max_height = _checked_world(num_bases, max_height, sim)
    return _compiled_restack(num_bases, max_height, sim, seed, pose_method)


def _checked_world(num_bases: object, max_height: object, sim: object) -> tuple[int, int]:
    """(grad32 X5: sim="pybulet" or None ran the placeholder poses of ``--sim none``, and
    "3" bases or a list for a device failed in the cache: "unhashable type: 'list'".)"""
    if not isinstance(sim, str) or sim not in SIMS:
        raise ValueError(f"sim must be 'none' or 'pybullet', got {sim!r:.40}")
    return checked_size(num_bases, max_height)


@functools.lru_cache(maxsize=8)
def _compiled_restack(num_bases, max_height, sim, seed, pose_method) -> CompiledNVM:
    from neurovm.nvm import compile_program

    ik = ik_table(sim, num_bases, max_height, method=pose_method)
    return compile_program(restack_program(num_bases, max_height, ik), seed=seed)


def restack_nvm(num_bases: int, max_height: int, sim: str, dtype: str = "float32",
                device: str = "cpu", seed: int = 0, *,
                pose_method: str | None = None) -> NVM:
    """The restacking NVM as tensors of ``dtype`` on ``device``; cached (seed checked first)."""
    seed = checked_seed(seed)
    num_bases, max_height = _checked_world(num_bases, max_height, sim)
    if not isinstance(dtype, str) or dtype not in ("float16", "float32", "float64"):
        raise TypeError(f"dtype must be 'float16', 'float32' or 'float64' (a name), got "
                        f"{dtype!r:.40}")  # (grad32 X5: torch.float64 failed in getattr)
    check_device(device)
    return _restack_nvm(num_bases, max_height, sim, dtype, device, seed, pose_method)


@functools.lru_cache(maxsize=8)
def _restack_nvm(num_bases, max_height, sim, dtype, device, seed, pose_method) -> NVM:
    import torch

    from neurovm.nvm import NVM

    compiled = compiled_restack(num_bases, max_height, sim, seed, pose_method=pose_method)
    return NVM(compiled, getattr(torch, dtype), device)


# --------------------------------------------------------------------------- commands


def commands_of(jnt: Sequence[tuple[int, Any]], tar: Sequence[tuple[int, str]],
                means: torch.Tensor | None = None) -> Commands:
    """Commands from the recorded ``jnt`` recalls and ``tar`` writes, each ``(tick, value)``."""
    tar_writes = sorted(tar, key=lambda w: w[0])  # (tick, pose) in tick order
    poses, pose, i = [], REST, 0
    for t, _ in jnt:
        # the pose a motion at tick t recalls is the last one written into tar before t
        while i < len(tar_writes) and tar_writes[i][0] < t:
            pose = tar_writes[i][1]
            i += 1
        poses.append(str(pose))
    joints = np.array([np.asarray(v, dtype=np.float64) for _, v in jnt]).reshape(-1, NUM_JOINTS)
    return Commands(joints, tuple(t for t, _ in jnt), tuple(poses), means)


def machine_commands(
    problems: Sequence[Problem],
    machine: str = "nvm",
    *,
    sim: str = "pybullet",
    weights: Mapping[str, torch.Tensor] | None = None,
    grad: bool = False,
    trace: bool = False,
    dtype: str = "float32",
    device: str = "cpu",
    seed: int = 0,
    max_ticks: int = DEFAULT_MAX_TICKS,
    pose_method: str | None = None,
) -> MachineRun:
    """Run the restacking program on every problem: the machine side of their episodes.

    Args:
        problems: solvable problems (at most one block per base); for the NVM, all on the
            same number of bases (one network runs them as a batch).
        machine: ``"rvm"`` (symbolic, no torch) or ``"nvm"``.
        sim: the world whose ``ik`` table the program holds: ``"pybullet"`` or ``"none"``.
        weights: NVM only: initial weights to use instead of the compiled W(0), ``[N, M]``
            shared by the batch (e.g. trained or trainable Omega).
        grad: NVM only: run under autograd, so ``Commands.means`` carries the graph back
            through every tick to ``weights`` that require grad.
        trace: record traces (``result(i).trace``).
        dtype, device, seed: the NVM's precision, torch device and compilation seed.
        max_ticks: stop a run that has not halted by then.
        pose_method: the PyBullet pose table the program holds (``neurovm.sim.ik``; None:
            its default, the only one validated ; benchmarks/pose_outcomes.py compares others).
    """
    if machine not in MACHINES:
        raise NeurovmError(f"unknown machine {machine!r}: choose rvm or nvm")
    if sim not in SIMS:
        raise NeurovmError(f"unknown sim {sim!r}: choose none or pybullet")
    if sim == "none" and pose_method is not None:  # (sim30 A10: taken, even "bogus", unread)
        raise ValueError(f"pose_method is for sim='pybullet' (its IK pose table): the symbolic "
                         f"world has none, got {pose_method!r:.40}")
    # (fuzz23 C2: torch.float32, weights=[1], grad="no" failed deep inside or were taken)
    if dtype not in ("float16", "float32", "float64"):
        raise TypeError(f"dtype must be 'float16', 'float32' or 'float64', got {dtype!r:.40}")
    if weights is not None and not isinstance(weights, Mapping):
        raise TypeError(f"weights must be a dict of connection -> tensor, got "
                        f"{type(weights).__name__}")
    if weights and (own := next((k for k in PROBLEM_CONNECTIONS if k in weights), None)):
        # (grad32 X1: a whole weight set, e.g. dict(nvm.weights), replaced every problem's
        # memories with the compiled blank ones: the NVM halted with nothing restacked)
        raise ValueError(f"weights[{own!r}]: a problem connection, written from each "
                         f"problem's own memories ({', '.join(PROBLEM_CONNECTIONS)}); leave "
                         "it out of weights")
    grad, trace = checked_bool(grad, "grad"), checked_bool(trace, "trace")
    seed = checked_seed(seed)  # (fuzz28 B2: the RVM took seed=nan and device=[] unchecked)
    check_device(device)
    checked_count(max_ticks, "max_ticks", 1)  # (fuzz23 C2: 0 ran no tick; the CLI's bound)
    if isinstance(problems, Problem):  # (fuzz22 C2: "'Problem' object is not iterable")
        raise TypeError("problems must be a list of Problem objects: one problem as [problem]")
    problems = list(problems)
    if not problems:
        raise NeurovmError("machine_commands needs at least one problem")
    if bad := next((p for p in problems if not isinstance(p, Problem)), None):  # (fuzz16 B1)
        raise TypeError(f"problems must be Problem objects (Problem.from_json, load_problem), "
                        f"got {type(bad).__name__}")
    memories = [problem_memories(p) for p in problems]  # once per run
    if machine == "rvm":
        if weights:
            raise NeurovmError("weights are for the NVM: the RVM has none")
        if grad:  # (grad32 X2: taken, and every Commands.means was None)
            raise ValueError("grad=True is for the NVM (means with autograd): the RVM has "
                             "no weights to differentiate; run machine='nvm'")
        return _rvm_commands(problems, memories, sim, trace, max_ticks, pose_method)
    if grad and not any(getattr(w, "requires_grad", False) for w in (weights or {}).values()):
        # (api35 X10: Commands.means came without a graph, and backward() said "element 0 of
        # tensors does not require grad")
        raise ValueError("grad=True differentiates Commands.means back to weights that "
                         "require grad, and none of weights does: pass e.g. weights={'ik': "
                         "w.clone().requires_grad_()}")
    return _nvm_commands(problems, memories, sim, weights, grad, trace, dtype, device, seed,
                         max_ticks, pose_method)


def _rvm_commands(problems, memories, sim, trace, max_ticks, pose_method) -> MachineRun:
    results = []
    for p, mem in zip(problems, memories):
        ik = ik_table(sim, p.bases, p.max_height, method=pose_method)
        program = restack_program(p.bases, p.max_height, ik)
        results.append(RVM(program, mem).run(max_ticks=max_ticks, trace=trace,
                                              outputs=("jnt", "tar")))
    commands = [commands_of(r.outputs["jnt"], r.outputs.get("tar", [])) for r in results]
    return MachineRun("rvm", problems, commands, [r.ticks for r in results],
                      [r.outcome for r in results], sum(r.seconds for r in results),
                      results.__getitem__)


def _nvm_commands(problems, memories, sim, weights, grad, trace, dtype, device, seed,
                  max_ticks, pose_method) -> MachineRun:
    import torch

    from neurovm.blocks.encode import problem_weights

    bases = {(p.bases, p.max_height) for p in problems}
    if len(bases) > 1:
        raise NeurovmError("one NVM batch needs problems of one size (bases, max_height)")
    ((num_bases, max_height),) = bases
    nvm = restack_nvm(num_bases, max_height, sim, dtype, device, seed, pose_method=pose_method)
    with torch.set_grad_enabled(grad):
        w = problem_weights(nvm.compiled, memories)  # loc_of, obj_at, goal: [B, N, M]
        run = nvm.run(len(problems), weights={**w, **(weights or {})}, max_ticks=max_ticks,
                      record=trace, outputs=("jnt", "tar"))
    tar_codec = nvm.compiled.codecs["tar"]
    poses = []  # per instance: (tick, pose symbol) of every tar write
    for per in run.outputs["tar"]:
        syms: list[str | None] = []
        if per:
            acts = torch.stack([v for _, v in per]).detach().double().cpu().numpy()  # [writes, N]
            syms = tar_codec.decode_symbols(acts)[0]
        poses.append([(t, s or UNDECODABLE) for (t, _), s in zip(per, syms)])
    commands = []
    for per, tar in zip(run.outputs["jnt"], poses):
        with torch.set_grad_enabled(grad):  # (api35 X10: in torch.no_grad(), a graphless stack)
            means = torch.stack([v for _, v in per]) if per else torch.zeros(0, NUM_JOINTS,
                                                                               dtype=nvm.dtype)
        plain = [(t, v.detach().double().cpu().numpy()) for t, v in per]
        commands.append(commands_of(plain, tar, means if grad else None))

    def result(i: int) -> RunResult:
        res = run.result(i)
        # the pose symbols up to where the result's outputs end: a recorded instance that
        # faulted keeps those before its fault, as its `jnt` (trace32 X10: every write was
        # put back, 25 poses beside 0 joint commands for a fault at tick 71)
        res.outputs["tar"] = poses[i][:len(res.outputs.get("tar", ()))]
        return res

    return MachineRun("nvm", problems, commands, list(run.ticks), list(run.outcome), run.seconds,
                      result)


def run_machine(problem: Problem, machine: str = "rvm", sim: str = "none", *,
                trace: bool = False, dtype: str = "float32", device: str = "cpu", seed: int = 0,
                max_ticks: int = DEFAULT_MAX_TICKS) -> RunResult:
    """One problem's :class:`~neurovm.rvm.RunResult` (``jnt`` and ``tar`` outputs recorded)."""
    run = machine_commands([problem], machine, sim=sim, trace=trace, dtype=dtype, device=device,
                           seed=seed, max_ticks=max_ticks)
    return run.result(0)
