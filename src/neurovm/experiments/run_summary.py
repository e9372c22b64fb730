"""Whether a training run's ``summary.json`` contradicts itself: its counts and settings, its
config as a training configuration, and its held-out statistics recomputed from the episodes
it keeps (:func:`summary_error`, read by ``tune-table`` and by ``train --resume`` to reuse a
finished run's check)."""

from __future__ import annotations

import math

from neurovm import limits
from neurovm.errors import NeurovmError, one_line, show

#: what every held-out check of a run's summary holds (``heldout.heldout_check``'s keys but
#: ``machine_did_not_halt``, which runs before tune33 X6 lack)
HELD_OUT_KEYS = ("iteration", "problems", "noisy_episodes", "blocks", "bases", "seed",
                 "paired", "episodes", "seconds")

def summary_error(s: dict) -> str | None:
    """Why a run's summary contradicts itself (its run's settings, its counts, its held-out
    statistics recomputed from the episodes it keeps), or None; a summary of another shape
    is left to :func:`tune_table`'s reading."""
    from neurovm.experiments.heldout import paired_statistics

    cfg = s.get("config")
    if not isinstance(cfg, dict):
        return None
    if (why := _config_error(cfg)) is not None:
        return why
    for key in ("seed", "iterations", "episodes"):  # (fuzz15 F18: false, 2.0 were taken)
        if key in s and type(s[key]) is not int:
            return f"{key} {show(s[key])} is not a whole number"
    for key in ("seed", "algo", "iterations"):
        if key in s and s[key] != cfg.get(key):
            return f"{key} {show(s[key])} is not the run's configured {show(cfg.get(key))}"
    try:
        per_run = cfg["iterations"] * cfg["problems"] * cfg["episodes"]
    except (KeyError, TypeError):
        return None
    if s.get("episodes") != per_run:
        return f"episodes {show(s.get('episodes'))} is not iterations x problems x episodes ({per_run})"
    for key in ("wall_seconds", "training_seconds"):  # (cmp34 X7: 1e300 s was tabled)
        if not (isinstance(s.get(key, 0), (int, float)) and
                0 <= s.get(key, 0) <= limits.MAX_RUN_SECONDS):
            return f"{key} {show(s.get(key))} is not a duration (0 to 100 years)"
    last = s.get("last_iteration")
    if "last_iteration" in s and not (isinstance(last, dict) and "iteration" in last):
        return f"last_iteration {show(last, 40)} is not the run's last iteration's figures"
    if isinstance(last, dict) and last["iteration"] != cfg["iterations"] - 1:
        return f"last_iteration.iteration {show(last['iteration'])} is not the run's last"
    h = s.get("heldout")
    if h is None and cfg.get("heldout_problems"):  # (fuzz22 B1: a row of dashes)
        return f"heldout is missing, though the run's heldout_problems is {cfg['heldout_problems']}"
    if h is None:
        return None
    # (cmp34 X2: a check that was no mapping, or lacked its episodes, was tabled unchecked:
    # a row of dashes, or statistics edited at will)
    if not isinstance(h, dict):
        return (f"heldout {show(h)} is not a held-out check (its figures and episodes), so "
                "this is not a training run's summary")
    if not cfg.get("heldout_problems"):
        return (f"heldout is there, though the run's heldout_problems is "
                f"{show(cfg.get('heldout_problems'))}, so this is not a training run's summary")
    if not isinstance(h.get("episodes"), dict):
        return (f"heldout.episodes is {'missing' if 'episodes' not in h else show(h['episodes'])}"
                " (the check's statistics cannot be recomputed), so this is not a training "
                "run's summary")
    # (cmp34 X10: a check without its seconds, iteration, seed, bases or blocks was tabled,
    # the checks of those fields passed over; machine_did_not_halt came later: optional)
    if (gone := next((k for k in HELD_OUT_KEYS if k not in h), None)) is not None:
        return (f"heldout lacks {show(gone)}, which every held-out check a run writes holds, "
                "so this is not a training run's summary")
    from neurovm.experiments.heldout import HELDOUT_SEED

    if not (isinstance(h.get("seconds", 0), (int, float)) and h.get("seconds", 0) >= 0):
        return f"heldout.seconds {show(h.get('seconds'))} is not a duration"
    wall, parts = s.get("wall_seconds"), (s.get("training_seconds"), h.get("seconds"))
    if all(isinstance(x, (int, float)) for x in (wall, *parts)) and not math.isclose(
            wall, sum(parts), rel_tol=1e-9, abs_tol=1e-6):  # (fuzz22 B1: 10000 min shown)
        return (f"wall_seconds {show(wall)} is not training_seconds + heldout.seconds "
                f"({show(sum(parts))})")
    from neurovm.experiments.train import MAX_CHECK_SECONDS  # (train imports this module)

    if h.get("seconds", 0) > MAX_CHECK_SECONDS:  # (cmp34 X7: as train --resume holds it)
        return f"heldout.seconds {show(h['seconds'])} is not a duration (0 to a year)"
    for key in ("iteration", "problems", "noisy_episodes", "bases", "seed"):  # (check15 K3)
        if key in h and type(h[key]) is not int:
            return f"heldout.{key} {show(h[key])} is not a whole number"
    if "blocks" in h and not (isinstance(h["blocks"], list)
                              and all(type(b) is int for b in h["blocks"])):
        return f"heldout.blocks {show(h['blocks'])} is not a list of block counts"
    stopped = h.get("machine_did_not_halt", {})  # (fuzz23 A1/B1: a list crashed a resume)
    if not (isinstance(stopped, dict) and set(stopped) <= {"compiled", "tuned"} and all(
            type(n) is int and 0 <= n <= h.get("problems", 0) for n in stopped.values())):
        return f"heldout.machine_did_not_halt {show(stopped)} is not a count per weight set"
    for key, want in (("iteration", cfg["iterations"]), ("seed", HELDOUT_SEED)):
        if key in h and h[key] != want:  # (fuzz22 B1: resume's check would redo it)
            what = "iterations" if key == "iteration" else "held-out check's seed"
            return f"heldout.{key} {show(h[key])} is not the run's {what} {show(want)}"
    try:
        eps = h["episodes"]
        shapes = {len(eps[w][k]) for w in ("compiled", "tuned")
                  for k in ("symbolic_distance", "movement_penalty")}
        if shapes != {h["problems"]}:
            return f"heldout.problems {show(h['problems'])} is not the episodes' {min(shapes)} problems"
        widths = {len(row) for w in ("compiled", "tuned")
                  for k in ("symbolic_distance", "movement_penalty") for row in eps[w][k]}
        if widths != {1 + h["noisy_episodes"]}:
            return (f"heldout.noisy_episodes {show(h['noisy_episodes'])} is not the episodes' "
                    f"{min(widths) - 1} noisy ones")
        if (why := _episodes_error(eps, h.get("blocks", cfg.get("blocks")))) is not None:
            return why
        again = paired_statistics(eps["compiled"], eps["tuned"])
    except (KeyError, TypeError, ValueError, ArithmeticError) as e:
        return f"heldout.episodes are not a held-out check's ({type(e).__name__})"
    for key, ran in (("problems", "heldout_problems"), ("noisy_episodes", "heldout_noisy"),
                     ("bases", "bases"), ("blocks", "blocks")):  # (fuzz15 F17)
        if key in h and h[key] != cfg.get(ran):
            return f"heldout.{key} {show(h[key])} is not the run's {ran} {show(cfg.get(ran))}"
    bad = _first_difference(h.get("paired"), again, "heldout.paired")
    return None if bad is None else f"{bad} is not what its episodes give"


def _config_error(cfg: dict) -> str | None:
    """Why a summary's ``config`` is no training configuration, by the rules a checkpoint's
    is held to (cmp34 X8: lr -0.0005, epsilon {}, dtype ['float32'], a trainable None were
    tabled, and `episodes` {} skipped every check of the held-out statistics after it)."""
    from dataclasses import MISSING, fields

    from neurovm.experiments.checkpoint import LATER_KEYS, config_errors
    from neurovm.experiments.train_config import TrainConfig

    # a setting a run wrote before it existed (missing, or None then) is its default
    later = {f.name: f.default for f in fields(TrainConfig)
             if f.name in LATER_KEYS and f.default is not MISSING}
    cfg = {**cfg, **{k: v for k, v in later.items() if k in cfg and cfg[k] is None}}
    if errs := config_errors(cfg):
        return errs[0]
    try:
        TrainConfig.from_dict(cfg)
    except (NeurovmError, TypeError, ValueError) as e:
        return one_line(f"config: {e}")
    return None


def _episodes_error(eps: dict, blocks: object) -> str | None:
    """Why the held-out episodes' numbers are none a check gives, or None: each a number (not
    text, not true/false), a symbolic distance a whole count of goal pairs from 0 to the
    largest of ``blocks``, a movement penalty not negative (cmp34 X3: '0', false, a distance
    of -3 or 0.5 and a penalty of -1 were tabled, as their recomputed statistics agreed), and
    none past 1e9 in size (cmp34 X1: a finite 1e160 overflowed the t interval)."""
    top = max(blocks) if isinstance(blocks, list) and blocks and all(
        type(b) is int for b in blocks) else limits.MAX_BLOCKS
    for w in ("compiled", "tuned"):
        for k in ("symbolic_distance", "movement_penalty"):
            for p, row in enumerate(eps[w][k]):
                if not isinstance(row, list):
                    return f"heldout.episodes.{w}.{k}[{p}] is {show(row)}, not a problem's episodes"
                for n, x in enumerate(row):
                    where = f"heldout.episodes.{w}.{k}[{p}][{n}] = {show(x)}"
                    if type(x) not in (int, float):
                        return f"{where} is not a number"
                    if abs(x) > limits.MAX_RESULT_MAGNITUDE:
                        return (f"{where} is past {limits.MAX_RESULT_MAGNITUDE:g} in size: no "
                                "episode's figure")
                    if k == "symbolic_distance" and not (0 <= x <= top and x == int(x)):
                        return (f"{where} is not a symbolic distance (a whole count of goal "
                                f"pairs, 0 to {top})")
                    if k == "movement_penalty" and x < 0:
                        return f"{where} is not a movement penalty (one below 0)"
    return None


def _first_difference(saved: object, again: object, name: str) -> str | None:
    """The first field where ``saved`` is not ``again`` (numbers to 1e-9, relative)."""
    if isinstance(again, dict):
        if not isinstance(saved, dict) or set(saved) != set(again):
            return name
        return next((d for k in again if (d := _first_difference(
            saved[k], again[k], f"{name}.{k}")) is not None), None)
    if isinstance(again, float) and isinstance(saved, (int, float)) and not isinstance(saved, bool):
        return None if math.isclose(saved, again, rel_tol=1e-9, abs_tol=1e-12) else name
    return None if saved == again else name
