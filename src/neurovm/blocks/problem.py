"""Blocks-world problems (paper §3.1, §3.4): validation, JSON files, sampling, symbolic distance.

A *towers* value lists one tower per base ``t0``..``t{k-1}``, each tower bottom to top, e.g.
``(("b0", "b2", "b4"), (), ("b3",), (), ("b1",), (), ())``. Blocks are ``b0``..``b{n-1}``.
Only on-top relations matter for a goal (paper §3.1), never which base a tower stands on.

The symbolic distance lives in :mod:`neurovm.blocks.distance` and the text renderings in
:mod:`neurovm.blocks.text`; both are importable from here too.

Everything a user can get wrong in a problem file raises :class:`~neurovm.errors.NeurovmError`
with a one-line message ``SOURCE: what is wrong``; the file format is in
``design/interfaces.md``.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from neurovm import limits
from neurovm.atomic import write_text
from neurovm.blocks.distance import (
    on_top_pairs,
    pairs_of_relation,
    symbolic_distance,
    symbolic_distance_of_pairs,
)
from neurovm.blocks.problem_json import read_json
from neurovm.blocks.problem_json import show_value as _show
from neurovm.blocks.text import format_problem, format_towers
from neurovm.blocks.vocabulary import DEFAULT_BASES, MAX_HEIGHT, block_name, block_number
from neurovm.errors import NeurovmError, counted, show_path

Towers = tuple[tuple[str, ...], ...]

DEFAULT_MAX_HEIGHT = MAX_HEIGHT
_KEYS = ("bases", "max_height", "start", "goal")


# --------------------------------------------------------------------------- messages


def _block_range(n: int) -> str:
    return "b0" if n == 1 else f"b0..b{n - 1}"


# --------------------------------------------------------------------------- validation


_SIZE_LIMITS = {"bases": limits.MAX_BASES, "max_height": limits.MAX_HEIGHT}
_SIZE_WHY = {
    "bases": "the restacking program's stack and the world's arc hold no more",
    "max_height": "the restacking program's stack holds no taller towers",
}


def _checked_size(value: Any, key: str, source: str) -> int:
    # bool is an int subclass; `"bases": true` is a mistake, not 1.
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise NeurovmError(f"{source}: {key} must be a positive integer, got {_show(value)}")
    top = _SIZE_LIMITS.get(key)
    if top is not None and value > top:
        raise NeurovmError(f"{source}: {key} must be at most {top} ({_SIZE_WHY[key]}), "
                           f"got {_show(value)}")
    return int(value)


def _checked_towers(value: Any, key: str, bases: int, max_height: int, source: str) -> Towers:
    if not isinstance(value, (list, tuple)):
        raise NeurovmError(
            f"{source}: {key} must be a list of towers (lists of block names), got {_show(value)}"
        )
    towers = []
    for k, tower in enumerate(value):
        if not isinstance(tower, (list, tuple)):
            raise NeurovmError(
                f"{source}: {key} tower {k} must be a list of block names, got {_show(tower)}"
            )
        for name in tower:
            if not isinstance(name, str):
                raise NeurovmError(
                    f"{source}: {key} tower {k} holds {_show(name)}, expected a block name like 'b0'"
                )
        towers.append(tuple(map(str, tower)))  # (api35 X7: numpy's str_ kept, in its repr)
    if len(towers) != bases:
        raise NeurovmError(f"{source}: {key} has {counted(len(towers), 'tower')}, expected "
                           f"bases = {bases}")  # (prob34 X5: "1 towers")
    total = sum(len(tower) for tower in towers)
    if total > bases * max_height:
        raise NeurovmError(
            f"{source}: {key} has {total} blocks, more than bases * max_height = {bases * max_height}"
        )
    for k, tower in enumerate(towers):
        if len(tower) > max_height:
            raise NeurovmError(
                f"{source}: {key} tower {k} has {len(tower)} blocks, more than max_height {max_height}"
            )
    return tuple(towers)


def _check_blocks(start: Towers, goal: Towers, source: str) -> None:
    """Start holds exactly b0..b{n-1} once each; goal holds the same blocks once each."""
    n = sum(len(tower) for tower in start)
    if n == 0:
        raise NeurovmError(f"{source}: start has no blocks; a problem needs at least one")
    in_start: set[str] = set()
    for tower in start:
        for name in tower:
            number = block_number(name)
            if number is None or number >= n:
                raise NeurovmError(f"{source}: block names must be {_block_range(n)}, got {_show(name)}")
            if name in in_start:
                raise NeurovmError(f"{source}: block {name} appears twice in start")
            in_start.add(name)
    in_goal: set[str] = set()
    for tower in goal:
        for name in tower:
            if block_number(name) is None:
                raise NeurovmError(f"{source}: block names must be {_block_range(n)}, got {_show(name)}")
            if name in in_goal:
                raise NeurovmError(f"{source}: block {name} appears twice in goal")
            if name not in in_start:
                raise NeurovmError(f"{source}: block {name} is in goal but not in start")
            in_goal.add(name)
    missing = sorted(in_start - in_goal, key=block_number)
    if len(missing) == 1:
        raise NeurovmError(f"{source}: block {missing[0]} is missing from goal")
    if missing:
        raise NeurovmError(f"{source}: blocks {', '.join(missing)} are missing from goal")


def _validated(
    bases: Any, max_height: Any, start: Any, goal: Any, source: str
) -> tuple[int, int, Towers, Towers]:
    bases = _checked_size(bases, "bases", source)
    max_height = _checked_size(max_height, "max_height", source)
    start = _checked_towers(start, "start", bases, max_height, source)
    goal = _checked_towers(goal, "goal", bases, max_height, source)
    _check_blocks(start, goal, source)
    return bases, max_height, start, goal


# --------------------------------------------------------------------------- the problem


@dataclass(frozen=True)
class Problem:
    """One restacking problem: start and goal towers on ``bases`` bases, ``max_height`` levels.

    Constructing one validates it (a ``Problem`` is always well formed) and turns lists into
    tuples, so problems hash and compare by value. ``start`` and ``goal`` have placeholder
    defaults only so the fields can follow ``bases`` and ``max_height`` in the paper's order;
    leaving them out is an error.
    """

    bases: int = DEFAULT_BASES
    max_height: int = DEFAULT_MAX_HEIGHT
    start: Towers = ()
    goal: Towers = ()

    def __post_init__(self) -> None:
        values = _validated(self.bases, self.max_height, self.start, self.goal, "<problem>")
        for name, value in zip(("bases", "max_height", "start", "goal"), values):
            object.__setattr__(self, name, value)

    @property
    def num_blocks(self) -> int:
        return sum(len(tower) for tower in self.start)

    @property
    def blocks(self) -> tuple[str, ...]:
        """``("b0", "b1", ...)`` in number order (so ``b10`` follows ``b9``)."""
        return tuple(block_name(n) for n in range(self.num_blocks))

    def to_json(self) -> dict[str, Any]:
        """The interfaces.md object (plain dicts and lists, ready for ``json.dump``)."""
        return {
            "bases": self.bases,
            "max_height": self.max_height,
            "start": [list(tower) for tower in self.start],
            "goal": [list(tower) for tower in self.goal],
        }

    @classmethod
    def from_json(cls, obj: Any, *, source: str = "<problem>") -> Problem:
        """Validate a decoded JSON object; ``source`` names it in error messages."""
        if not isinstance(obj, Mapping):
            raise NeurovmError(
                f"{source}: expected a problem object with keys 'start' and 'goal', got {_show(obj)}"
            )
        unknown = [key for key in obj if key not in _KEYS]
        if len(unknown) == 1:
            raise NeurovmError(f"{source}: unknown key {_show(unknown[0])}")
        if unknown:
            more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
            raise NeurovmError(
                f"{source}: unknown keys {', '.join(_show(k) for k in unknown[:5])}{more}"
            )
        for key in ("start", "goal"):
            if key not in obj:
                raise NeurovmError(f"{source}: missing key {key!r}")
        bases, max_height, start, goal = _validated(
            obj.get("bases", DEFAULT_BASES),
            obj.get("max_height", DEFAULT_MAX_HEIGHT),
            obj["start"],
            obj["goal"],
            source,
        )
        return cls(bases=bases, max_height=max_height, start=start, goal=goal)


# --------------------------------------------------------------------------- files


def load_problems(path: str | os.PathLike[str]) -> list[Problem]:
    """Every problem in a file holding one problem object or a list of them (a problem set)."""
    return _problems_of(read_json(path), show_path(path))


def _problems_of(obj: object, name: str) -> list[Problem]:
    if isinstance(obj, dict):
        return [Problem.from_json(obj, source=name)]
    if isinstance(obj, list):
        if not obj:
            raise NeurovmError(f"{name}: empty problem set, expected at least one problem")
        return [Problem.from_json(item, source=f"{name}[{i}]") for i, item in enumerate(obj)]
    raise NeurovmError(f"{name}: expected a problem object or a list of them, got {_show(obj)}")


def load_problem(path: str | os.PathLike[str]) -> Problem:
    """The one problem in a file (a problem set of one is accepted); a set of more is
    refused before its problems are checked (fuzz17 B8: 945,195 of them took 2 minutes)."""
    obj = read_json(path)
    if isinstance(obj, list) and len(obj) > 1:
        raise NeurovmError(f"{show_path(path)}: holds a set of {len(obj)} problems, expected exactly one")
    return _problems_of(obj, show_path(path))[0]


def _format_problem_json(problem: Problem, indent: str) -> str:
    # One tower list per line reads like the interfaces.md example and diffs well.
    fields = [f'{indent}  "{key}": {json.dumps(value)}' for key, value in problem.to_json().items()]
    return indent + "{\n" + ",\n".join(fields) + "\n" + indent + "}"


def save_problems(path: str | os.PathLike[str], problems: Problem | Iterable[Problem]) -> None:
    """Write one problem (as an object) or a problem set (as a list), atomically."""
    if isinstance(problems, Problem):
        text = _format_problem_json(problems, "") + "\n"
    else:
        problems = list(problems)
        for problem in problems:
            if not isinstance(problem, Problem):
                raise TypeError(f"save_problems expects Problem objects, got {type(problem)}")
        if not problems:
            raise NeurovmError(f"{os.fspath(path)}: refusing to write an empty problem set")
        body = ",\n".join(_format_problem_json(problem, "  ") for problem in problems)
        text = "[\n" + body + "\n]\n"
    write_text(path, text)


# --------------------------------------------------------------------------- sampling


def _checked_count(value: Any, key: str, minimum: int, why: str = "",
                   maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise NeurovmError(f"{key} must be an integer, got {_show(value)}")
    if value < minimum:
        reason = f" {why}" if why else ""
        raise NeurovmError(f"{key} must be at least {minimum}{reason}, got {value}")
    if maximum is not None and value > maximum:  # checked before any sampling
        raise NeurovmError(f"{key} must be at most {maximum}, got {_show(value)}")
    return int(value)


def _sample_towers(
    rng: np.random.Generator, num_blocks: int, num_bases: int, max_height: int
) -> Towers:
    towers: list[list[str]] = [[] for _ in range(num_bases)]
    for n in range(num_blocks):
        not_full = [k for k, tower in enumerate(towers) if len(tower) < max_height]
        towers[not_full[int(rng.integers(len(not_full)))]].append(block_name(n))
    return tuple(tuple(tower) for tower in towers)


def sample_problem(
    rng: np.random.Generator,
    num_blocks: int,
    num_bases: int = DEFAULT_BASES,
    max_height: int = DEFAULT_MAX_HEIGHT,
) -> Problem:
    """A random problem by the paper's sampler (§3.4), with symbolic distance > 0.

    Start and goal are drawn independently: blocks b0, b1, ... in turn each go on a tower chosen
    uniformly among those not yet full (so every tower reads in increasing block order, as in
    the paper). A pair whose start already satisfies the goal is redrawn whole, so the result
    follows the paper's distribution conditioned on distance > 0.

    A nonzero distance needs two blocks, two bases and towers of two (anything less makes every
    sampled problem already solved), so smaller arguments raise NeurovmError rather than loop.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"sample_problem needs a numpy.random.Generator, got {type(rng)}")
    num_blocks = _checked_count(
        num_blocks, "num_blocks", 2, "(a problem with one block is always already solved)"
    )
    num_bases = _checked_count(
        num_bases, "num_bases", 2, "(on one base the sampler always builds the same tower)",
        limits.MAX_BASES)
    max_height = _checked_count(
        max_height, "max_height", 2, "(with towers of one block nothing is ever on top)",
        limits.MAX_HEIGHT)
    if num_blocks > num_bases * max_height:
        raise NeurovmError(
            f"num_blocks {num_blocks} does not fit on {num_bases} bases of max_height "
            f"{max_height} (at most {num_bases * max_height})"
        )
    while True:  # accepts with probability >= 1/num_bases**2 (b0, b1 stacked vs apart)
        start = _sample_towers(rng, num_blocks, num_bases, max_height)
        goal = _sample_towers(rng, num_blocks, num_bases, max_height)
        if symbolic_distance(goal, start) > 0:
            return Problem(bases=num_bases, max_height=max_height, start=start, goal=goal)


# --------------------------------------------------------------------------- enumeration


def count_states(blocks: int, bases: int, max_height: int) -> int:
    """How many arrangements :func:`all_states` lists: ``blocks!`` orders times the ways to
    split ``blocks`` into ``bases`` tower heights of at most ``max_height``."""
    ways = [1] + [0] * blocks  # ways[n]: tower heights so far summing to n
    for _ in range(bases):
        ways = [sum(ways[n - k] for k in range(min(n, max_height) + 1)) for n in range(blocks + 1)]
    return math.factorial(blocks) * ways[blocks]


MAX_ENUMERATED = 10**6  # states of all_states, (start, goal) pairs of all_problems


def all_states(blocks: int, bases: int, max_height: int) -> list[Towers]:
    """Every arrangement of ``b0``..``b{blocks-1}`` on ``bases`` towers of at most ``max_height``.

    For exhaustive tests on small cases: the count grows like ``bases * (bases+1) * ...``,
    so more than MAX_ENUMERATED arrangements are refused (fuzz28 B1: 2**63 blocks ran for
    ever); blocks that do not fit have none: ``[]``.
    """
    blocks = _checked_count(blocks, "blocks", 1, maximum=limits.MAX_BASES * limits.MAX_HEIGHT)
    bases = _checked_count(bases, "bases", 1, maximum=limits.MAX_BASES)
    max_height = _checked_count(max_height, "max_height", 1, maximum=limits.MAX_HEIGHT)
    _check_enumerable(blocks, bases, max_height, 1)
    # Insert each new block at any height of any tower with room: every arrangement arises
    # exactly once, because removing its highest-numbered block gives back its one parent.
    states: list[Towers] = [tuple(() for _ in range(bases))]
    for n in range(blocks):
        name = block_name(n)
        grown: list[Towers] = []
        for state in states:
            for k, tower in enumerate(state):
                if len(tower) < max_height:
                    for level in range(len(tower) + 1):
                        new_tower = tower[:level] + (name,) + tower[level:]
                        grown.append(state[:k] + (new_tower,) + state[k + 1 :])
        states = grown
    return states


def _check_enumerable(blocks: int, bases: int, max_height: int, power: int) -> None:
    n = count_states(blocks, bases, max_height)
    if n**power > MAX_ENUMERATED:
        what = "arrangements" if power == 1 else "pairs of arrangements"
        raise NeurovmError(f"{blocks} blocks on {bases} bases of max_height {max_height} have "
                           f"{n**power:,} {what}, more than the {MAX_ENUMERATED:,} this lists; "
                           "sample them (sample_problem) instead")


def all_problems(blocks: int, bases: int, max_height: int) -> list[Problem]:
    """Every (start, goal) pair of :func:`all_states` with symbolic distance > 0 (at most
    MAX_ENUMERATED pairs of states)."""
    blocks = _checked_count(blocks, "blocks", 1, maximum=limits.MAX_BASES * limits.MAX_HEIGHT)
    bases = _checked_count(bases, "bases", 1, maximum=limits.MAX_BASES)
    max_height = _checked_count(max_height, "max_height", 1, maximum=limits.MAX_HEIGHT)
    _check_enumerable(blocks, bases, max_height, 2)
    states = all_states(blocks, bases, max_height)
    pairs = [on_top_pairs(state) for state in states]
    return [
        Problem(bases=bases, max_height=max_height, start=start, goal=goal)
        for start, start_pairs in zip(states, pairs)
        for goal, goal_pairs in zip(states, pairs)
        if goal_pairs - start_pairs
    ]


__all__ = [
    "DEFAULT_BASES", "DEFAULT_MAX_HEIGHT", "Problem", "Towers", "all_problems", "all_states",
    "format_problem", "format_towers", "load_problem", "load_problems", "on_top_pairs",
    "pairs_of_relation", "sample_problem", "save_problems", "symbolic_distance",
    "symbolic_distance_of_pairs",
]
