"""Validation figures from trial records (matplotlib's Agg backend): Figure 8 (A: ticks NVM
vs RVM, B: ticks by block count, C: runtime NVM vs RVM, D: runtime histograms) and Figure 9
(A: symbolic distance by block count, B: movement penalty of a representative episode).

Each figure is drawn on its own :class:`matplotlib.figure.Figure` (no pyplot state) and
written atomically (:func:`save_figure`, through :mod:`neurovm.atomic`).
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from neurovm.atomic import atomic_path
from neurovm.experiments.stats import mean, standard_error

FIGURES = ("fig8a_ticks", "fig8b_ticks_by_blocks", "fig8c_runtime", "fig8d_runtime_hist",
           "fig9a_symbolic_distance", "fig9b_movement_penalty")
COLOURS = {"rvm": "tab:blue", "nvm": "tab:orange"}


def save_figure(fig: Figure, path: Path, note: str | None = None) -> None:
    """Write ``fig`` as a PNG atomically (a temporary file beside ``path``, then renamed);
    ``note`` (e.g. ``world hard``) goes above it."""
    if note:  # (fig32 X7: a perturbed world's figures read as the default world's)
        import textwrap

        fig.suptitle(textwrap.fill(note, 70), y=1.02, fontsize=8)
    FigureCanvasAgg(fig)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")


def _ok(records: list[dict]) -> list[dict]:
    return [r for r in records if not r.get("error")]


def _empty(ax, text: str = "no completed trials") -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)


def representative_trial(records: list[dict]) -> dict | None:
    """The trial whose total NVM movement penalty is the median of the nonzero ones."""
    cands = [r for r in _ok(records) if r.get("nvm_penalties") and (r["nvm_movement_penalty"] or 0) > 0]
    if not cands:
        return None
    cands.sort(key=lambda r: (r["nvm_movement_penalty"], r["blocks"], r["index"]))
    return cands[len(cands) // 2]


def fig8a(records, path, note=None):
    """Figure 8A: ticks of the NVM against the RVM, one point per trial."""
    ok = _ok(records)
    fig = Figure(figsize=(4.5, 4.2))
    ax = fig.add_subplot()
    if ok:
        x = [r["rvm_ticks"] for r in ok]
        y = [r["nvm_ticks"] for r in ok]
        lo, hi = min(x + y), max(x + y)
        ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, zorder=0, label="NVM = RVM")
        sc = ax.scatter(x, y, s=8, alpha=0.5, c=[r["blocks"] for r in ok], cmap="viridis")
        # the colours' key, as in Figure 8C (fig32 X5: coloured by block count, unsaid)
        fig.colorbar(sc, ax=ax, label="blocks", ticks=sorted({r["blocks"] for r in ok}))
        eq = sum(a == b for a, b in zip(x, y))
        ax.set_title(f"A: ticks, NVM vs RVM ({eq}/{len(ok)} equal)")
        ax.legend(loc="upper left", fontsize=8)
    else:
        _empty(ax)
    ax.set_xlabel("RVM ticks")
    ax.set_ylabel("NVM ticks")
    save_figure(fig, path, note)


def fig8b(records, path, note=None):
    """Figure 8B: NVM ticks by block count."""
    ok = _ok(records)
    fig = Figure(figsize=(4.5, 4.2))
    ax = fig.add_subplot()
    blocks = sorted({r["blocks"] for r in ok})
    if blocks:
        data = [[r["nvm_ticks"] for r in ok if r["blocks"] == b] for b in blocks]
        ax.boxplot(data, positions=blocks, widths=0.5)
        ax.set_xticks(blocks)
        ax.set_xticklabels([str(b) for b in blocks])
    else:
        _empty(ax)
    ax.set_xlabel("blocks")
    ax.set_ylabel("ticks")
    ax.set_title("B: ticks by block count")
    save_figure(fig, path, note)


def fig8c(records, path, note=None):
    """Figure 8C: episode runtime with physics, NVM against RVM."""
    ok = _ok(records)
    fig = Figure(figsize=(4.5, 4.2))
    ax = fig.add_subplot()
    if ok:
        x = [r["rvm_seconds"] for r in ok]
        y = [r["nvm_seconds"] for r in ok]
        lo, hi = min(x + y), max(x + y)
        ax.plot([lo, hi], [lo, hi], color="0.6", lw=1, zorder=0, label="equal time")
        sc = ax.scatter(x, y, s=8, alpha=0.5, c=[r["blocks"] for r in ok], cmap="viridis")
        fig.colorbar(sc, ax=ax, label="blocks", ticks=sorted({r["blocks"] for r in ok}))
        ax.legend(loc="upper left", fontsize=8)
    else:
        _empty(ax)
    ax.set_xlabel("RVM episode time (s)")
    ax.set_ylabel("NVM episode time (s)")
    ax.set_title("C: runtime with physics, NVM vs RVM")
    save_figure(fig, path, note)


def fig8d(records, path, note=None):
    """Figure 8D: runtime histograms, with physics and of the machine alone."""
    ok = _ok(records)
    fig = Figure(figsize=(9, 3.8))
    axes = fig.subplots(1, 2)
    for ax, key, title in ((axes[0], "seconds", "whole episode (with physics)"),
                           (axes[1], "network_seconds", "machine alone (no physics)")):
        if ok:
            import numpy as np

            scale = 1 if key == "seconds" else 1000
            vals = {m: [max(r[f"{m}_{key}"] * scale, 1e-6) for r in ok] for m in ("rvm", "nvm")}
            every = vals["rvm"] + vals["nvm"]
            lo, hi = min(every), max(every)
            if key == "seconds":
                bins = np.linspace(lo, hi if hi > lo else lo + 1e-6, 41)
            else:  # the RVM is orders of magnitude faster than the NVM: log bins, log axis
                bins = np.geomspace(lo, hi if hi > lo else lo * 1.01, 41)
                ax.set_xscale("log")
            for m in ("rvm", "nvm"):
                ax.hist(vals[m], bins=bins, alpha=0.6, color=COLOURS[m], label=m.upper())
            ax.legend(fontsize=8)
        else:
            _empty(ax)
        ax.set_xlabel("runtime (s)" if key == "seconds" else "runtime (ms)")
        ax.set_ylabel("trials")
        ax.set_title(f"D: runtime, {title}", fontsize=10)
    save_figure(fig, path, note)


def fig9a(records, path, note=None):
    """Figure 9A: mean symbolic distance (± s.e.) by block count, NVM and RVM."""
    ok = _ok(records)
    fig = Figure(figsize=(4.8, 4.2))
    ax = fig.add_subplot()
    blocks = sorted({r["blocks"] for r in ok})
    if blocks:
        for k, m in enumerate(("nvm", "rvm")):
            means, ses = [], []
            for b in blocks:
                d = [r[f"{m}_symbolic_distance"] for r in ok if r["blocks"] == b]
                means.append(mean(d))
                ses.append(standard_error(d))
            xs = [b + (k - 0.5) * 0.15 for b in blocks]
            ax.errorbar(xs, means, yerr=ses, fmt="o-", capsize=3, color=COLOURS[m],
                        label=m.upper())
        ax.set_xticks(blocks)
        ax.set_ylim(bottom=0, top=max(0.1, ax.get_ylim()[1]))
        ax.legend(fontsize=8)
    else:
        _empty(ax)
    ax.set_xlabel("blocks")
    ax.set_ylabel("symbolic distance (mean ± s.e.)")
    ax.set_title("A: symbolic distance by block count")
    save_figure(fig, path, note)


def fig9b(records, path, note=None):
    """Figure 9B: movement penalty per motion (eq. 12) of a representative episode."""
    rep = representative_trial(records)
    fig = Figure(figsize=(6.5, 4.0))
    ax = fig.add_subplot()
    if rep is None:
        _empty(ax, "no trial with a nonzero movement penalty")
    else:
        pens = rep["nvm_penalties"]
        xs = list(range(1, len(pens) + 1))
        cum = []
        total = 0.0
        for p in pens:
            total += p
            cum.append(total)
        ax.bar(xs, pens, color="tab:red", alpha=0.7, label="per motion (eq. 12)")
        ax.set_xlabel("joint command (motion) of the NVM episode")
        ax.set_ylabel("movement penalty per motion")
        ax2 = ax.twinx()
        ax2.plot(xs, cum, color="k", lw=1.5, label="cumulative")
        ax2.set_ylabel("cumulative movement penalty")
        ax2.set_ylim(bottom=0)  # both axes from 0 (fig32 X6: the total's 0 sat above the bars')
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(top=max(pens) * 1.25 if max(pens) > 0 else 1.0)
        ax.legend(h1 + h2, l1 + l2, loc="lower right", fontsize=8)
        ax.set_title(f"B: movement penalty, {rep['blocks']} blocks, trial {rep['index']} "
                     f"(symbolic distance {rep['nvm_symbolic_distance']})", fontsize=10)
    save_figure(fig, path, note)


def write_figures(records: list[dict], folder: Path, world: str | None = None) -> list[Path]:
    """The six validation figures as PNGs in ``folder``; returns their paths. ``world``:
    the spec of a perturbed world the trials ran in, noted above each figure."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in zip(FIGURES, (fig8a, fig8b, fig8c, fig8d, fig9a, fig9b)):
        p = folder / f"{name}.png"
        fn(records, p, None if world in (None, "default") else f"world {world}")
        paths.append(p)
    return paths
