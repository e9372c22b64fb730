"""The comparison table of training configurations (issue 13), from their run folders.

Each folder is one configuration: a single run (``DIR/summary.json``) or repeated runs
(``DIR/repeat-<r>/summary.json``, as ``neurovm train --repeats R`` writes them). Per run: the
held-out check's paired differences (tuned - compiled, 95 % CI over problems) and the wall
time; per configuration: how many runs meet each target of the issue:

- ``reward``: the held-out noisy reward improves, its CI excluding 0 (ci_low > 0);
- ``distance_halved``: the noisy symbolic distance falls by >= 50 %;
- ``noiseless_distance``, ``noiseless_penalty``: no worse, i.e. not significantly worse
  (the CI of tuned - compiled reaches 0 or below: ci_low <= 0).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from neurovm.atomic import refuse_special
from neurovm.errors import NeurovmError, one_line, show_path

TABLE_FORMAT = "neurovm-tune-table-1"
RUN_FORMAT = "neurovm-train-summary-1"
TARGETS = ("reward", "distance_halved", "noiseless_distance", "noiseless_penalty")


def _run_folders(folder: Path) -> list[Path]:
    """The finished runs of one configuration's folder: the folder itself when it holds a
    run's summary, else its ``repeat-<r>/`` folders that hold one, in repeat order."""
    own = folder / "summary.json"
    if own.exists() and _read(own).get("format") == RUN_FORMAT:
        return [folder]
    reps = sorted(folder.glob("repeat-*/summary.json"),
                  key=lambda p: int(re.sub(r"\D", "", p.parent.name) or 0))
    return [p.parent for p in reps]


def run_summaries(folder: Path | str) -> list[dict]:
    """The run summaries of one configuration's folder, in repeat order."""
    folder = Path(folder)
    runs = _run_folders(folder)
    if not runs:
        raise NeurovmError(f"{folder}: no training run summary (summary.json or "
                           f"repeat-*/summary.json): is the run finished?")
    return [_read(r / "summary.json") for r in runs]


def run_metrics(folder: Path | str) -> list[list[dict]]:
    """The per-iteration metrics of each finished run of one configuration's folder (the
    runs :func:`run_summaries` reads): what Figure 14 draws."""
    from neurovm.experiments.train_records import read_metrics

    return [read_metrics(r / "metrics.csv") for r in _run_folders(Path(folder))]


def _read(path: Path) -> dict:
    refuse_special(path, "a training summary")
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise NeurovmError(f"{path}: not a readable summary ({e})") from None
    if not isinstance(summary, dict):
        raise NeurovmError(f"{path}: not a training summary (a JSON object expected, got "
                           f"{type(summary).__name__})")
    return summary


def targets_met(paired: dict) -> dict[str, bool | None]:
    """Which of :data:`TARGETS` a held-out check meets (None: the check lacks the figure)."""

    def diff(name):
        return paired.get(name, {}).get("difference", {})

    def ok(name, test):
        d = diff(name)
        return None if d.get("ci_low") is None else bool(test(d))

    rel = paired.get("symbolic_distance", {}).get("relative_change")
    return {
        "reward": ok("reward", lambda d: d["ci_low"] > 0),
        "distance_halved": None if rel is None else rel <= -0.5,
        "noiseless_distance": ok("symbolic_distance_noiseless", lambda d: d["ci_low"] <= 0),
        "noiseless_penalty": ok("movement_penalty_noiseless", lambda d: d["ci_low"] <= 0),
    }


def run_row(s: dict) -> dict:
    """One run of the table: seed, the held-out figures, the targets, the wall time."""
    h = s.get("heldout") or {}
    paired = h.get("paired", {})
    row = {"seed": s["seed"], "algo": s["algo"], "iterations": s["iterations"],
           "episodes": s["episodes"], "wall_seconds": s["wall_seconds"],
           "heldout_problems": h.get("problems"), "heldout_noisy": h.get("noisy_episodes")}
    for name, st in paired.items():
        row[name] = {"compiled": st["compiled"], "tuned": st["tuned"],
                     "relative_change": st["relative_change"], **st["difference"]}
    met = targets_met(paired)
    row["targets"] = met
    row["all_targets"] = all(met.values()) if paired else None
    return row


def tune_table(folders: list[Path | str]) -> dict:
    """Per configuration (folder) its runs and how many meet each target."""
    configs = []
    for f in folders:
        summaries = run_summaries(f)
        try:  # a summary.json of another shape (an entry of the wrong type, one missing)
            runs = [run_row(s) for s in summaries]
            cfg = summaries[0]["config"]
            counts = {t: sum(bool(r["targets"].get(t)) for r in runs) for t in TARGETS}
            counts["all"] = sum(bool(r["all_targets"]) for r in runs)
            entry = {"folder": str(f), "label": Path(f).name, "algo": cfg["algo"],
                     "config": cfg, "runs": runs, "targets_met": counts}
            markdown_table({"configurations": [entry]})  # every cell it needs is there
        except (KeyError, TypeError, AttributeError, ValueError, IndexError) as e:
            raise NeurovmError(f"{show_path(f)}: a summary.json there is not a training run's "
                               f"summary ({type(e).__name__}: {one_line(str(e), 80)})") from None
        configs.append(entry)
    return {"format": TABLE_FORMAT, "configurations": configs}


def _ci(r: dict, name: str, digits: int = 3) -> str:
    x = r.get(name)
    if not x:
        return "–"
    if x["ci_low"] is None:
        return f"{x['mean']:+.{digits}f}"
    return f"{x['mean']:+.{digits}f} [{x['ci_low']:+.{digits}f}, {x['ci_high']:+.{digits}f}]"


def _dist(r: dict) -> str:
    x = r.get("symbolic_distance")
    if not x:
        return "–"
    rel = "" if x["relative_change"] is None else f" ({x['relative_change']:+.0%})"
    return f"{x['compiled']:.3f} → {x['tuned']:.3f}{rel}"


def markdown_table(table: dict) -> str:
    """The table as markdown: one line per run, and per configuration the target counts."""
    head = ("| configuration | seed | held-out reward Δ [95 % CI] | noisy symbolic distance | "
            "noiseless distance Δ | movement penalty Δ (noisy) | movement penalty Δ "
            "(noiseless) | training episodes | wall time (min) |")
    lines = [head, "| " + " | ".join(["---"] * 9) + " |"]
    for c in table["configurations"]:
        for r in c["runs"]:
            lines.append(f"| {c['label']} ({c['algo']}) | {r['seed']} | {_ci(r, 'reward')} | "
                         f"{_dist(r)} | {_ci(r, 'symbolic_distance_noiseless')} | "
                         f"{_ci(r, 'movement_penalty')} | "
                         f"{_ci(r, 'movement_penalty_noiseless')} | {r['episodes']:,} | "
                         f"{r['wall_seconds'] / 60:.1f} |")
    lines.append("")
    lines.append("| configuration | runs | reward CI > 0 | noisy distance −50 % | noiseless "
                 "distance no worse | noiseless penalty no worse | all |")
    lines.append("| " + " | ".join(["---"] * 7) + " |")
    for c in table["configurations"]:
        t, n = c["targets_met"], len(c["runs"])
        lines.append(f"| {c['label']} ({c['algo']}) | {n} | " + " | ".join(
            f"{t[k]}/{n}" for k in (*TARGETS, "all")) + " |")
    return "\n".join(lines) + "\n"
