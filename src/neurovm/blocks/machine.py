"""The block-stacking machine of the paper's Figure 5, and problem encoding (§3.2).

Registers ``obj`` (blocks, bases, nil), ``loc`` (locations ``l<k>_<h>``, nil), ``tar`` (pose
symbols ``to<k>_<h>`` / ``tc<k>_<h>``, ``rest``), ``jnt`` (real, one neuron per joint) and the
general-purpose ``r0``, ``r1``, ``jmp``. Connections ``above``, ``right_of``, ``next``
(constant mappings), ``loc_of``, ``obj_at`` (the state, plastic: the program updates them),
``goal`` (the problem's goal), the pose connections ``po``, ``to``, ``tc``, ``pc`` (loc -> tar)
and ``ik`` (tar -> jnt).

A problem is input as weights: one fast store-erase step per key-value pair of ``loc_of``,
``obj_at`` and ``goal`` (:func:`problem_memories`, then ``CompiledNVM.compile_memory``).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from importlib import resources

import numpy as np

from neurovm import limits
from neurovm.asm import Program, assemble
from neurovm.blocks.problem import Problem
from neurovm.blocks.vocabulary import (
    DEFAULT_BASES,
    MAX_HEIGHT,
    NUM_JOINTS,
    REST,
    base_name,
    block_name,
    location_symbol,
    pose_symbol,
    pose_symbols,
)
from neurovm.errors import NeurovmError, show
from neurovm.machine import MachineBuilder, MachineSpec
from neurovm.trace import checked_count

PROBLEM_CONNECTIONS = ("loc_of", "obj_at", "goal")
#: The paper's trainable connections (eq. 15).
TRAINABLE = ("next", "right_of", "above", "to", "tc", "po", "pc", "ik")


def checked_size(num_bases: object, max_height: object) -> tuple[int, int]:
    """``num_bases`` and ``max_height`` of a blocks machine: integers from 1 to
    limits.MAX_BASES and limits.MAX_HEIGHT, the bounds a problem file has (fuzz26 A13:
    blocks_machine(11) and restack_program(2, 7) were taken, "3" failed inside)."""
    K, H = checked_count(num_bases, "num_bases", 1), checked_count(max_height, "max_height", 1)
    if K > limits.MAX_BASES:
        raise ValueError(f"num_bases must be at most {limits.MAX_BASES} (the restacking "
                         f"program's stack holds no more), got {K}")
    if H > limits.MAX_HEIGHT:
        raise ValueError(f"max_height must be at most {limits.MAX_HEIGHT} (the restacking "
                         f"program's stack holds no taller towers), got {H}")
    return K, H


def placeholder_ik(num_bases: int, max_height: int = MAX_HEIGHT) -> dict[str, tuple[float, ...]]:
    """Distinct joint vectors per pose, for runs without physics (``--sim none``).

    The simulation replaces these with real inverse kinematics (neurovm.sim.ik).
    """
    table: dict[str, tuple[float, ...]] = {REST: (0.0,) * NUM_JOINTS}
    for k in range(num_bases):
        for h in range(max_height + 1):
            for closed in (False, True):
                v = (0.1 * k - 0.3, 0.1 * h, -0.05 * h, 0.01 * k, 0.0, 0.2 if closed else -0.2)
                table[pose_symbol(k, h, closed)] = v
    return table


def blocks_machine(num_bases: int = DEFAULT_BASES, max_height: int = MAX_HEIGHT,
                   ik: dict[str, tuple[float, ...]] | None = None) -> MachineSpec:
    """The Figure 5 machine for ``num_bases`` towers of at most ``max_height`` blocks."""
    K, H = checked_size(num_bases, max_height)
    blocks = [block_name(n) for n in range(K)]
    bases = [base_name(k) for k in range(K)]
    locs = [location_symbol(k, h) for k in range(K) for h in range(H + 1)]
    poses = pose_symbols(K, H)
    m = MachineBuilder()
    m.register("obj", blocks + bases + ["nil"])
    m.register("loc", locs + ["nil"])
    m.register("tar", [*poses, REST])
    m.register("jnt", real=NUM_JOINTS)
    m.register("r0").register("r1")
    m.mov("r0", "r1", "jmp", "obj", "loc")
    m.connection("above", "loc", "loc", default="nil")
    m.connection("right_of", "loc", "loc", default="nil")
    m.connection("next", "obj", "obj", default="nil")
    m.connection("loc_of", "obj", "loc", plastic=True, default="nil")
    m.connection("obj_at", "loc", "obj", plastic=True, default="nil")
    m.connection("goal", "obj", "obj", default="nil")
    for name in ("po", "to", "tc", "pc"):
        m.connection(name, "loc", "tar")
    m.connection("ik", "tar", "jnt")
    m.memory("above", {location_symbol(k, h): location_symbol(k, h + 1) for k in range(K) for h in range(H)})
    m.memory("right_of", {location_symbol(k, h): location_symbol(k + 1, h) for k in range(K - 1)
                          for h in range(H + 1)})
    m.memory("next", {base_name(k): base_name(k + 1) for k in range(K - 1)})
    at = lambda k, h, closed: pose_symbol(k, h, closed)
    m.memory("to", {location_symbol(k, h): at(k, h, False) for k in range(K) for h in range(H + 1)})
    m.memory("tc", {location_symbol(k, h): at(k, h, True) for k in range(K) for h in range(H + 1)})
    m.memory("po", {location_symbol(k, h): at(k, H, False) for k in range(K) for h in range(H + 1)})
    m.memory("pc", {location_symbol(k, h): at(k, H, True) for k in range(K) for h in range(H + 1)})
    table = ik if ik is not None else placeholder_ik(K, H)
    missing = [p for p in [*poses, REST] if p not in table]
    if missing:
        raise NeurovmError(f"ik table lacks pose {missing[0]!r}")
    m.memory("ik", {p: tuple(float(x) for x in np.asarray(table[p]).ravel()) for p in [*poses, REST]})
    return m.build()


def restack_source() -> str:
    return resources.files("neurovm.blocks").joinpath("restack.nasm").read_text()


def restack_program(num_bases: int = DEFAULT_BASES, max_height: int = MAX_HEIGHT,
                    ik: dict[str, tuple[float, ...]] | None = None) -> Program:
    """The restacking program assembled on the blocks machine."""
    num_bases, max_height = checked_size(num_bases, max_height)  # (before the cache's key)
    if ik is not None and not isinstance(ik, Mapping):
        raise TypeError(f"ik must be a dict of pose -> joint values, got {show(ik)}")
    key = None if ik is None else tuple(sorted((k, tuple(v)) for k, v in ik.items()))
    return _restack_cached(num_bases, max_height, key)


@functools.lru_cache(maxsize=16)
def _restack_cached(num_bases: int, max_height: int, ik_key) -> Program:
    ik = None if ik_key is None else {k: v for k, v in ik_key}
    return assemble(restack_source(), "restack.nasm", blocks_machine(num_bases, max_height, ik))


def check_solvable(problem: Problem, source: str = "") -> None:
    """The unstack-then-restack procedure needs a ground spot for every block (``source``:
    the problem file, named first as every problem error names it; prob29 F5)."""
    if not isinstance(problem, Problem):  # (api35 X9: "no attribute 'num_blocks'")
        raise TypeError(f"problem must be a Problem, got {show(problem)}")
    if problem.num_blocks > problem.bases:
        raise NeurovmError(
            f"{source + ': ' if source else ''}the restacking program needs at most one block "
            f"per base: {problem.num_blocks} blocks on {problem.bases} bases"
        )


def check_blocks_fit(blocks, bases: int, whose: str = "", default: bool = False,
                     bases_flag: bool = False) -> None:
    """Block counts a run asks for (``--blocks``) fit its ``bases``, the rule of
    :func:`check_solvable`, in one wording for every command (world35 X2: validate, survey,
    train, evaluate and demo said it five ways). ``whose``: where the bases come from (" (the
    checkpoint's)"); ``default``: the counts are the flag's default; ``bases_flag``: the
    command takes --bases too, which the message then offers."""
    if (top := max(blocks)) <= bases:
        return
    shown = ",".join(map(str, list(blocks)[:12])) + ",..." * (len(blocks) > 12)
    fewer = f"--blocks {bases}{' or fewer' * (bases > 2)}"
    more = f" or --bases {top} or more" if bases_flag and top <= limits.MAX_BASES else ""
    raise NeurovmError(f"--blocks {shown}{' (the default)' * default} does not fit {bases} "
                       f"bases{whose}: the program needs a free ground spot per block; give "
                       f"{fewer}{more}")


def problem_memories(problem: Problem) -> dict[str, dict[str, str]]:
    """The key-value pairs a problem puts into ``loc_of``, ``obj_at`` and ``goal``."""
    if not isinstance(problem, Problem):  # (fuzz26 A13: 5 failed inside, on .num_blocks)
        raise TypeError(f"problem must be a Problem, got {show(problem)}")
    check_solvable(problem)
    loc_of, obj_at, goal = {}, {}, {}
    for k, tower in enumerate(problem.start):
        for h, b in enumerate(tower):
            loc_of[b] = location_symbol(k, h)
            obj_at[location_symbol(k, h)] = b
    for k, tower in enumerate(problem.goal):
        below = base_name(k)
        for b in tower:
            goal[below] = b
            below = b
    return {"loc_of": loc_of, "obj_at": obj_at, "goal": goal}


def towers_from_memory(obj_at: dict[str, str], num_bases: int, max_height: int) -> list[list[str]]:
    """Read towers back from an ``obj_at`` table (the program's own bookkeeping)."""
    if not isinstance(obj_at, Mapping):  # (fuzz26 A13: None failed inside, on .get)
        raise TypeError(f"obj_at must be a dict of location -> block, got {show(obj_at)}")
    num_bases, max_height = checked_size(num_bases, max_height)
    out = []
    for k in range(num_bases):
        tower = []
        for h in range(max_height + 1):
            b = obj_at.get(location_symbol(k, h), "nil")
            if b == "nil":
                break
            tower.append(b)
        out.append(tower)
    return out
