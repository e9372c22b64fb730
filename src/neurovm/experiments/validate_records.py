"""The records of `neurovm validate`: the fields of a trial line in ``trials.jsonl``, and the
checks a resumed run applies to every line before it counts it (:func:`read_trials`): each
field of its type and range, and the fields consistent with each other and with the trial's
problem (a line that contradicts itself is refused, not summarized)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from neurovm import limits
from neurovm.atomic import KeyGivenTwice, loads_record, read_complete_lines
from neurovm.blocks.vocabulary import DEFAULT_BASES
from neurovm.errors import NeurovmError, show
from neurovm.sim.perturb import world_seed
from neurovm.trace import DEFAULT_MAX_TICKS

BASES = DEFAULT_BASES
MIN_BLOCKS = 2

# Fields every complete (non-error) trial line holds; tests check them.
TRIAL_FIELDS = (
    "blocks", "index", "seed", "problem", "error",  # the fields of a failed job's line
    "rvm_ticks", "nvm_ticks", "ticks_equal", "traces_equal", "trace_divergence",
    "rvm_seconds", "nvm_seconds", "rvm_network_seconds", "nvm_network_seconds",
    "rvm_physics_steps", "nvm_physics_steps", "rvm_symbolic_distance", "nvm_symbolic_distance",
    "rvm_movement_penalty", "nvm_movement_penalty", "rvm_final", "nvm_final", "rvm_outcome",
    "nvm_outcome", "nvm_penalties", "trial_seconds",
)
# Written since 2026-12-24 (the goal pairs each episode missed: its distance, recomputable);
# a line of an earlier run lacks them and is read all the same.
PAIR_FIELDS = ("rvm_missing_pairs", "nvm_missing_pairs")


def _number(v: object) -> bool:  # seconds, penalties: 1e12 is past any measurement
    return type(v) in (int, float) and 0 <= v <= 1e12  # no bool, NaN or infinity


def _ints(lo: int, hi: int, *names: str) -> dict:
    return {k: (lambda v: type(v) is int and lo <= v <= hi, f"an integer from {lo} to {hi}")
            for k in names}


_KINDS = {  # what each field of a trial line holds, as run_trial (or a failed job) writes it
    **_ints(MIN_BLOCKS, BASES, "blocks"), **_ints(0, limits.MAX_TRIALS - 1, "index"),
    **_ints(0, limits.MAX_SEED, "seed", "rvm_physics_steps", "nvm_physics_steps"),
    **_ints(0, DEFAULT_MAX_TICKS, "rvm_ticks", "nvm_ticks"),
    **_ints(0, BASES, "rvm_symbolic_distance", "nvm_symbolic_distance"),
    "error": (lambda v: v is None or isinstance(v, str) and v != "", "null or a message"),
    **{k: (lambda v: type(v) is bool, "true or false") for k in ("ticks_equal", "traces_equal")},
    "trace_divergence": (lambda v: v is None or isinstance(v, dict), "null or an object"),
    **{k: (_number, "a number from 0 to 1e12") for k in TRIAL_FIELDS if k.endswith("seconds")},
    # every trial runs in PyBullet, so every episode has a penalty (0 without motions)
    **{f"{m}_movement_penalty": (_number, "a number from 0 to 1e12") for m in ("rvm", "nvm")},
    "nvm_penalties": (lambda v: type(v) is list and all(map(_number, v)), "numbers from 0 to 1e12"),
    **{f"{m}_final": (lambda v: isinstance(v, list) and all(isinstance(t, list) and all(
        isinstance(b, str) for b in t) for t in v), "a list of towers") for m in ("rvm", "nvm")},
    **{f"{m}_outcome": (lambda v: v in ("halt", "fault", "limit"), "halt, fault or limit")
       for m in ("rvm", "nvm")},
}

def read_trials(path: Path, *, repair: bool = False) -> list[dict]:
    """The complete lines of ``trials.jsonl``, each one :func:`check_trial` accepts, one per
    trial: a line repeated is read once, and a trial that failed to run may be recorded
    again later (a resume runs it again: fuzz17 B6), its last line counting; other pairs
    of different lines of one trial are refused. ``repair`` truncates a torn last line."""
    first: dict[tuple, tuple[int, dict]] = {}
    for n, line in enumerate(read_complete_lines(path, "a trials file", repair=repair), 1):
        if not line.strip():
            continue
        try:
            rec = loads_record(line)
            check_trial(rec)
        except (ValueError, TypeError, RecursionError) as e:  # (fuzz17 A1: JSON nested deep)
            bad_json = isinstance(e, (json.JSONDecodeError, RecursionError, KeyGivenTwice))
            why = "not a trial record" if bad_json else e
            raise NeurovmError(f"{path}:{n}: {why}") from None
        m, seen = first.setdefault((b := rec["blocks"], i := rec["index"]), (n, rec))
        if seen.get("error") is not None and seen != rec:
            first[(b, i)] = (n, rec)  # a failed trial run again
        elif seen != rec:
            raise NeurovmError(f"{path}:{n}: trial ({b} blocks, #{i}) is recorded differently "
                               f"on line {m}; use another --out")
    return [rec for _, rec in first.values()]


def _written_world(world: object) -> bool:
    """``world`` is what validate writes of a setting other than the default: its canonical
    spec (world35 X7: any text was taken, "hard" or "servo_bias=5", and a --resume was then
    told to give "--world hard" when it had)."""
    from neurovm.sim.perturb import parse_world

    try:
        return isinstance(world, str) and world != "default" and parse_world(world).spec == world
    except NeurovmError:
        return False


def check_trial(rec: object) -> None:
    """``rec`` is a trial line as this version writes it: exactly its fields (and ``world``,
    ``world_seed`` under another world setting), each of its type and range, consistent."""
    if not isinstance(rec, dict):
        raise TypeError("not a trial record")
    failed = rec.get("error") is not None
    fields = set(TRIAL_FIELDS[:5] if failed else TRIAL_FIELDS)
    if not failed and any(k in rec for k in PAIR_FIELDS):  # both, or (an older line) neither
        fields |= set(PAIR_FIELDS)
    world = {"world"} if failed else {"world", "world_seed"}
    if (have := set(rec) - (world if world <= set(rec) else set())) != fields:
        k = min(have ^ fields)
        why = " (a failed trial's line holds no results)" if failed and k in have else ""
        raise ValueError(f"{'unknown' if k in have else 'no'} field {show(k)}{why}")
    for k, (ok, what) in _KINDS.items():
        if k in fields and not ok(rec[k]):
            raise ValueError(f"{k} must be {what}, got {show(rec[k])}")
    if "world" in rec and not (_written_world(rec["world"]) and (failed or rec["world_seed"]
                               == world_seed(rec["seed"], rec["blocks"], rec["index"]))):
        raise ValueError("world must be a setting as validate writes one (a perturbed world's "
                         "canonical spec), world_seed the one the trial's world draws")
    if not failed and rec["ticks_equal"] != (rec["rvm_ticks"] == rec["nvm_ticks"]):
        raise ValueError("ticks_equal contradicts rvm_ticks and nvm_ticks")
    if not failed and rec["traces_equal"] != (rec["trace_divergence"] is None):
        raise ValueError("traces_equal contradicts trace_divergence")
    if not failed and (d := rec["trace_divergence"]) is not None and not (
            set(d) == {"tick", "register", "expected", "got"} and type(d["tick"]) is int
            and 0 <= d["tick"] <= max(rec["rvm_ticks"], rec["nvm_ticks"])
            and isinstance(d["register"], str) and d["register"]):
        raise ValueError("trace_divergence must be null or {tick, register, expected, got} "
                         "with a tick of the runs")
    if not failed:
        _check_results(rec)


def _check_results(rec: dict) -> None:
    """The results of one trial agree with each other and with its problem."""
    if rec["traces_equal"] and not rec["ticks_equal"]:
        raise ValueError("traces_equal is true for runs of different lengths")
    if rec["traces_equal"] and rec["rvm_outcome"] != rec["nvm_outcome"]:
        raise ValueError("traces_equal is true for runs of different outcomes")
    p = rec["problem"]
    blocks = (sorted(b for t in p["start"] for b in t) if isinstance(p, dict) and isinstance(
        p.get("start"), list) and all(isinstance(t, list) for t in p["start"]) else None)
    if blocks is None or len(blocks) != rec["blocks"]:
        raise ValueError(f"problem must be a problem of {rec['blocks']} blocks")
    for m in ("rvm", "nvm"):
        if rec[f"{m}_symbolic_distance"] > rec["blocks"]:  # one goal pair per block (eq. 10)
            raise ValueError(f"{m}_symbolic_distance {rec[f'{m}_symbolic_distance']} exceeds "
                             f"the {rec['blocks']} goal pairs of the trial")
        final = rec[f"{m}_final"]
        if len(final) != p.get("bases") or sorted(b for t in final for b in t) != blocks:
            raise ValueError(f"{m}_final is not a placement of the problem's blocks on its "
                             "bases")
        if f"{m}_missing_pairs" in rec:
            _check_missing(rec, m, p)
        if rec[f"{m}_network_seconds"] > rec[f"{m}_seconds"] * (1 + 1e-9):  # (fuzz16 A5)
            raise ValueError(f"{m}_network_seconds exceed {m}_seconds, the episode they are in")
    motions = len(rec["nvm_penalties"])  # the RVM's too where the traces are equal
    for m in ("nvm", "rvm") if rec["traces_equal"] else ("nvm",):
        if rec[f"{m}_physics_steps"] < motions:  # a step per motion at least
            raise ValueError(f"{m}_physics_steps are fewer than its motions (nvm_penalties)")
        if rec[f"{m}_physics_steps"] > motions * _most_motion_steps():  # (fuzz28 C1: 10**12)
            raise ValueError(f"{m}_physics_steps exceed what {motions} motions can take")
    total, pens = rec["nvm_movement_penalty"], rec["nvm_penalties"]
    if abs(sum(pens) - total) > 1e-3 * total + 1e-6:  # (4 digits each)
        raise ValueError(f"nvm_penalties add up to {sum(pens):.6g}, not nvm_movement_penalty "
                         f"{total:.6g}")


def _check_missing(rec: dict, m: str, problem: dict) -> None:
    """``<m>_missing_pairs``: distinct goal pairs of the problem, as many as the distance."""
    from neurovm.blocks.distance import on_top_pairs

    pairs, goal = rec[f"{m}_missing_pairs"], problem.get("goal")
    ok = isinstance(goal, list) and all(isinstance(t, list) for t in goal) and isinstance(
        pairs, list) and all(isinstance(q, list) and len(q) == 2 and all(
            isinstance(b, str) for b in q) for q in pairs)
    if not ok or not {tuple(q) for q in pairs} <= on_top_pairs(goal):
        raise ValueError(f"{m}_missing_pairs must be goal pairs [below, above] of the problem")
    if len({tuple(q) for q in pairs}) != len(pairs) or len(pairs) != rec[
            f"{m}_symbolic_distance"]:
        raise ValueError(f"{m}_missing_pairs must be {rec[f'{m}_symbolic_distance']} distinct "
                         f"pairs ({m}_symbolic_distance), got {len(pairs)}")


def _most_motion_steps() -> int:
    """The most physics steps one motion can take: the longest joint-space move within
    MAX_JOINT_TARGET of 0, by the L2 norm (the longer one), at JOINT_SPEED."""
    from neurovm.blocks.vocabulary import NUM_JOINTS
    from neurovm.sim.motion import JOINT_SPEED, MAX_JOINT_TARGET, TIME_STEP

    longest = math.sqrt(NUM_JOINTS) * 2 * MAX_JOINT_TARGET
    return math.ceil(longest / JOINT_SPEED / TIME_STEP) + 1
