"""Towers and problems as text, for a terminal."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from neurovm.blocks.distance import towers_arg
from neurovm.blocks.vocabulary import base_name
from neurovm.errors import show
from neurovm.trace import checked_count

if TYPE_CHECKING:
    from neurovm.blocks.problem import Problem




def format_towers(towers: Sequence[Sequence[str]], *, height: int | None = None) -> str:
    """Towers side by side over their base labels, for a terminal.

    ``height`` pads to that many rows (pass ``max_height`` so renders line up)::

        b4
        b2
        b0      b3      b1
        --  --  --  --  --  --  --
        t0  t1  t2  t3  t4  t5  t6
    """
    towers = towers_arg(towers, "towers")  # (fuzz26 A13: None failed inside)
    if height is not None:
        height = checked_count(height, "height")
    names = [name for tower in towers for name in tower]
    width = max([2, len(f"t{len(towers) - 1}")] + [len(name) for name in names])
    rows = max([height or 0] + [len(tower) for tower in towers])
    lines = []
    for level in reversed(range(rows)):
        cells = [tower[level] if level < len(tower) else "" for tower in towers]
        lines.append("  ".join(cell.ljust(width) for cell in cells).rstrip())
    lines.append("  ".join("-" * width for _ in towers))
    lines.append("  ".join(base_name(k).ljust(width) for k in range(len(towers))).rstrip())
    return "\n".join(lines)


def format_problem(problem: Problem) -> str:
    """Start and goal renderings side by side under the headings ``start`` and ``goal``."""
    from neurovm.blocks.problem import Problem

    if not isinstance(problem, Problem):  # (fuzz26 A13: 5 failed inside, on .start)
        raise TypeError(f"problem must be a Problem, got {show(problem)}")
    left = format_towers(problem.start, height=problem.max_height).splitlines()
    right = format_towers(problem.goal, height=problem.max_height).splitlines()
    width = max(len(line) for line in left)
    gap = "    "
    lines = ["start".ljust(width) + gap + "goal"]
    lines += [a.ljust(width) + gap + b for a, b in zip(left, right)]
    return "\n".join(line.rstrip() for line in lines)
