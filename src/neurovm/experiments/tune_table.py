"""The comparison table of training configurations (issue 13), from their run folders.

Each folder is one configuration: a single run (``DIR/summary.json``) or repeated runs
(``DIR/repeat-<r>/summary.json``, as ``neurovm train --repeats R`` writes them). Per run the
held-out paired differences (tuned - compiled, 95 % CI over problems) and the wall time; per
configuration how many runs meet each target of the issue:

- ``reward``: the held-out noisy reward improves, its CI excluding 0 (ci_low > 0);
- ``distance_halved``: the noisy symbolic distance falls by >= 50 %;
- ``noiseless_distance``, ``noiseless_penalty``: not significantly worse (ci_low <= 0).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from neurovm import limits
from neurovm.atomic import KeyGivenTwice, loads_record, refuse_special
from neurovm.errors import NeurovmError, escaped_bytes, one_line, show, show_path
from neurovm.experiments.run_folders import (  # noqa: F401 (RunFolderWarning: its callers)
    REPEAT,
    RunFolderWarning,
    _repeat,
    _warn_of_gaps,
    check_folders,
    check_one_configuration,
    check_record,
    figure_name,
    refuse_in_use,
    refuse_one_run_twice,
    table_warnings,
)
from neurovm.experiments.run_summary import summary_error

TABLE_FORMAT = "neurovm-tune-table-1"
RUN_FORMAT = "neurovm-train-summary-1"
TARGETS = ("reward", "distance_halved", "noiseless_distance", "noiseless_penalty")
FIGURE_COLUMNS = ("mean_reward", "mean_symbolic_distance")  # of metrics.csv: Figure 14


def _run_folders(folder: Path) -> list[Path]:
    """The finished runs of one configuration's folder: the folder itself when it holds a
    run's summary, else its ``repeat-<digits>/`` folders that hold one, in repeat order
    (another name, a copy like ``repeat-0-backup``, is no run; two folders of one repeat
    number, ``repeat-01`` and ``repeat-1``: a one-line NeurovmError)."""
    if (own := folder / "summary.json").exists() and _read(own).get("format") == RUN_FORMAT:
        return [folder]
    runs: dict[int, Path] = {}
    for p in sorted(folder.glob("repeat-*/summary.json")):
        m = REPEAT.fullmatch(p.parent.name)
        if m is None:
            continue
        r = int(m.group(1))
        if p.parent.is_symlink():  # (fuzz23 B3: one run counted in two folders)
            raise NeurovmError(f"{show_path(p.parent)} is a symbolic link: a repeat is its "
                               "folder's own run (train refuses one too)")
        if (fmt := _read(p).get("format")) != RUN_FORMAT:  # (fuzz16 C4: repeat-2 -> .)
            raise NeurovmError(f"{show_path(p)}: not a training run's summary (format "
                               f"{show(fmt)}, expected {RUN_FORMAT})")
        if r in runs:
            raise NeurovmError(f"{show_path(folder)}: {show_path(runs[r].name)} and "
                               f"{show_path(p.parent.name)} are both repeat {r}: keep one")
        runs[r] = p.parent
    return [runs[r] for r in sorted(runs)]


def run_summaries(folder: Path | str) -> list[dict]:
    """The run summaries of one configuration's folder, in repeat order."""
    if not (folder := Path(folder)).exists():
        raise NeurovmError(f"{show_path(folder)}: no such folder")
    if not folder.is_dir():  # (fuzz15 F24: <(echo) read as a run not finished)
        raise NeurovmError(f"{show_path(folder)}: not a folder (give a training run's folder)")
    runs = _run_folders(folder)
    _warn_of_gaps(folder, runs)
    if not runs and (own := folder / "summary.json").exists():  # (fuzz19 C2: validate's)
        raise NeurovmError(f"{show_path(own)}: not a training run's summary (format "
                           f"{show(_read(own).get('format'))}, expected {RUN_FORMAT})")
    if not runs:
        raise NeurovmError(f"{show_path(folder)}: no training run summary (summary.json or "
                           "repeat-*/summary.json): is the run finished?")
    summaries, seeds = [], {}
    first: tuple[int, Path] | None = None  # (S, the first repeat folder)
    for r in runs:
        refuse_in_use(r)
        summary = _read(r / "summary.json")
        why = summary_error(summary) or _config_file_error(r, summary)
        if why is None and isinstance(summary.get("config"), dict) and \
                "last_iteration" not in summary:  # (cmp34 X5: its metrics went unchecked)
            why = "last_iteration is missing (the run's last iteration's figures)"
        if why is not None:
            raise NeurovmError(one_line(f"{show_path(r / 'summary.json')}: {why}"))
        seed = summary.get("seed")
        if isinstance(seed, int) and seed in seeds:  # a run is deterministic: one run twice
            raise NeurovmError(f"{show_path(folder)}: {show_path(seeds[seed].name)} and "
                               f"{show_path(r.name)} are both runs of seed {seed}, one run "
                               "counted twice (a copy?): keep one")
        seeds[seed] = r
        base = _base_seed(r, seed)  # repeat-<r> of --repeats runs seed S + r (check15 K4)
        if base is not None and first is None:
            first = (base, r)
        elif base is not None and first is not None and first[0] != base:
            raise NeurovmError(f"{show_path(folder)}: {show_path(first[1].name)} is a run of "
                               f"seed {first[0] + _repeat(first[1])} and {show_path(r.name)} of "
                               f"seed {seed}: repeat r of a folder runs seed S + r (a renamed "
                               "copy?)")
        summaries.append(summary)
    check_one_configuration(folder, runs, [s.get("config") for s in summaries])
    return summaries


def _config_file_error(run: Path, summary: dict) -> str | None:
    """The summary's ``config`` is not the run folder's config.json (fuzz15 F17: a summary
    edited to lr 0.5 and world hard was reported so). A run writes both from one config."""
    path = run / "config.json"
    if not path.exists() or not isinstance(summary.get("config"), dict):
        return None
    refuse_special(path, "a training run's configuration")  # (fuzz17 A4: a FIFO waited on)
    try:  # (cmp34 X4: a key given twice was read last-wins)
        written = loads_record(path.read_text(encoding="utf-8"))
    except KeyGivenTwice:
        return "its run's config.json gives a key twice (which one holds?)"
    except (OSError, ValueError, RecursionError):
        return "its run's config.json is not readable JSON"
    if not isinstance(written, dict):
        return "its run's config.json is not a configuration"
    diff = next((k for k in sorted({*written, *summary["config"]})
                 if json.dumps(written.get(k)) != json.dumps(summary["config"].get(k))), None)
    n, m = written.get(diff), summary["config"].get(diff)
    if diff == "iterations" and type(n) is int and type(m) is int and n > m:  # (fuzz30 A1)
        return f"the run is not finished ({m} iterations; config.json asks {n}): resume it"
    return diff and f"config.{diff} {show(m)} is not its run's config.json ({show(n)})"


def _base_seed(run: Path, seed: object) -> int | None:
    """S of a ``repeat-<r>`` run of seed S + r (None: not a repeat folder, or no seed)."""
    if REPEAT.fullmatch(run.name) is None or type(seed) is not int:
        return None
    return seed - _repeat(run)


def run_metrics(folder: Path | str, required: bool = True) -> list[list[dict]]:
    """The per-iteration metrics of each run :func:`run_summaries` reads: Figure 14's, so
    every ``metrics.csv`` must be there with its columns (else one line). ``required=False``
    (the table alone): a run without one is passed over; one that is there is checked."""
    out = []
    for r in _run_folders(Path(folder)):
        if not required and not (r / "metrics.csv").exists():
            continue
        summary = _read(r / "summary.json")
        rows, done = _figure_rows(r / "metrics.csv"), summary.get("iterations")
        if len(rows) != done:
            raise NeurovmError(f"{show_path(r / 'metrics.csv')}: {len(rows)} iterations, where "
                               f"its summary.json says {show(done)}")
        # (fuzz16 A3: the mean reward; cmp34 X5: every figure of the last row, and the
        # training seconds the table's wall time adds up, which a run sums from its rows)
        last = summary.get("last_iteration")
        if isinstance(last, dict) and (k := next((k for k in sorted({*last, *rows[-1]})
                                                  if not _same_figure(last.get(k, "missing"),
                                                                      rows[-1].get(k))), None)):
            raise NeurovmError(f"{show_path(r)}: metrics.csv and summary.json are of different "
                               f"runs (the last iteration's {k.replace('_', ' ')} differs)")
        secs = summary.get("training_seconds")
        if "seconds" in rows[-1] and isinstance(secs, (int, float)) and not math.isclose(
                secs, math.fsum(row["seconds"] for row in rows), rel_tol=1e-9, abs_tol=1e-6):
            raise NeurovmError(f"{show_path(r / 'summary.json')}: training_seconds {show(secs)} "
                               "is not the sum of its metrics.csv's seconds "
                               f"({math.fsum(row['seconds'] for row in rows):.6g})")
        out.append(rows)
    return out


def _same_figure(saved: object, row: object) -> bool:
    """A summary's last-iteration figure is its metrics.csv row's (NaN there is null here)."""
    if isinstance(row, float) and math.isnan(row):
        return saved is None
    if type(saved) not in (int, float) or not isinstance(row, (int, float)):
        return False
    return math.isclose(saved, row, rel_tol=1e-9, abs_tol=1e-12)


def _figure_rows(path: Path) -> list[dict]:
    from neurovm.experiments.train_records import read_metrics

    if not path.exists():  # read_metrics reads no rows from a missing file
        raise NeurovmError(f"{show_path(path)}: no such file (Figure 14 draws every run)")
    rows = read_metrics(path)
    if not rows:
        raise NeurovmError(f"{show_path(path)}: no iterations (Figure 14 draws every run)")
    if [r["iteration"] for r in rows] != list(range(len(rows))):  # as train --resume wants
        raise NeurovmError(f"{show_path(path)}: iterations 0..{len(rows) - 1} expected once "
                           "each, in order: not a training run's metrics")
    missing = [k for k in FIGURE_COLUMNS if k not in rows[0]]
    if missing:
        raise NeurovmError(f"{show_path(path)}: not a training run's metrics (no "
                           f"{missing[0]} column)")
    for line, row in enumerate(rows, 2):  # (cmp34 X1: 1e308 crashed Figure 14's band)
        if (k := next((k for k in FIGURE_COLUMNS
                       if abs(row[k]) > limits.MAX_RESULT_MAGNITUDE), None)) is not None:
            raise NeurovmError(f"{show_path(path)}:{line}: {k} is {row[k]!r}, past "
                               f"{limits.MAX_RESULT_MAGNITUDE:g} in size: not a metrics file "
                               "a run wrote")
    return rows


def _read(path: Path) -> dict:
    refuse_special(path, "a training summary")
    try:  # a key given twice is refused, as in a problem file or a record (cmp34 X4)
        summary = loads_record(path.read_text(encoding="utf-8"))
        if not isinstance(summary, dict):
            raise NeurovmError(f"{path}: not a training summary (a JSON object expected, got "
                               f"{type(summary).__name__})")
        bad = _first_nonfinite(summary)
    except RecursionError:  # (fuzz17 A1: arrays nested 200,000 deep)
        raise NeurovmError(f"{path}: not a readable summary (nested too deeply)") from None
    except KeyGivenTwice:
        raise NeurovmError(f"{show_path(path)}: not a readable summary (a key given twice: "
                           "which one holds?)") from None
    except (OSError, ValueError) as e:
        raise NeurovmError(f"{path}: not a readable summary ({e})") from None
    if bad is not None:
        raise NeurovmError(one_line(f"{show_path(path)}: {bad} is not a finite number"))
    return summary


def _first_nonfinite(doc: object) -> str | None:
    """The first field of a JSON document (``a.b[2]``) that holds NaN, an infinity or an
    integer past a float's range, and its value; None when every number is finite."""
    stack: list[tuple[str, object]] = [("", doc)]
    while stack:  # depth first, in the document's order, without recursion
        name, x = stack.pop()
        if isinstance(x, dict):
            stack.extend((f"{name}.{k}" if name else str(k), v) for k, v in reversed(x.items()))
        elif isinstance(x, list):
            stack.extend((f"{name}[{i}]", v) for i, v in reversed(list(enumerate(x))))
        elif isinstance(x, (int, float)) and not isinstance(x, bool) and not _finite(x):
            return f"{name} = " + (json.dumps(x) if isinstance(x, float) else "a huge integer")
    return None


def _finite(x: float) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:  # an integer too large for a float
        return False


def targets_met(paired: dict) -> dict[str, bool | None]:
    """Which of :data:`TARGETS` a held-out check meets (None: the check lacks the figure;
    a noisy distance rising from 0 misses the halving, one staying at 0 leaves it undecided)."""

    def ok(name, test):
        d = paired.get(name, {}).get("difference", {})
        return None if d.get("ci_low") is None else bool(test(d))

    d = paired.get("symbolic_distance", {})  # (expl31 X7: 0 -> 1 was undecided, not missed)
    rel = math.inf if d.get("compiled") == 0 and (d.get("tuned") or 0) > 0 else \
        d.get("relative_change")
    return {
        "reward": ok("reward", lambda d: d["ci_low"] > 0),
        "distance_halved": None if rel is None else rel <= -0.5,
        "noiseless_distance": ok("symbolic_distance_noiseless", lambda d: d["ci_low"] <= 0),
        "noiseless_penalty": ok("movement_penalty_noiseless", lambda d: d["ci_low"] <= 0),
    }


def run_row(s: dict) -> dict:
    """One run of the table: seed, the held-out figures, the targets, the wall time."""
    paired = (h := s.get("heldout") or {}).get("paired", {})
    row = {"seed": s["seed"], "algo": s["algo"], "iterations": s["iterations"],
           "episodes": s["episodes"], "wall_seconds": s["wall_seconds"],
           "heldout_problems": h.get("problems"), "heldout_noisy": h.get("noisy_episodes"),
           **check_record(h)}  # (tune33 X6, X7)
    for name, st in paired.items():
        row[name] = {"compiled": st["compiled"], "tuned": st["tuned"],
                     "relative_change": st["relative_change"], **st["difference"]}
    met = targets_met(paired)
    row["targets"] = met
    # one missed target misses them all, else an undecided one leaves all undecided (expl31 X7)
    row["all_targets"] = None if not paired else min(met.values(), key=[False, None, True].index)
    return row


def tune_table(folders: list[Path | str], figures: dict | None = None) -> dict:
    """Per configuration (folder) its runs and how many meet each target; a folder given
    twice, two folders of one name, or a summary with a number not finite: NeurovmError.
    Every run's metrics.csv that is there is checked (fuzz15 F26); with ``figures`` (a dict
    to fill: Figure 14's name -> its runs' metrics rows) every run must have one."""
    labels = check_folders(folders)  # (fig32 X2: the label of "." was empty)
    if figures is not None and not isinstance(figures, dict):  # (fuzz24 C2: [] or "x")
        raise TypeError(f"figures must be a dict to fill (or None), got {figures!r:.40}")
    configs = []
    for f, label in zip(folders, labels, strict=True):
        summaries = run_summaries(f)
        try:  # a summary.json of another shape (an entry of the wrong type, one missing)
            runs = [run_row(s) for s in summaries]
            cfg = summaries[0]["config"]
            counts = {t: sum(bool(r["targets"].get(t)) for r in runs) for t in TARGETS}
            counts["all"] = sum(bool(r["all_targets"]) for r in runs)
            decided = {t: sum(r["targets"].get(t) is not None for r in runs) for t in TARGETS}
            decided["all"] = sum(r["all_targets"] is not None for r in runs)
            entry = {"folder": str(f), "label": label, "algo": cfg["algo"],
                     "config": cfg, "runs": runs, "targets_met": counts,
                     "targets_decided": decided}
            markdown_table({"configurations": [entry]})  # every cell it needs is there
        except (KeyError, TypeError, AttributeError, ValueError, IndexError) as e:
            why = (f"it lacks {show(e.args[0])}" if isinstance(e, KeyError) and e.args else
                   f"an entry of another type or shape: {one_line(str(e), 80)}")  # (fuzz19 C2)
            raise NeurovmError(f"{show_path(f)}: a summary.json there is not a training run's "
                               f"summary ({why})") from None
        configs.append(entry)
    for f in folders:  # the summaries first, then the metrics
        rows = run_metrics(f, required=figures is not None)
        if figures is not None:
            figures[figure_name(f)] = rows
    refuse_one_run_twice(labels, configs)  # (cmp34 X9; every file read and checked first)
    table_warnings(labels, configs)  # (tune33 X3, X6)
    return {"format": TABLE_FORMAT, "configurations": configs}


def _cell(text: str) -> str:
    """``text`` as one markdown table cell: a | escaped, line breaks as spaces (fuzz15 F25:
    a folder named so broke the table); a name's undecodable bytes as \\xff (fuzz21 A2)."""
    text = " ".join(text.replace("\\", "\\\\").replace("|", "\\|").splitlines()) or " "
    return escaped_bytes(text)


def _ci(r: dict, name: str, digits: int = 3) -> str:
    if not (x := r.get(name)):
        return "–"
    if x["ci_low"] is None:
        return f"{x['mean']:+.{digits}f}"
    return f"{x['mean']:+.{digits}f} [{x['ci_low']:+.{digits}f}, {x['ci_high']:+.{digits}f}]"


def _dist(r: dict) -> str:
    if not (x := r.get("symbolic_distance")):
        return "–"
    rel = "" if x["relative_change"] is None else f" ({x['relative_change']:+.0%})"
    return f"{x['compiled']:.3f} → {x['tuned']:.3f}{rel}"


def markdown_table(table: dict) -> str:
    """The table as markdown: one line per run, and per configuration the target counts."""
    head = ("| configuration | seed | held-out reward Δ [95 % CI] | noisy symbolic distance | "
            "noiseless distance Δ | movement penalty Δ (noisy) | movement penalty Δ "
            "(noiseless) | training episodes | wall time (min) |")
    if not isinstance(table, dict) or not isinstance(table.get("configurations"), list):
        raise TypeError("table must be what tune_table returns (a dict of 'configurations')")
    lines = [head, "| " + " | ".join(["---"] * 9) + " |"]
    for c in table["configurations"]:
        for r in c["runs"]:
            lines.append(f"| {_cell(c['label'])} ({c['algo']}) | {r['seed']} | {_ci(r, 'reward')} | "
                         f"{_dist(r)} | {_ci(r, 'symbolic_distance_noiseless')} | "
                         f"{_ci(r, 'movement_penalty')} | "
                         f"{_ci(r, 'movement_penalty_noiseless')} | {r['episodes']:,} | "
                         f"{r['wall_seconds'] / 60:.1f} |")
    lines += ["", ("| configuration | runs | reward CI > 0 | noisy distance −50 % | noiseless "
                   "distance no worse | noiseless penalty no worse | all |"),
              "| " + " | ".join(["---"] * 7) + " |"]
    for c in table["configurations"]:
        t, n = c["targets_met"], len(c["runs"])
        d = c.get("targets_decided", dict.fromkeys((*TARGETS, "all"), n))
        lines.append(f"| {_cell(c['label'])} ({c['algo']}) | {n} | " + " | ".join(
            f"{t[k]}/{n}" if d[k] == n else f"{t[k]}/{d[k]} ({n - d[k]} undecided)"
            for k in (*TARGETS, "all")) + " |")
    return "\n".join(lines) + "\n"
