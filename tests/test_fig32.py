"""Held-out campaign fig32: the figures as the product draws them (Figures 8-14)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from neurovm.experiments import train_records


def _row(i: int, reward: float, distance: float) -> dict:
    return {"iteration": i, "mean_reward": reward, "noiseless_reward": reward / 2,
            "mean_symbolic_distance": distance, "noiseless_symbolic_distance": distance / 2,
            "max_change_ik": 0.001 * (i + 1), "max_change_to": 0.002 * (i + 1)}


@pytest.fixture
def drawn(monkeypatch):
    """The Figures that train_records saves, by file name (and still written)."""
    figs = {}
    real = train_records.save_figure

    def keep(fig, path):
        figs[Path(path).name] = fig
        real(fig, path)

    monkeypatch.setattr(train_records, "save_figure", keep)
    return figs


def _data_lines(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines() if len(ln.get_xdata()) > 0
            and not ln.get_label().startswith("_")]


def test_x1_one_iteration_training_figures_show_their_points(tmp_path, drawn):
    # fig32 X1: a run of one iteration (train --iterations 1) drew Figures 10A/B as empty
    # axes: each line had one point and no marker
    train_records.plot_training([_row(0, -1.0, 0.25)], ("ik", "to"), tmp_path)
    for name in (train_records.FIGURE_10A, train_records.FIGURE_10B):
        lines = _data_lines(drawn[name])
        assert len(lines) == (4 if name == train_records.FIGURE_10A else 2)
        for ln in lines:
            assert len(ln.get_xdata()) == 1
            assert ln.get_marker() not in (None, "", "None", " ", "none"), (name, ln.get_label())
    a = drawn[train_records.FIGURE_10A]
    ys = sorted(float(ln.get_ydata()[0]) for ln in a.axes[0].get_lines())
    assert ys == [-1.0, -0.5]  # the reward and the noiseless reward, as the rows give them


def test_x1_one_iteration_figure_14_shows_runs_mean_and_interval(tmp_path, drawn):
    runs = [[_row(0, r, 0.1 * (k + 1))] for k, r in enumerate((-1.0, -0.8, -0.9))]
    train_records.plot_repeats(runs, tmp_path / "fig14.png")
    fig = drawn["fig14.png"]
    for ax in fig.axes:
        lines = _data_lines(ax.figure)
        assert lines and all(ln.get_marker() not in (None, "", "None", " ", "none")
                             for ln in lines)
    ax = fig.axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert "95 % CI" in labels
    # the interval is drawn with a height (a band of one x has none): its vertical extent
    lo, hi = ax.get_ylim()
    mean = sum((-1.0, -0.8, -0.9)) / 3
    assert lo < mean - 0.1 and hi > mean + 0.1  # the t interval (±0.25) is in view
    from matplotlib.collections import LineCollection

    bars = [seg for c in ax.collections if isinstance(c, LineCollection)
            for seg in c.get_segments()]
    assert any(abs(seg[1][1] - seg[0][1]) > 0.2 and seg[0][0] == seg[1][0] for seg in bars)
    means = [ln for ln in ax.get_lines() if ln.get_label() == "mean of 3 runs"]
    assert len(means) == 1 and means[0].get_ydata()[0] == pytest.approx(mean)


def test_x1_many_iterations_keep_plain_lines(tmp_path, drawn):
    rows = [_row(i, -1.0 + 0.1 * i, 0.3 - 0.05 * i) for i in range(4)]
    train_records.plot_training(rows, ("ik", "to"), tmp_path)
    for ln in _data_lines(drawn[train_records.FIGURE_10A]):
        assert list(ln.get_xdata()) == [0, 1, 2, 3]
        assert ln.get_marker() in (None, "", "None", " ", "none")


TUNING = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "tuning"


def test_x2_table_labels_a_dot_folder_by_its_name(monkeypatch):
    # fig32 X2: `tune-table .` labelled the configuration with nothing (its Figure 14 was
    # fig14_vpg.png), `tune-table runs/vpg/repeat-0/..` with ".."
    from neurovm.experiments.tune_table import markdown_table, tune_table

    monkeypatch.chdir(TUNING / "vpg")
    figures: dict = {}
    table = tune_table(["."], figures)
    assert [c["label"] for c in table["configurations"]] == ["vpg"]
    assert list(figures) == ["vpg"]
    assert "| vpg (vpg) | 0 |" in markdown_table(table)
    monkeypatch.chdir(TUNING / "vpg" / "repeat-0")
    assert [c["label"] for c in tune_table([".."])["configurations"]] == ["vpg"]


def test_x2_two_parent_folders_are_two_labels(monkeypatch):
    from neurovm.experiments.tune_table import tune_table

    monkeypatch.chdir(TUNING)
    table = tune_table(["vpg/repeat-0/..", "ppo-fanin/repeat-0/.."])  # was: both ".."
    assert [c["label"] for c in table["configurations"]] == ["vpg", "ppo-fanin"]
    assert [c["folder"] for c in table["configurations"]] == ["vpg/repeat-0/..",
                                                              "ppo-fanin/repeat-0/.."]


def test_x3_figure_14_names_runs_by_seed_as_the_table_does(tmp_path, monkeypatch, drawn):
    # fig32 X3: with repeat-1 missing (warned), Figure 14's legend called repeat-2 "run 1"
    # while the table lists it as seed 2
    import shutil
    import warnings

    from clihelp import invoke

    cfg = tmp_path / "vpg"
    for r in (0, 2):
        shutil.copytree(TUNING / "vpg" / f"repeat-{r}", cfg / f"repeat-{r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        code, out, err = invoke("tune-table", str(cfg), "--out", str(tmp_path / "t"), "--json")
    assert code == 0, err
    seeds = [r["seed"] for r in json.loads(out)["configurations"][0]["runs"]]
    assert seeds == [0, 2]
    ax = drawn["fig14_vpg.png"].axes[0]
    names = [ln.get_label() for ln in ax.get_lines()]
    assert names[:2] == ["seed 0", "seed 2"] and names[2] == "mean of 2 runs"


def test_x3_figure_14_labels_must_name_each_run(tmp_path):
    with pytest.raises(ValueError, match="name each of the 2 runs"):
        train_records.plot_repeats([[_row(0, -1.0, 0.2)]] * 2, tmp_path / "f.png", ["a"])


@pytest.mark.parametrize("iterations", [1, 2, 3])
def test_x4_training_figures_tick_whole_iterations(tmp_path, drawn, iterations):
    # fig32 X4: Figures 10A/B and 14 of a short run were ticked at iterations 0.5, 1.5, ...
    rows = [_row(i, -1.0 + 0.1 * i, 0.3 - 0.05 * i) for i in range(iterations)]
    train_records.plot_training(rows, ("ik", "to"), tmp_path)
    train_records.plot_repeats([rows, rows], tmp_path / "fig14.png")
    for name in (train_records.FIGURE_10A, train_records.FIGURE_10B, "fig14.png"):
        fig = drawn[name]
        fig.canvas.draw()
        for ax in fig.axes:
            lo, hi = ax.get_xlim()
            ticks = [t for t in ax.get_xticks() if lo <= t <= hi]
            assert ticks and all(float(t).is_integer() for t in ticks), (name, ticks)


def _trial(blocks: int, index: int, rvm: int, nvm: int) -> dict:
    return {"blocks": blocks, "index": index, "error": None, "rvm_ticks": rvm, "nvm_ticks": nvm,
            "rvm_seconds": 0.2, "nvm_seconds": 0.3}


def test_x5_figure_8a_says_what_its_colours_are(tmp_path, monkeypatch):
    # fig32 X5: Figure 8A coloured its points by block count with no colour bar (8C has one)
    from neurovm.experiments import plots

    figs = {}
    monkeypatch.setattr(plots, "save_figure", lambda fig, path, *note: figs.setdefault("a", fig))
    trials = [_trial(3, 0, 480, 480), _trial(5, 0, 700, 700), _trial(5, 1, 650, 651)]
    plots.fig8a(trials, tmp_path / "a.png")
    fig = figs["a"]
    assert len(fig.axes) == 2
    bar = fig.axes[1]
    assert bar.get_ylabel() == "blocks"
    assert [int(t) for t in bar.get_yticks()] == [3, 5]
    main = fig.axes[0]
    points = main.collections[0]
    assert [list(p) for p in points.get_offsets()] == [[480, 480], [700, 700], [650, 651]]
    assert list(points.get_array()) == [3, 5, 5]
    assert main.get_title() == "A: ticks, NVM vs RVM (2/3 equal)"


def test_x3_train_repeats_figure_14_names_runs_by_seed(tmp_path, monkeypatch, drawn):
    # fig32 X3: `train --repeats 2 --seed 7` drew "run 0", "run 1" beside a table of seeds 7, 8
    from neurovm.experiments import train as train_module

    seeds = []

    def fake_train(c, out, **kw):
        seeds.append(c.seed)
        return [_row(i, -1.0 + 0.01 * c.seed, 0.2) for i in range(2)]

    monkeypatch.setattr(train_module, "train", fake_train)
    monkeypatch.setattr(train_module, "tune_table", lambda folders: {"configurations": []})
    monkeypatch.setattr(train_module, "markdown_table", lambda table: "")
    cfg = train_module.TrainConfig(iterations=2, problems=1, episodes=3, blocks=(3,), bases=3,
                                   seed=7, workers=1)
    train_module.train_repeats(cfg, tmp_path / "r", repeats=2)
    assert seeds == [7, 8]
    ax = drawn["fig14_repeats.png"].axes[0]
    assert [ln.get_label() for ln in ax.get_lines()][:2] == ["seed 7", "seed 8"]


def test_x6_figure_9b_both_axes_start_at_zero(tmp_path, monkeypatch):
    # fig32 X6: Figure 9B's cumulative axis began below 0, so its 0 sat above the bars' 0
    from neurovm.experiments import plots

    figs = {}
    monkeypatch.setattr(plots, "save_figure", lambda fig, path, *note: figs.setdefault("b", fig))
    pens = [0.0002, 0.0002, 0.0003, 0.0117, 0.0401, 0.0193, 0.0004, 0.0001, 0.0005]
    trial = {"blocks": 3, "index": 0, "error": None, "nvm_penalties": pens,
             "nvm_movement_penalty": sum(pens), "nvm_symbolic_distance": 0}
    plots.fig9b([trial], tmp_path / "b.png")
    bars, total = figs["b"].axes
    assert bars.get_ylim()[0] == 0 and total.get_ylim()[0] == 0
    assert total.get_ylim()[1] >= sum(pens)
    assert [p.get_height() for p in bars.patches] == pens
    line = total.get_lines()[0]
    assert list(line.get_xdata()) == list(range(1, 10))
    assert line.get_ydata()[-1] == pytest.approx(sum(pens))
    assert bars.get_title() == "B: movement penalty, 3 blocks, trial 0 (symbolic distance 0)"



def _kept_figures(monkeypatch, module) -> dict:
    """File name -> Figure of every figure ``module`` saves (still saved as before)."""
    from neurovm.experiments import plots

    figs: dict = {}
    real = plots.save_figure

    def keep(fig, path, *note):
        figs[Path(path).name] = fig
        real(fig, path, *note)

    monkeypatch.setattr(module, "save_figure", keep)
    return figs


def test_x7_validation_figures_name_a_perturbed_world(tmp_path, monkeypatch):
    # fig32 X7: `validate --world hard`'s Figures 8-9 read exactly as the default world's
    from neurovm.experiments import plots

    figs = _kept_figures(monkeypatch, plots)
    trials = [{**_trial(3, 0, 480, 480), "rvm_network_seconds": 0.001,
               "nvm_network_seconds": 0.02, "rvm_symbolic_distance": 0,
               "nvm_symbolic_distance": 1, "nvm_penalties": [0.01, 0.02],
               "nvm_movement_penalty": 0.03}]
    plots.write_figures(trials, tmp_path / "hard", world="servo_bias=0.04,grip_bias=0.025")
    assert sorted(figs) == sorted(f"{n}.png" for n in plots.FIGURES)
    for name, fig in figs.items():
        assert fig.get_suptitle() == "world servo_bias=0.04,grip_bias=0.025", name
        assert (tmp_path / "hard" / name).stat().st_size > 1000
    figs.clear()
    plots.write_figures(trials, tmp_path / "default", world="default")
    assert all(fig.get_suptitle() == "" for fig in figs.values()) and len(figs) == 6


def test_x7_survey_figures_name_their_noise_and_world(tmp_path, monkeypatch):
    # fig32 X7: Figures 12C and 13 of a noisy survey in a perturbed world said neither
    # (its table.md's title does)
    from types import SimpleNamespace

    from neurovm.experiments import survey_figures

    figs = _kept_figures(monkeypatch, survey_figures)
    run = {"failures": [], "distance": 0, "phase_penalties": {"carry": 0.1, "lift": 0.05}}
    records = [{"index": 0, "compiled": run, "tuned": {**run, "phase_penalties": {"carry": 0.2}}}]
    cfg = SimpleNamespace(checkpoint="c.pt", gallery=0, noise=0.03, world="grip_bias=0.025")
    res = survey_figures.write_pictures(tmp_path, cfg, records)
    assert res["fixed_case"] is None
    for name in (survey_figures.FIG12C, survey_figures.FIG13):
        assert figs[name].get_suptitle() == "noise 0.03 rad, world grip_bias=0.025", name
    bars = figs[survey_figures.FIG12C].axes[0].patches
    assert [round(b.get_height(), 6) for b in bars] == [0.05, 0.1, 0.0, 0.2]  # lift, carry
    figs.clear()
    survey_figures.write_pictures(tmp_path, SimpleNamespace(**{**vars(cfg), "noise": 0.0,
                                                               "world": "default"}), records)
    assert [f.get_suptitle() for f in figs.values()] == ["", ""]
