"""One weight set's episode in a survey record (``problems.jsonl``), checked field by field.

A survey continues from its records, so a record it did not write (edited, or from some
other file) must not reach the summary: a NaN penalty would make ``survey.json`` invalid
JSON, and a distance without its failures would make the totals disagree. The rule, from
what :func:`neurovm.experiments.survey.run_record` writes: the distance is the number of
goal pairs missing, one failure each (a distinct goal pair, a known type and phase, a
physics step and motion inside the episode); the counts are whole numbers; the penalties
are finite and not negative; the commands (kept where either weight set failed, for the
gallery) are one finite 6-vector and one pose name per motion.
"""

from __future__ import annotations

import math
from typing import Any

from neurovm.blocks.distance import on_top_pairs
from neurovm.errors import one_line
from neurovm.experiments.failures import FAILURE_TYPES, PHASES

RUN_KEYS = ("distance", "failures", "events", "movement_penalty", "phase_penalties", "motions",
            "physics_steps")  # of each weight set's episode (run_record)
FAILURE_KEYS = ("below", "above", "type", "step", "motion", "phase", "cube", "detail")


def _count(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and x >= 0


def _amount(x: Any) -> bool:
    return (isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
            and x >= 0)


def episode_error(run: Any, goal: list[list[str]]) -> str | None:
    """What is wrong with one weight set's episode ``run`` of a problem with ``goal``
    towers (None: nothing)."""
    if not isinstance(run, dict) or any(k not in run for k in RUN_KEYS):
        return "is not an episode's record"
    for k in ("distance", "events", "motions", "physics_steps"):
        if not _count(run[k]):
            return f"{k} {one_line(repr(run[k]), 40)} is not a whole number"
    if not _amount(run["movement_penalty"]):
        return f"movement_penalty {one_line(repr(run['movement_penalty']), 40)} is not a " \
               "finite number >= 0"
    phases = run["phase_penalties"]
    if not isinstance(phases, dict) or any(
            p not in PHASES or not _amount(v) for p, v in phases.items()):
        return "phase_penalties is not a table of phases to finite numbers >= 0"
    if abs(sum(phases.values()) - run["movement_penalty"]) > 1e-9 * max(
            1.0, run["movement_penalty"]):  # (the same motions' penalties, summed by phase)
        return "phase_penalties do not add up to movement_penalty"
    if run["physics_steps"] < run["motions"]:
        return "physics_steps are fewer than its motions (a motion is one step at least)"
    pairs = on_top_pairs(goal)
    fails = run["failures"]
    if run["distance"] > len(pairs):
        return f"distance {run['distance']} is more than the goal's {len(pairs)} on-top pairs"
    if not isinstance(fails, list) or len(fails) != run["distance"]:
        return "failures: not one per missing goal pair (its distance)"
    seen = set()
    for f in fails:
        bad = _failure_error(f, pairs, run["motions"], run["physics_steps"])
        if bad is None and (f["below"], f["above"]) in seen:
            bad = "a goal pair fails twice"
        if bad is not None:
            return f"failure: {bad}"
        seen.add((f["below"], f["above"]))
    return _commands_error(run)


def _failure_error(f: Any, pairs: set, motions: int, steps: int) -> str | None:
    if not isinstance(f, dict) or sorted(f) != sorted(FAILURE_KEYS):
        return f"not a failure (keys {', '.join(FAILURE_KEYS)})"
    if (f["below"], f["above"]) not in pairs:
        return f"{one_line(repr((f['below'], f['above'])), 60)} is not a goal pair"
    if f["type"] not in FAILURE_TYPES or (f["phase"] is not None and f["phase"] not in PHASES):
        return f"type {one_line(repr(f['type']), 30)} or phase {one_line(repr(f['phase']), 30)}"
    for k, end in (("step", steps), ("motion", motions)):
        if f[k] is not None and not (_count(f[k]) and f[k] < max(end, 1)):
            return f"{k} {one_line(repr(f[k]), 30)} is not in the episode"
    if not isinstance(f["detail"], str) or not (f["cube"] is None or isinstance(f["cube"], str)):
        return "its cube or detail is not text"
    return None


def _commands_error(run: dict) -> str | None:
    if ("joints" in run) != ("poses" in run):
        return "joints and poses: one without the other"
    if "joints" not in run:
        return "no commands kept for a failed episode" if run["distance"] else None
    joints, poses = run["joints"], run["poses"]
    if not (isinstance(joints, list) and isinstance(poses, list)
            and len(joints) == len(poses) == run["motions"]):
        return "joints and poses: not one per motion"
    if not all(isinstance(p, str) for p in poses) or not all(
            isinstance(j, list) and len(j) == 6 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in j) for j in joints):
        return "joints and poses: not six finite angles and a pose name per motion"
    return None
