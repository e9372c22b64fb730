"""cmp34: `neurovm compare`, `evaluate`, `tune-table` and `bench` with valid and bad inputs.

Each section is one family of defects found by a probe of generated inputs (training-run
folders edited field by field, checkpoints, problem files, flags at their edges); its tests
failed before the family's fix.
"""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from clihelp import assert_one_line_error, invoke, run_subprocess

RUN = ("--iterations", "1", "--problems", "1", "--episodes", "3", "--blocks", "3", "--bases",
       "3", "--heldout-noisy", "1", "--heldout-problems", "2", "--workers", "1")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A single run (`one`, seed 5) and a folder of two repeats (`rep`, seeds 0 and 1), the
    smallest there are."""
    root = tmp_path_factory.mktemp("cmp34")
    code, _, err = invoke("train", *RUN, "--seed", "5", "--out", str(root / "one"))
    assert code == 0, err
    code, _, err = invoke("train", *RUN, "--repeats", "2", "--out", str(root / "rep"))
    assert code == 0, err
    return {"one": root / "one", "rep": root / "rep"}


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def _edit_summary(run, fn):
    path = run / "summary.json"
    s = json.loads(path.read_text())
    fn(s)
    path.write_text(json.dumps(s))


def _recompute(s):
    from neurovm.experiments.heldout import paired_statistics

    h = s["heldout"]
    h["paired"] = paired_statistics(h["episodes"]["compiled"], h["episodes"]["tuned"])


def _edit_metrics(path, column, value):
    rows = list(csv.DictReader(path.open(newline="")))
    for row in rows:
        row[column] = value
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _table_error(*args, needles=()):
    return assert_one_line_error(*invoke("tune-table", *map(str, args))[::2], *needles)


# X1: finite numbers too large for the statistics crashed tune-table with a traceback: a
# held-out episode's penalty of 1e160 (or 1e200) overflowed the recomputed t interval
# (OverflowError), and a metrics.csv mean symbolic distance of 1.7e308 in Figure 14's runs
# overflowed the band over runs or matplotlib's ticks (ValueError: arange), after the
# table's folder was made. Now every such number is at most 1e9 in size, checked first.

@pytest.mark.parametrize("value", [1e160, 1e200, 1.5e9])
def test_x1_a_huge_held_out_number_is_one_line(runs, tmp_path, value):
    run = _copy(runs["one"], tmp_path / "huge")
    _edit_summary(run, lambda s: s["heldout"]["episodes"]["tuned"]["movement_penalty"][0]
                  .__setitem__(1, value))
    _table_error(run, needles=("heldout.episodes.tuned.movement_penalty[0][1]", "past 1e+09"))
    _table_error(run, "--out", tmp_path / "table", needles=("past 1e+09",))
    assert not (tmp_path / "table").exists()


@pytest.mark.parametrize("value", ["1.7e308", "1e200", "2e9"])
def test_x1_a_huge_figure_14_number_is_one_line(runs, tmp_path, value):
    rep = _copy(runs["rep"], tmp_path / "big")
    for r in (0, 1):
        _edit_metrics(rep / f"repeat-{r}" / "metrics.csv", "mean_symbolic_distance", value)
    line = _table_error(rep, "--out", tmp_path / "table",
                        needles=("repeat-0/metrics.csv:2: mean_symbolic_distance", "past 1e+09"))
    assert "a run wrote" in line
    assert not (tmp_path / "table").exists()
    _table_error(rep, needles=("past 1e+09",))  # the table alone reads them too


def test_x1_numbers_a_run_writes_are_tabled(runs, tmp_path):
    rep = _copy(runs["rep"], tmp_path / "rep")
    code, out, err = invoke("tune-table", str(rep), "--out", str(tmp_path / "table"), "--json")
    assert code == 0, err
    assert (tmp_path / "table" / "fig14_rep.png").exists()
    assert len(json.loads(out)["configurations"][0]["runs"]) == 2


# X2: tune-table recomputes a run's held-out statistics from the episodes its summary keeps,
# but a held-out check that was no mapping ([], "x" was a traceback-free row of dashes, {} the
# same) or that lacked its `episodes` was tabled unchecked: with the episodes deleted, an
# edited confidence interval (reward ci_low 0.5) was tabled and counted as a target met.

@pytest.mark.parametrize("heldout,needle", [
    ([], "heldout [] is not a held-out check"), ("x", "heldout 'x' is not a held-out check"),
    (5, "heldout 5 is not a held-out check"), ({}, "heldout.episodes is missing"),
    ({"paired": {}}, "heldout.episodes is missing")])
def test_x2_a_held_out_check_of_another_shape_is_refused(runs, tmp_path, heldout, needle):
    run = _copy(runs["one"], tmp_path / "odd")
    _edit_summary(run, lambda s: s.__setitem__("heldout", heldout))
    _table_error(run, needles=(needle,))


def test_x2_statistics_without_their_episodes_are_refused(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "edited")

    def edit(s):
        s["heldout"].pop("episodes")
        s["heldout"]["paired"]["reward"]["difference"]["ci_low"] = 0.5

    _edit_summary(run, edit)
    _table_error(run, "--json", needles=("heldout.episodes is missing",
                                         "cannot be recomputed"))
    # episodes of another type are refused as well
    _edit_summary(run, lambda s: s["heldout"].__setitem__("episodes", [1, 2]))
    _table_error(run, needles=("heldout.episodes is [1, 2]",))


def test_x2_a_run_without_a_check_is_still_tabled(tmp_path):
    out = tmp_path / "nocheck"
    code, _, err = invoke("train", *RUN[:10], "--heldout-problems", "0", "--workers", "1",
                          "--out", str(out))
    assert code == 0, err
    code, text, err = invoke("tune-table", str(out))
    assert code == 0, err
    assert "| nocheck (vpg) | 0 | – |" in text
    # but a check a run of no check cannot have made is refused
    _edit_summary(out, lambda s: s.__setitem__("heldout", {"episodes": {}}))
    _table_error(out, needles=("heldout is there, though the run's heldout_problems is 0",))


# X3: a held-out episode's numbers were taken as whatever numpy made of them: '0' and false
# read as 0, a symbolic distance of -3 or 0.5 and a movement penalty of -1 were tabled (their
# recomputed statistics agreeing), where metrics.csv refuses a negative distance or penalty.
# Now each is a number, a distance a whole count from 0 to the run's largest block count, a
# penalty not below 0.

@pytest.mark.parametrize("kind,value,needle", [
    ("symbolic_distance", "0", "= '0' is not a number"),
    ("symbolic_distance", False, "= False is not a number"),
    ("symbolic_distance", None, "= None is not a number"),
    ("symbolic_distance", -3.0, "= -3.0 is not a symbolic distance (a whole count of goal pairs, 0 to 3)"),
    ("symbolic_distance", 0.5, "= 0.5 is not a symbolic distance"),
    ("symbolic_distance", 4, "= 4 is not a symbolic distance"),
    ("movement_penalty", -1.0, "= -1.0 is not a movement penalty"),
    ("movement_penalty", [0.1], "= [0.1] is not a number"),
])
def test_x3_a_held_out_episode_no_check_gives_is_refused(runs, tmp_path, kind, value, needle):
    run = _copy(runs["one"], tmp_path / "ep")

    def edit(s):
        s["heldout"]["episodes"]["tuned"][kind][1][0] = value
        if type(value) in (int, float):
            _recompute(s)  # the statistics made to agree, as an edit would

    _edit_summary(run, edit)
    _table_error(run, needles=(f"heldout.episodes.tuned.{kind}[1][0]", needle))


def test_x3_distances_up_to_the_blocks_are_tabled(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "ep")

    def edit(s):
        s["heldout"]["episodes"]["tuned"]["symbolic_distance"][1][1] = 3  # an int, at the top
        s["heldout"]["episodes"]["tuned"]["movement_penalty"][1][1] = 0.0
        _recompute(s)

    _edit_summary(run, edit)
    code, out, err = invoke("tune-table", str(run), "--json")
    assert code == 0, err
    row = json.loads(out)["configurations"][0]["runs"][0]
    eps = json.loads((run / "summary.json").read_text())["heldout"]["episodes"]
    noisy = [row_[1] for row_ in eps["tuned"]["symbolic_distance"]]
    assert row["symbolic_distance"]["tuned"] == pytest.approx(sum(noisy) / len(noisy))


# X4: tune-table read a run's summary.json and config.json last-wins: a key given twice
# ({"seed": 5, ..., "seed": 0}, two "lr" in config.json) was tabled as the last one said,
# where a problem file and every record line refuse one (two readers could read one file
# two ways).

def test_x4_a_summary_key_given_twice_is_refused(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "twice")
    text = (run / "summary.json").read_text()
    (run / "summary.json").write_text(text.replace("{", '{"seed": 5, ', 1))
    _table_error(run, needles=("summary.json: not a readable summary (a key given twice",))
    inner = text.replace('"heldout": {', '"heldout": {"seconds": 1e9, ', 1)  # nested too
    (run / "summary.json").write_text(inner)
    _table_error(run, needles=("a key given twice",))
    # a repeat's summary is read by the same rule
    rep = _copy(runs["rep"], tmp_path / "rep")
    path = rep / "repeat-1" / "summary.json"
    path.write_text(path.read_text().replace("{", '{"format": "x", ', 1))
    _table_error(rep, needles=("repeat-1/summary.json", "a key given twice"))


def test_x4_a_config_key_given_twice_is_refused(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "cfg")
    text = (run / "config.json").read_text()
    (run / "config.json").write_text(text.replace("{", '{\n "lr": 0.5,', 1))
    _table_error(run, needles=("config.json gives a key twice",))


# X5: a summary's training figures were checked against its metrics.csv by one number, the
# last mean reward, and only when `last_iteration` was there: a summary without it, or with
# its other figures (mean distance, motions, ...) edited, and a `training_seconds` (the
# table's wall time, which a run sums from its metrics rows) set to any duration were
# tabled. Now the whole last row and the seconds must be its metrics.csv's.

@pytest.mark.parametrize("edit,needle", [
    (lambda s: s["last_iteration"].__setitem__("mean_symbolic_distance", 0.25),
     "the last iteration's mean symbolic distance differs"),
    (lambda s: s["last_iteration"].__setitem__("motions", 99.0),
     "the last iteration's motions differs"),
    (lambda s: s["last_iteration"].pop("motions"), "the last iteration's motions differs"),
    (lambda s: s["last_iteration"].__setitem__("grad_cosine_ik", 0.5),
     "the last iteration's grad cosine ik differs"),
])
def test_x5_a_last_iteration_not_its_metrics_row_is_refused(runs, tmp_path, edit, needle):
    run = _copy(runs["one"], tmp_path / "last")
    _edit_summary(run, edit)
    _table_error(run, needles=("metrics.csv and summary.json are of different runs", needle))


def test_x5_training_seconds_not_its_metrics_sum_are_refused(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "secs")

    def edit(s):  # wall time 10,000 min, its parts made to agree
        s["training_seconds"] = 600000.0
        s["wall_seconds"] = 600000.0 + s["heldout"]["seconds"]

    _edit_summary(run, edit)
    _table_error(run, needles=("training_seconds 600000.0 is not the sum of its metrics",))
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    s = json.loads((runs["one"] / "summary.json").read_text())
    assert s["training_seconds"] == pytest.approx(sum(float(r["seconds"]) for r in rows))


def test_x5_a_summary_without_its_last_iteration_is_refused(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "nolast")
    _edit_summary(run, lambda s: s.pop("last_iteration"))
    _table_error(run, needles=("summary.json: last_iteration is missing",))
    _edit_summary(run, lambda s: s.__setitem__("last_iteration", [0]))
    _table_error(run, needles=("last_iteration [0] is not the run's last",))
    (run / "metrics.csv").unlink()  # without metrics.csv too
    _table_error(run, needles=("last_iteration [0]",))


# X6: tune-table warns where two configurations' held-out checks met other episodes (other
# problems, noise or world), but a float64 run beside a float32 one was tabled as a paired
# comparison without a word, though the NVM's precision gives compiled W(0) other episodes
# (their joint commands part by about 1e-7 rad, which contacts amplify: the 2-problem check
# here gave a noisy penalty of 0.165465 against 0.165484), and X7's check of compiled
# episodes keys on the dtype, so it said nothing either.

def test_x6_runs_of_another_dtype_are_said_to_be_unpaired(runs, tmp_path):
    import warnings

    from neurovm.experiments.tune_table import RunFolderWarning, tune_table

    f64 = tmp_path / "f64"
    code, _, err = invoke("train", *RUN, "--seed", "5", "--dtype", "float64", "--out", str(f64))
    assert code == 0, err
    mine = json.loads((f64 / "summary.json").read_text())["heldout"]["episodes"]["compiled"]
    theirs = json.loads((runs["one"] / "summary.json").read_text())["heldout"]["episodes"]
    assert mine != theirs["compiled"]  # the oracle: other compiled episodes
    with pytest.warns(RunFolderWarning, match="one and f64 were checked on different held-out "
                      "episodes \\(dtype 'float32' and 'float64'\\)"):
        tune_table([runs["one"], f64])
    done = run_subprocess("tune-table", str(runs["one"]), str(f64))
    assert done.returncode == 0, done.stderr
    assert "(dtype 'float32' and 'float64'): their rows are not a paired" in done.stderr
    with warnings.catch_warnings():  # one dtype, one check: nothing to say
        warnings.simplefilter("error")
        tune_table([runs["one"], runs["rep"]])


# X7: a summary's durations were only checked to be >= 0: a held-out check of 1e300 s (with
# the wall time made to agree) was tabled as a wall time of 300 digits, where `train
# --resume` does not take a saved check past a year. Now the check is at most a year and
# the training and wall seconds at most 100 years.

@pytest.mark.parametrize("field,value,needle", [
    ("heldout", 1e300, "wall_seconds 1e+300 is not a duration (0 to 100 years)"),
    ("heldout", 4e7, "heldout.seconds 40000000.0 is not a duration (0 to a year)"),
    ("training", 1e300, "_seconds 1e+300 is not a duration (0 to 100 years)"),
])
def test_x7_durations_no_run_takes_are_refused(runs, tmp_path, field, value, needle):
    run = _copy(runs["one"], tmp_path / "dur")
    (run / "metrics.csv").unlink()  # (X5 would catch the training seconds there)

    def edit(s):
        if field == "heldout":
            s["heldout"]["seconds"] = value
        else:
            s["training_seconds"] = value
        s["wall_seconds"] = s["training_seconds"] + s["heldout"]["seconds"]

    _edit_summary(run, edit)
    _table_error(run, needles=(needle,))


def test_x7_a_long_run_is_tabled_in_minutes(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "long")
    (run / "metrics.csv").unlink()

    def edit(s):  # a 60-day run with a day's check
        s["heldout"]["seconds"] = 86400.0
        s["training_seconds"] = 60 * 86400.0
        s["wall_seconds"] = 61 * 86400.0

    _edit_summary(run, edit)
    code, out, err = invoke("tune-table", str(run))
    assert code == 0, err
    assert out.splitlines()[2].endswith(f"| 3 | {61 * 86400 / 60:.1f} |")


# X8: a run's `config` (in summary.json and config.json alike) was never checked as a
# training configuration: lr -0.0005, epsilon {}, dtype ['float32'], ppo_epochs -4, world
# true or a trainable list holding None were tabled, and a config whose `episodes` was no
# number made the summary check stop there, so held-out statistics edited at will passed.
# Now a config is held to the rules a checkpoint's is (its fields, then the run's own).

def _edit_config(run, key, value, also=None):
    def edit(s):
        s["config"][key] = value
        if also:
            also(s)

    _edit_summary(run, edit)
    cfg = json.loads((run / "config.json").read_text())
    cfg[key] = value
    (run / "config.json").write_text(json.dumps(cfg))


@pytest.mark.parametrize("key,value,needle", [
    ("lr", -0.0005, "config lr must be"), ("epsilon", {}, "config epsilon must be"),
    ("dtype", ["float32"], "config dtype must be one of"),
    ("ppo_epochs", -4, "config ppo_epochs must be"), ("world", True, "config world"),
    ("trainable", ["next", None], "config trainable"), ("episodes", {}, "config episodes"),
    ("workers", -1, "config workers"), ("zzz", 1, "config has unknown key 'zzz'"),
])
def test_x8_a_config_no_run_has_is_refused(runs, tmp_path, key, value, needle):
    run = _copy(runs["one"], tmp_path / "cfg")
    _edit_config(run, key, value)
    _table_error(run, needles=("summary.json: " + needle,))


def test_x8_an_odd_config_no_longer_hides_edited_statistics(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "hidden")
    _edit_config(run, "episodes", {}, also=lambda s: s["heldout"]["paired"]["reward"][
        "difference"].__setitem__("ci_low", 0.5))
    _table_error(run, needles=("config episodes",))
    # the same edit with the config a run writes: the statistics are recomputed
    run = _copy(runs["one"], tmp_path / "plain")
    _edit_summary(run, lambda s: s["heldout"]["paired"]["reward"]["difference"].__setitem__(
        "ci_low", 0.5))
    _table_error(run, needles=("heldout.paired.reward.difference.ci_low is not what",))


def test_x8_settings_older_runs_lack_are_their_defaults(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "older")
    _edit_config(run, "penalty_discount", None)  # as the paper's VPG seed 1 holds it
    code, _, err = invoke("tune-table", str(run))
    assert code == 0, err
    for key in ("world", "freeze_keys"):
        def drop(s, key=key):
            s["config"].pop(key)

        _edit_summary(run, drop)
        cfg = json.loads((run / "config.json").read_text())
        cfg.pop(key)
        (run / "config.json").write_text(json.dumps(cfg))
        code, _, err = invoke("tune-table", str(run))
        assert code == 0, err


# X9: a run copied into a folder of its own (the same settings and seed: a deterministic run
# gives it bit for bit) was tabled as a second configuration beside the first, its rows and
# targets counted twice, where one copied into a repeats folder is refused (a copy?).

def test_x9_one_run_in_two_folders_is_refused(runs, tmp_path):
    copy = _copy(runs["one"], tmp_path / "again")
    _table_error(runs["one"], copy,
                 needles=("one and again both hold a run of one configuration and seed 5",))
    # a repeat of a repeats folder copied out as a run of its own
    single = _copy(runs["rep"] / "repeat-1", tmp_path / "single")
    _table_error(runs["rep"], single, needles=("rep and single", "seed 1"))
    assert not (tmp_path / "t").exists()
    _table_error(single, runs["rep"], "--out", tmp_path / "t", needles=("single and rep",))
    assert not (tmp_path / "t").exists()


def test_x9_other_seeds_or_settings_are_other_runs(runs, tmp_path):
    code, _, err = invoke("tune-table", str(runs["one"]), str(runs["rep"]))  # seeds 5 / 0, 1
    assert code == 0, err
    other = tmp_path / "other"
    code, _, err = invoke("train", *RUN, "--seed", "5", "--lr", "0.001", "--out", str(other))
    assert code == 0, err
    code, out, err = invoke("tune-table", str(runs["one"]), str(other), "--json")
    assert code == 0, err
    assert [c["runs"][0]["seed"] for c in json.loads(out)["configurations"]] == [5, 5]
    # where it ran is no setting of the run: a copy with other workers is the same run
    moved = _copy(runs["one"], tmp_path / "moved")
    _edit_config(moved, "workers", 2)
    _table_error(runs["one"], moved, needles=("one run counted twice",))


# Not a family (it passed before): the table's statistics against a hand computation on the
# two-problem check, and the target counts of a repeats folder against its rows.

def test_the_table_statistics_are_a_hand_computation(runs):
    import math

    code, out, err = invoke("tune-table", str(runs["rep"]), "--json")
    assert code == 0, err
    conf = json.loads(out)["configurations"][0]
    for r, row in enumerate(conf["runs"]):
        s = json.loads((runs["rep"] / f"repeat-{r}" / "summary.json").read_text())
        eps = s["heldout"]["episodes"]

        def reward(w, p, eps=eps):  # the noisy episodes' mean reward of problem p
            d, m = eps[w]["symbolic_distance"][p][1:], eps[w]["movement_penalty"][p][1:]
            return -sum(a + b for a, b in zip(d, m)) / len(d)

        diffs = [reward("tuned", p) - reward("compiled", p) for p in range(2)]
        mean = sum(diffs) / 2
        se = abs(diffs[0] - diffs[1]) / math.sqrt(2) / math.sqrt(2)  # sd / sqrt(n), n = 2
        assert row["reward"]["mean"] == pytest.approx(mean, abs=1e-12)
        assert row["reward"]["ci_low"] == pytest.approx(mean - 12.706 * se, abs=1e-9)
        assert row["reward"]["ci_high"] == pytest.approx(mean + 12.706 * se, abs=1e-9)
        assert row["targets"]["reward"] == (mean - 12.706 * se > 0)
    met = conf["targets_met"]
    for t in ("reward", "distance_halved", "noiseless_distance", "noiseless_penalty"):
        assert met[t] == sum(bool(row["targets"][t]) for row in conf["runs"])
    assert met["all"] == sum(all(row["targets"].values()) for row in conf["runs"])


# X10: a held-out check was checked field by field only for the fields it had: one without
# its `seconds`, `iteration`, `seed`, `bases`, `blocks`, `problems` or `noisy_episodes` was
# tabled, the checks those fields carry (the run's last iteration, the check's seed, the
# run's bases) passed over. Now every field a run writes must be there (but
# machine_did_not_halt, which runs before tune33 X6 lack).

@pytest.mark.parametrize("key", ["seconds", "iteration", "seed", "bases", "blocks",
                                 "problems", "noisy_episodes", "paired"])
def test_x10_a_held_out_check_lacking_a_field_is_refused(runs, tmp_path, key):
    run = _copy(runs["one"], tmp_path / "lack")
    _edit_summary(run, lambda s: s["heldout"].pop(key))
    _table_error(run, needles=(f"heldout lacks '{key}'",))


def test_x10_a_check_of_an_older_run_without_its_halt_counts_is_tabled(runs, tmp_path):
    run = _copy(runs["one"], tmp_path / "older")
    _edit_summary(run, lambda s: s["heldout"].pop("machine_did_not_halt"))
    code, out, err = invoke("tune-table", str(run), "--json")
    assert code == 0, err
    assert json.loads(out)["configurations"][0]["runs"][0]["machine_did_not_halt"] == {}


# X11: `evaluate --json` named its `world` only where it was not the default, and the text
# named none: a checkpoint trained in the hard world, evaluated with `--world default`, read
# exactly as one evaluated in its own world. Now the JSON holds `trained_world` (the
# checkpoint's) beside `world` (what the episodes ran in; absent, as before, for the
# default), and the text names a world that is not the default or not the checkpoint's.

def test_x11_evaluate_says_which_world_it_ran(tmp_path):
    hard = tmp_path / "hard"
    code, _, err = invoke("train", *RUN, "--world", "hard", "--out", str(hard))
    assert code == 0, err
    ckpt = str(hard / "checkpoint.pt")
    spec = "servo_bias=0.04,grip_bias=0.025"
    for flags, ran in (((), spec), (("--world", "default"), "default")):
        code, out, err = invoke("evaluate", ckpt, "--problems", "1", "--workers", "1",
                                "--json", *flags)
        assert code == 0, err
        res = json.loads(out)
        assert (res.get("world", "default"), res["trained_world"]) == (ran, spec)
    code, _, err = invoke("evaluate", ckpt, "--problems", "1", "--workers", "1",
                          "--world", "default")
    assert code == 0, err
    assert f"  world: default (the checkpoint's is {spec})" in err
    code, _, err = invoke("evaluate", ckpt, "--problems", "1", "--workers", "1")
    assert code == 0, err
    assert f"  world: {spec} (the checkpoint's)" in err


def test_x11_a_default_world_checkpoint_says_nothing_more(runs):
    code, out, err = invoke("evaluate", str(runs["one"] / "checkpoint.pt"), "--problems", "1",
                            "--workers", "1", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert "world" not in res and res["trained_world"] == "default"  # (absent: the default)
    code, _, err = invoke("evaluate", str(runs["one"] / "checkpoint.pt"), "--problems", "1",
                          "--workers", "1")
    assert code == 0 and "world:" not in err, err
