"""A symbolic blocks world that executes the gripper poses a machine emits.

It keeps its own towers, independent of the program's bookkeeping (``obj_at``, ``loc_of``), so
comparing the two catches a program that believes it moved a block it never held.

Poses (paper §3.2): ``to{k}_{h}`` is the gripper at level ``h`` of base ``k`` with the gripper
open, ``tc{k}_{h}`` the same closed; ``h`` runs 0..max_height, where ``h == max_height`` is the
perch above a full tower. ``rest`` is transit and changes nothing. Only a change of the gripper
state does anything: opening to closing is a grasp at that place, closing to opening a release.
Moving with the gripper state unchanged is transit (collisions are not modelled).

After an error the world goes on, doing what the physical world would do where that is clear:

- a grasp that finds no block, or a block with another on top, closes on nothing;
- a release above the top of its tower (on a gap, or in the air at the perch) lets the block
  fall onto that tower when it has room;
- a release inside a tower (on an occupied place), or onto a full tower, loses the block: it
  leaves play, ``lost`` lists it, and ``towers()`` no longer shows it.

Every error is kept in ``errors`` with the 0-based index of the pose that caused it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from neurovm.blocks.distance import symbolic_distance
from neurovm.blocks.problem import Problem
from neurovm.blocks.vocabulary import REST, parse_pose, pose_symbol, pose_symbols

__all__ = ["REST", "SymbolicWorld", "WorldError", "all_poses", "parse_pose", "pose_symbol"]


@dataclass(frozen=True)
class WorldError:
    """A motion that a real gripper could not have carried out as the program intended."""

    step: int  # 0-based index of the offending pose among all poses applied
    pose: str
    message: str

    def __str__(self) -> str:
        return f"step {self.step} ({self.pose}): {self.message}"


def all_poses(bases: int, max_height: int) -> list[str]:
    """Every pose symbol of a world: ``rest``, then ``to``/``tc`` at each base and level."""
    return [REST, *pose_symbols(bases, max_height)]


class SymbolicWorld:
    """The towers of ``problem.start`` and a gripper (open, empty) that ``apply`` moves."""

    def __init__(self, problem: Problem) -> None:
        if not isinstance(problem, Problem):  # (api35 X7: "'int' object has no attribute")
            raise TypeError(f"problem must be a Problem, got {type(problem).__name__}")
        self.problem = problem
        self._towers = [list(tower) for tower in problem.start]
        self._closed = False
        self._holding: str | None = None
        self._lost: list[str] = []
        self._errors: list[WorldError] = []
        self._steps = 0

    # ---------------------------------------------------------------- state

    def towers(self) -> list[list[str]]:
        """A copy of the towers, one per base, bottom to top (the shape of ``problem.start``)."""
        return [list(tower) for tower in self._towers]

    @property
    def holding(self) -> str | None:
        return self._holding

    @property
    def gripper_closed(self) -> bool:
        return self._closed

    @property
    def lost(self) -> list[str]:
        """Blocks that left play through a bad release, in order."""
        return list(self._lost)

    @property
    def errors(self) -> list[WorldError]:
        return list(self._errors)

    @property
    def steps(self) -> int:
        """How many poses have been applied (``rest`` included)."""
        return self._steps

    def symbolic_distance(self) -> int:
        """Paper §3.4 distance from the goal; a held or lost block satisfies nothing."""
        return symbolic_distance(self.problem.goal, self._towers)

    # ---------------------------------------------------------------- motion

    def apply(self, pose: str) -> WorldError | None:
        """Move the gripper to ``pose``; returns the error it caused, if any."""
        parsed = parse_pose(pose, self.problem.bases, self.problem.max_height)
        step = self._steps
        self._steps += 1
        if parsed is None:
            return None
        base, level, closed = parsed
        if closed == self._closed:
            return None
        self._closed = closed
        message = self._grasp(base, level) if closed else self._release(base, level)
        if message is None:
            return None
        error = WorldError(step, pose, message)
        self._errors.append(error)
        return error

    def apply_all(self, poses: Iterable[str]) -> list[WorldError]:
        """Apply poses in order; returns the errors they caused."""
        caused = [self.apply(pose) for pose in poses]
        return [error for error in caused if error is not None]

    def _grasp(self, base: int, level: int) -> str | None:
        if level == self.problem.max_height:
            return None  # closing on air at the perch is a legal (if idle) motion
        tower = self._towers[base]
        if level >= len(tower):
            return f"picked from an empty place: t{base} level {level} (tower height {len(tower)})"
        if level < len(tower) - 1:
            return (
                f"picked a block that is not on top: {tower[level]} at t{base} level {level} "
                f"is under {tower[level + 1]}"
            )
        self._holding = tower.pop()
        return None

    def _release(self, base: int, level: int) -> str | None:
        block, self._holding = self._holding, None
        if block is None:
            return None  # opening an empty gripper
        tower = self._towers[base]
        max_height = self.problem.max_height
        if level == len(tower) < max_height:
            tower.append(block)
            return None
        if level < len(tower):
            self._lost.append(block)
            return (
                f"placed {block} on an occupied place: t{base} level {level} holds "
                f"{tower[level]}; the block is lost"
            )
        if len(tower) == max_height:  # so level == max_height: the perch of a full tower
            self._lost.append(block)
            return (
                f"placed {block} above max_height {max_height} on full tower t{base}; "
                "the block is lost"
            )
        fell_to = len(tower)
        tower.append(block)
        if level == max_height:
            return f"dropped {block} in the air above t{base}; it fell to level {fell_to}"
        return (
            f"placed {block} on a gap at t{base} level {level} (tower height {fell_to}); "
            f"it fell to level {fell_to}"
        )
