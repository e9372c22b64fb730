"""What a training run writes besides its checkpoint, every file atomically (house rule 5):

- ``DIR/metrics.csv``: a header and one row per iteration (rewritten whole each time);
- ``DIR/config.json``: the run's :class:`~neurovm.experiments.train_config.TrainConfig`;
- ``DIR/tensorboard/``: the same metrics as TensorBoard scalars;
- ``DIR/figures/``: Figure 10A (reward and symbolic distance per iteration) and Figure 10B
  (max-norm weight change per connection), and for repeated runs Figure 14.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

from neurovm.atomic import refuse_special, write_text
from neurovm.errors import NeurovmError, show_path
from neurovm.experiments.plots import save_figure

METRICS = "metrics.csv"
CONFIG = "config.json"
FIGURE_10A = "fig10a_reward_distance.png"
FIGURE_10B = "fig10b_weight_change.png"
FIGURE_14 = "fig14_repeats.png"
#: What a run writes in figures/, checked before it starts (fuzz26 A15: a folder there was
#: found after the run's iterations, the checkpoint and metrics written, the summary not)
RUN_FIGURES = (f"figures/{FIGURE_10A}", f"figures/{FIGURE_10B}")


#: per connection and iteration (experiments/tuning.py): the split-half gradient cosine (the
#: gradient's signal-to-noise), the gradient's norm, and the size of the update
DIAGNOSTICS = ("grad_cosine", "grad_norm", "update_max", "update_rms")
PPO_COLUMNS = ("ppo_clip_fraction", "ppo_approx_kl", "ppo_dropped")


def metric_columns(trainable: tuple[str, ...], algo: str = "vpg") -> list[str]:
    """The metrics.csv header. ``backward_seconds`` is the whole update (PPO: its re-runs)."""
    return (["iteration", "mean_reward", "mean_symbolic_distance", "noiseless_symbolic_distance",
             "noiseless_reward", "mean_movement_penalty", "motions"]
            + [f"max_change_{c}" for c in trainable]
            + [f"{d}_{c}" for d in DIAGNOSTICS for c in trainable]
            + (list(PPO_COLUMNS) if algo == "ppo" else [])
            + ["seconds", "nvm_seconds", "physics_seconds", "backward_seconds"])


def read_metrics(path: Path, columns: list[str] | None = None) -> list[dict]:
    """The rows of a run's ``metrics.csv`` (none when it is not there); a folder in its
    place, an unreadable file, one that is not a metrics table or (given ``columns``, the
    header this version writes) one whose header lacks any of them, or a cell that is NaN or
    infinite (only a split-half cosine may be NaN: nothing to compare): a one-line
    NeurovmError."""
    if not path.exists():
        return []
    refuse_special(path, "a metrics file")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            rows = [{k: (int(v) if k == "iteration" else float(v)) for k, v in row.items()}
                    for row in reader]
            header = reader.fieldnames
    except IsADirectoryError:
        raise NeurovmError(f"{show_path(path)}: is a folder, not a metrics file") from None
    except OSError as e:
        raise NeurovmError(f"{show_path(path)}: cannot read: {e.strerror or e}") from None
    except (ValueError, TypeError, csv.Error):  # not UTF-8, a cell not a number, a short row
        raise NeurovmError(f"{show_path(path)}: not a neurovm metrics file") from None
    if rows and "iteration" not in (header or ()):
        raise NeurovmError(f"{show_path(path)}: not a neurovm metrics file")
    if header and (twice := next((c for i, c in enumerate(header) if c in header[:i]), None)):
        raise NeurovmError(f"{show_path(path)}: column {twice} given twice: not a metrics file "
                           "a run wrote")
    _check_header(path, header, columns)
    for line, row in enumerate(rows, 2):
        for k, v in row.items():
            if k != "iteration" and not math.isfinite(v) and not (
                    k.startswith("grad_cosine_") and math.isnan(v)):
                raise NeurovmError(f"{show_path(path)}:{line}: {k} is {v!r}, not a finite "
                                   "number: not a metrics file a run wrote")
            if (why := _out_of_range(k, v)) is not None:
                raise NeurovmError(f"{show_path(path)}:{line}: {k} is {v!r}, {why}: not a "
                                   "metrics file a run wrote")
    return rows


_SLACK = 1e-9  # float rounding of figures that are exactly 0 at their bound


def _out_of_range(column: str, v: float) -> str | None:
    """Why ``v`` cannot be a value of ``column`` as a run writes it (None: it can)."""
    if column == "iteration":
        return None if v >= 0 else "not an iteration"
    if column.endswith("_reward"):  # -(distance + penalty)
        return None if v <= _SLACK else "above 0 (a reward is minus a distance and a penalty)"
    if column.startswith("grad_cosine_"):
        return None if math.isnan(v) or abs(v) <= 1 + _SLACK else "not a cosine"
    if column == "ppo_clip_fraction":
        return None if -_SLACK <= v <= 1 + _SLACK else "not a fraction"
    return None if v >= -_SLACK else "below 0"


def _check_header(path: Path, header: Sequence[str] | None, columns: list[str] | None) -> None:
    """``header`` (None: an empty file) holds every one of ``columns`` (None: any header)."""
    if header is None or columns is None:
        return
    if missing := [c for c in columns if c not in header]:
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise NeurovmError(f"{show_path(path)}: no column {', '.join(missing[:3])}{more}: not "
                           f"a metrics file of this version's run; choose another --out")


def write_metrics(path: Path, rows: list[dict], columns: list[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: repr(r[k]) if isinstance(r[k], float) else r[k] for k in columns})
    write_text(path, buf.getvalue())


def write_config(path: Path, config: dict) -> None:
    write_text(path, json.dumps(config, indent=1) + "\n")


class Scalars:
    """TensorBoard scalars ``train/<column>`` of every metrics row. The writer opens at the
    first scalar (resume31 R1: a resume that failed first had started an event file, and every
    resume of a finished run left an empty one). A resumed run's writer drops what the killed
    run logged from its last kept row on and logs that row and ``replay`` (the held-out checks
    saved from there on) again (resume31 R2: a kill after the checkpoint lost them)."""

    def __init__(self, folder: Path, columns: list[str], rows: list[dict],
                 replay: Sequence[dict] = ()) -> None:
        self.folder, self.columns, self.replay = folder, columns, list(replay)
        self.last = rows[-1] if rows else None
        self.writer = None

    def _open(self):
        if self.writer is None:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(str(self.folder), purge_step=(
                None if self.last is None else self.last["iteration"]))
            for k in self.columns[1:] if self.last else ():
                self.writer.add_scalar(f"train/{k}", self.last[k], self.last["iteration"])
            for check in self.replay:
                self._heldout(check)
        return self.writer

    def add(self, row: dict) -> None:
        w = self._open()
        for k in self.columns[1:]:
            w.add_scalar(f"train/{k}", row[k], row["iteration"])
        w.flush()

    def add_heldout(self, check: dict) -> None:
        """``heldout/<figure>_difference`` (tuned - compiled) of a held-out check."""
        self._open()
        self._heldout(check)
        self.writer.flush()

    def _heldout(self, check: dict) -> None:
        for name, st in check["paired"].items():
            self.writer.add_scalar(f"heldout/{name}_difference", st["difference"]["mean"],
                                   check["iteration"])

    def add_saved_heldout(self, path: Path, wanted) -> bool:
        """A periodic check saved before a resume, added again (its step's scalars were
        purged: train31 X2, they were lost); False where it is missing, damaged or not the
        check ``wanted(check)`` accepts (the caller runs it again)."""
        try:
            check = json.loads(path.read_text(encoding="utf-8"))
            ok = isinstance(check, dict) and wanted(check) and all(
                isinstance(s["difference"]["mean"], float) for s in check["paired"].values())
        except (OSError, ValueError, TypeError, KeyError, AttributeError, RecursionError):
            check, ok = None, False
        if self.writer is None:  # logged once, at the writer's opening, with ``replay``
            step = path.stem.rpartition("-")[2]  # (not twice: resume31 R2 replays it too)
            self.replay = [c for c in self.replay if str(c["iteration"]) != step]
            self.replay += [check] if ok else []
        elif ok:
            self.add_heldout(check)
        return ok

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def saved_checks(folder: Path, rows: list[dict], iteration: int) -> list[dict]:
    """The periodic checks saved for the iterations from the last kept row's to ``iteration``,
    which a resumed run's TensorBoard writer logs again (one it cannot read is left out)."""
    checks = []
    for i in range(rows[-1]["iteration"], iteration + 1) if rows else ():
        path = folder / f"iteration-{i}.json"
        try:
            check = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None
            if check and check["iteration"] == i and all(
                    type(st["difference"]["mean"]) in (int, float)
                    for st in check["paired"].values()):
                checks.append(check)
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
            pass
    return checks


def _dot(points: int) -> dict:
    """A line's style arguments: a marker where it has one point (a line of one point
    draws nothing), none else."""
    return {"marker": "o"} if points == 1 else {}


def _whole_iterations(axes, iterations: list[int]) -> None:
    """Ticks at whole iterations only (fig32 X4: a run of 1-5 iterations was ticked at
    iteration 0.5, 1.5, ..., -0.04, iterations no run has); one iteration: its own tick."""
    from matplotlib.ticker import FixedLocator, MaxNLocator

    for a in axes:
        a.xaxis.set_major_locator(FixedLocator(iterations) if len(set(iterations)) == 1
                                  else MaxNLocator(integer=True))


def plot_training(rows: list[dict], trainable: tuple[str, ...], figdir: Path) -> list[Path]:
    """Figure 10A (reward, symbolic distance per iteration) and Figure 10B (max-norm change)."""
    figdir.mkdir(parents=True, exist_ok=True)
    it = [r["iteration"] for r in rows]
    dot = _dot(len(it))  # (fig32 X1: one iteration's lines had one point each: no mark)
    fig = Figure(figsize=(10, 3.8))
    ax = fig.subplots(1, 2)
    ax[0].plot(it, [r["mean_reward"] for r in rows], label="noisy episodes", **dot)
    ax[0].plot(it, [r["noiseless_reward"] for r in rows], label="noiseless", alpha=0.7, **dot)
    ax[0].set(xlabel="training iteration", ylabel="average reward", title="reward")
    ax[1].plot(it, [r["mean_symbolic_distance"] for r in rows], label="noisy episodes", **dot)
    ax[1].plot(it, [r["noiseless_symbolic_distance"] for r in rows], label="noiseless",
               alpha=0.7, **dot)
    ax[1].set(xlabel="training iteration", ylabel="average symbolic distance",
              title="symbolic distance")
    for a in ax:
        a.legend()
    _whole_iterations(ax, it)
    fig.tight_layout()
    a_path = figdir / FIGURE_10A
    save_figure(fig, a_path)
    fig = Figure(figsize=(6, 3.8))
    ax1 = fig.add_subplot()
    for c in trainable:
        ax1.plot(it, [r[f"max_change_{c}"] for r in rows], label=c, **dot)
    ax1.set(xlabel="training iteration", ylabel=r"$\|W_C^{(i)} - W_C^{(0)}\|_\infty$",
            title="max-norm weight change")
    ax1.legend(ncol=2, fontsize=8)
    _whole_iterations([ax1], it)
    fig.tight_layout()
    b_path = figdir / FIGURE_10B
    save_figure(fig, b_path)
    return [a_path, b_path]


def plot_repeats(runs: list[list[dict]], path: Path, labels: list[str] | None = None) -> Path:
    """Figure 14: reward and symbolic distance per iteration over independent runs: their
    mean and 95 % confidence band (t interval over runs), each run a thin line, named by
    ``labels`` (one per run; default ``run 0``, ``run 1``, ...)."""
    if labels is None:
        labels = [f"run {r}" for r in range(len(runs))]
    if len(labels) != len(runs):
        raise ValueError(f"labels must name each of the {len(runs)} runs, got {len(labels)}")
    from neurovm.experiments.stats import mean_ci

    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(10, 3.8))
    ax = fig.subplots(1, 2)
    for a, key, label in ((ax[0], "mean_reward", "average reward"),
                          (ax[1], "mean_symbolic_distance", "average symbolic distance")):
        for rows, name in zip(runs, labels, strict=True):
            a.plot([x["iteration"] for x in rows], [x[key] for x in rows], lw=0.7, alpha=0.4,
                   label=name, **_dot(len(rows)))
        n = min((len(rows) for rows in runs), default=0)
        if n and len(runs) > 1:
            stats = [mean_ci([rows[i][key] for rows in runs]) for i in range(n)]
            it = [runs[0][i]["iteration"] for i in range(n)]
            means = [s["mean"] for s in stats]
            a.plot(it, means, color="k", lw=2, label=f"mean of {len(runs)} runs", **_dot(n))
            low, high = [s["ci_low"] for s in stats], [s["ci_high"] for s in stats]
            if n == 1:  # a band over one iteration has no width: its interval as a bar
                a.errorbar(it, means, yerr=[[means[0] - low[0]], [high[0] - means[0]]],
                           fmt="none", capsize=4, color="k", alpha=0.5, label="95 % CI")
            else:
                a.fill_between(it, low, high, color="k", alpha=0.15, label="95 % CI")
        a.set(xlabel="training iteration", ylabel=label)
    ax[0].legend(fontsize=8)
    _whole_iterations(ax, [x["iteration"] for rows in runs for x in rows])
    fig.tight_layout()
    save_figure(fig, path)
    return path
