"""One weight set's episode in a survey record (``problems.jsonl``), checked field by field.

A survey continues from its records, so a record it did not write (edited, or from some
other file) must not reach the summary: a NaN penalty would make ``survey.json`` invalid
JSON, and a distance without its failures would make the totals disagree. The rule, from
what :func:`neurovm.experiments.survey.run_record` writes: the distance is the number of
goal pairs missing, one failure each (a distinct goal pair, a known type and phase, a
physics step and motion inside the episode); the counts are whole numbers; the penalties
are finite and not negative; the commands (kept where either weight set failed, for the
gallery) are one finite 6-vector and one pose name per motion. :func:`read_records` reads
the file, every line checked so (moved here from :mod:`neurovm.experiments.survey`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from neurovm.atomic import loads_record, read_complete_lines
from neurovm.blocks.distance import on_top_pairs
from neurovm.errors import NeurovmError, one_line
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


# --------------------------------------------------------------------------- the records file


def read_records(path: Path, cfg: Any, *, repair: bool = False) -> list[dict]:
    """The complete lines of ``problems.jsonl``, each a record of survey ``cfg``
    (:func:`record_error`), one per problem (an exact repeat is dropped, a differing one
    refused); ``repair`` truncates a torn last line."""
    out: dict[int, dict] = {}
    for n, line in enumerate(read_complete_lines(path, "a survey records file", repair=repair), 1):
        if not line.strip():  # a blank line is no record, as in validate's (fuzz30 A2)
            continue
        try:
            rec = loads_record(line)
        except (ValueError, RecursionError):  # (fuzz17 A1: nested too deeply)
            rec = None
        bad = record_error(rec, cfg)
        if bad is None and out.setdefault(rec["index"], rec) != rec:
            bad = f" (problem {rec['index']} is recorded differently on an earlier line)"
        if bad is not None:
            raise NeurovmError(one_line(f"{path}:{n}: not a survey record{bad}"))
    return list(out.values())


def record_error(rec: Any, cfg: Any) -> str | None:
    """Why ``rec`` is not a record of survey ``cfg``'s problem at its index (``""``: not a
    JSON object), or None: every key the summary reads, an episode's per weight set."""
    from neurovm.experiments.survey import (
        RECORD_KEYS,
        _same,
        survey_problem,
        weight_sets_labels,
        world_seed,
    )

    if not isinstance(rec, dict):
        return ""
    missing = [k for k in (*RECORD_KEYS, *weight_sets_labels(cfg)) if k not in rec]
    if missing:
        return f" (no {missing[0]!r})"
    j = rec["index"]
    if not isinstance(j, int) or isinstance(j, bool):
        return f" (index {one_line(json.dumps(j), 60)} is not an integer)"
    if not 0 <= j < cfg.problems:
        return f" (index {one_line(str(j), 60)} is not one of problems 0..{cfg.problems - 1})"
    p, seed = survey_problem(cfg, j)
    if not _same([rec["problem"], rec["seed"], rec["blocks"], rec["world_seed"]],
                 [p.to_json(), seed, seed[1], world_seed(cfg.seed, j, cfg.blocks)]):
        return f" (problem {j} is not the one seed {cfg.seed} draws)"
    for label in weight_sets_labels(cfg):
        bad = episode_error(rec[label], p.goal)
        if bad is not None:
            return f" ({label!r}: {bad})"
    return None


def setting_text(value: object) -> str:
    """A survey setting as its flag takes it (3,5 for block counts, none for no value), for
    a refusal that names what a folder holds (world35 X3)."""
    from neurovm.errors import show

    if isinstance(value, list) and all(type(v) is int for v in value):
        return ",".join(map(str, value))
    return "none" if value is None else value if isinstance(value, str) else show(value, 40)


def trained_world(cfg) -> str:
    """The canonical spec of the world the survey's checkpoint was trained in (world35 X1)."""
    from neurovm.experiments.survey import _checkpoint
    from neurovm.sim.perturb import parse_world

    config = _checkpoint(str(cfg.checkpoint), str(cfg.checkpoint_sha256))["config"]
    return parse_world(str(config.get("world", "default"))).spec


#: the settings ``survey --resume`` takes from a folder's survey_config.json where the
#: command line leaves them out, and the types a value must have to be taken
RESUMED_SETTINGS = {"problems": (int,), "blocks": (list,), "seed": (int,), "noise": (int, float),
                    "checkpoint": (str, type(None)), "gallery": (int,), "world": (str,)}


def stored_settings(path: Path) -> dict[str, Any]:
    """The settings of a survey's configuration file ``path`` (survey_config.json) that
    ``--resume`` continues with: each of :data:`RESUMED_SETTINGS` present with its type
    (blocks a list of integers); {} where there is no such file or it is not JSON. A value
    left out here is the command line's, and the folder's check (``survey.run_survey``)
    refuses what does not match (docs36, fuzz36: ``--resume``'s help said it continues with the settings the survey was
    started with, and a rerun of ``survey --resume --out DIR`` was refused as other settings)."""
    try:
        if not path.is_file():
            return {}
        doc = loads_record(path.read_text(encoding="utf-8"))
    except (ValueError, OSError, RecursionError):
        return {}
    if not isinstance(doc, dict):
        return {}
    taken = {k: doc[k] for k, types in RESUMED_SETTINGS.items()
             if k in doc and type(doc[k]) in types}
    if "blocks" in taken and not all(type(b) is int for b in taken["blocks"]):
        del taken["blocks"]
    return taken
