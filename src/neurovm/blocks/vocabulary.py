"""The blocks world's vocabulary, defined once (paper §3.1, §3.2): every other module imports it.

Names: blocks ``b0``..``b{n-1}``, bases ``t0``..``t{k-1}``, locations ``l{k}_{h}`` (level
``h`` of base ``k``) and gripper poses ``to{k}_{h}`` (open) / ``tc{k}_{h}`` (closed), plus the
transit pose ``rest``. Levels run 0..MAX_HEIGHT: cubes stand on levels below MAX_HEIGHT, and
level MAX_HEIGHT is the *perch* above a full tower (the ``po``/``pc`` poses, ``above`` of the
top level). Standard library only.

Also here: what a towers value must be (:func:`check_towers`), shared by the problem files
and the PyBullet world.
"""

from __future__ import annotations

import numbers
import re
from collections.abc import Sequence

from neurovm import limits
from neurovm.errors import NeurovmError, show

MAX_HEIGHT = 3  # cubes per tower at most (the paper's problems and PyBullet world)
NUM_LEVELS = MAX_HEIGHT + 1  # levels with a location and poses: 0..MAX_HEIGHT (perch)
DEFAULT_BASES = 7  # tower bases of the paper's validation (§3.4); training uses 5
NUM_JOINTS = 6  # m1..m6 of the Poppy Ergo Jr (m6 opens and closes the gripper)
REST = "rest"  # the transit pose: all joints 0

_BLOCK_NAME = re.compile(r"b(0|[1-9][0-9]*)")  # canonical only: "b01" would alias "b1"
_POSE = re.compile(r"(to|tc)(0|[1-9][0-9]*)_(0|[1-9][0-9]*)")


def block_name(n: int) -> str:
    """``b{n}``."""
    return f"b{n}"


def block_number(name: object) -> int | None:
    """The n of a canonical block name ``bn``, else None."""
    # a longer number names no block of any problem within the limits (and Python refuses
    # to convert more than 4,300 digits)
    if not isinstance(name, str) or len(name) > 1 + limits.MAX_BLOCK_DIGITS:
        return None
    match = _BLOCK_NAME.fullmatch(name)
    return int(match.group(1)) if match else None


def base_name(k: int) -> str:
    """``t{k}``: base k as a symbol of the ``obj`` register."""
    return f"t{k}"


def _checked_place(k: object, h: object) -> None:
    # (sim30 A13: -1 and "a" made the symbols 'l-1_0' and 'la_0', which nothing knows)
    for value, name in ((k, "base k"), (h, "level h")):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r:.40}")


def location_symbol(k: int, h: int) -> str:
    """``l{k}_{h}``: level h of base k."""
    _checked_place(k, h)
    return f"l{k}_{h}"


def pose_symbol(k: int, h: int, closed: bool) -> str:
    """``tc{k}_{h}`` (gripper closed) or ``to{k}_{h}`` (open) at level h of base k."""
    _checked_place(k, h)
    if not isinstance(closed, bool):  # (api35 X7: "no" was closed; numpy's bool_ taken)
        closed = limits.checked_bool(closed, "closed")
    return f"{'tc' if closed else 'to'}{k}_{h}"


def pose_symbols(num_bases: int, max_height: int = MAX_HEIGHT) -> list[str]:
    """Every grip pose: for each base, for each level 0..max_height, open then closed.

    (``rest`` is not among them: callers add it where their table needs it.)
    """
    return [pose_symbol(k, h, closed) for k in range(num_bases)
            for h in range(max_height + 1) for closed in (False, True)]


def parse_pose(pose: str, bases: int, max_height: int = MAX_HEIGHT) -> tuple[int, int, bool] | None:
    """``(base, level, closed)`` of a pose symbol, None for ``rest``.

    Raises ValueError for anything else: the machine emitted a symbol no world has, which is a
    bug in the program or the compiler, not something a user did.
    """
    if pose == REST:
        return None
    match = _POSE.fullmatch(pose) if isinstance(pose, str) else None
    if match is None:
        raise ValueError(f"unknown pose symbol {pose!r}")
    base, level = int(match.group(2)), int(match.group(3))
    if base >= bases or level > max_height:
        raise ValueError(
            f"pose {pose!r} is outside the world: bases t0..t{bases - 1}, levels 0..{max_height}"
        )
    return base, level, match.group(1) == "tc"


def checked_block_number(name: object) -> int:
    """n of a block name ``bn``; NeurovmError for anything else."""
    number = block_number(name)
    if number is None:
        raise NeurovmError(f"block names must look like 'b0', 'b1', ...; got {show(name)}")
    return number


def _listlike(value: object) -> bool:
    """A list, tuple or array (not text, not a set: its order is not a tower's)."""
    return (not isinstance(value, (str, bytes, dict)) and hasattr(value, "__len__")
            and hasattr(value, "__getitem__"))


def check_towers(towers: Sequence[Sequence[str]], num_bases: int,
                 max_height: int = MAX_HEIGHT) -> list[list[str]]:
    """A towers value as lists: one tower per base, each at most ``max_height`` blocks of
    canonical names, no block twice; NeurovmError naming the first thing that is wrong.

    (A problem file's towers are checked more strictly, with file-level messages, by
    :class:`neurovm.blocks.problem.Problem`.)
    """
    if not _listlike(towers) or len(towers) != num_bases:  # (sim30 A3: None, 5 said "len()")
        raise NeurovmError(
            f"towers must be a list of {num_bases} towers (one per base), got {show(towers)}"
        )  # (prob34 X1: repr in full, 8 MB for a million towers; deep ones a RecursionError)
    seen: set[str] = set()
    checked = []
    for k, tower in enumerate(towers):
        if not _listlike(tower):
            raise NeurovmError(f"tower {k} must be a list of block names, got {show(tower)}")
        if len(tower) > max_height:
            raise NeurovmError(
                f"tower {k} has {len(tower)} blocks; at most {max_height} fit on a base"
            )
        for name in tower:
            checked_block_number(name)
            if name in seen:
                raise NeurovmError(f"block {name} appears twice in the towers")
            seen.add(name)
        checked.append(list(tower))
    return checked
