"""results31: the README's measured numbers, recomputed from the committed result files it cites
(benchmarks/results/**), so that an edit of either cannot drift from the other."""

from __future__ import annotations

import csv
import json
import re

from clihelp import ROOT

README = (ROOT / "README.md").read_text(encoding="utf-8")
RESULTS = ROOT / "benchmarks" / "results"
TUNING = RESULTS / "tuning"


def load(name: str) -> dict:
    return json.loads((RESULTS / name).read_text(encoding="utf-8"))


def flat(text: str) -> str:
    """README text with its minus signs and en dashes as ASCII hyphens, line breaks as spaces."""
    return " ".join(text.replace("\u2212", "-").replace("\u2013", "-").split())


def test_paper_pose_speedup_is_the_ratio_of_the_cited_files_episode_times():
    # R1: "episodes 1.46-1.56x faster" had no source; the file's per-block-count ratios of mean
    # episode seconds (exact / paper, RVM and NVM) span 1.41-1.56, 1.46x (RVM) and 1.45x (NVM) over all problems
    report = load("pose_outcomes_exact_vs_paper.json")
    ratios, totals = [], []
    for machine in ("rvm", "nvm"):
        before = report[machine]["exact"]["by_blocks"]
        after = report[machine]["paper"]["by_blocks"]
        ratios += [before[b]["mean_seconds"] / after[b]["mean_seconds"] for b in before]
        totals.append(sum(before[b]["mean_seconds"] for b in before)
                      / sum(after[b]["mean_seconds"] for b in after))
    lo, hi = min(ratios), max(ratios)
    assert (round(lo, 2), round(hi, 2)) == (1.41, 1.56)
    text = flat(README)
    assert f"episodes {lo:.2f}-{hi:.2f}x faster".replace("x", "\u00d7") in text
    assert f"({totals[0]:.2f}\u00d7 RVM, {totals[1]:.2f}\u00d7 NVM over all 500)" in text


def _intervals(value, found: list) -> None:
    """Every (mean, low, high) a result file stores, in any of its three shapes."""
    if isinstance(value, dict):
        if {"mean", "ci_low", "ci_high"} <= value.keys():
            found.append((value["mean"], value["ci_low"], value["ci_high"]))
        if {"mean_difference", "ci95"} <= value.keys():
            found.append((value["mean_difference"], *value["ci95"]))
        for key, ci in value.items():
            if key.endswith("_ci") and isinstance(value.get(key[:-3]), float):
                found.append((value[key[:-3]], *ci))
        for item in value.values():
            _intervals(item, found)
    elif isinstance(value, list):
        if (len(value) == 3 and all(isinstance(x, (int, float)) for x in value)
                and value[1] <= value[0] <= value[2]):
            found.append(tuple(value))
        for item in value:
            _intervals(item, found)


def test_every_interval_the_readme_quotes_is_one_a_result_file_stores():
    # R2: -0.211 [-0.288, -0.135] (file: -0.1345 -> -0.134), the penalty split's
    # [-0.006, +0.001] (-0.0055) and [-0.060, -0.023] (-0.0595) were off by one in the last digit
    stored: list = []
    for path in sorted(RESULTS.rglob("*.json")):
        _intervals(json.loads(path.read_text(encoding="utf-8")), stored)
    # the hard world's tuning run (runs/hard-tune) is the one quoted run without a committed file
    text = README.split("### Tuning in the hard world")[0] + README.split("## The assembly")[1]
    text += (ROOT / "benchmarks" / "README.md").read_text(encoding="utf-8")
    quoted = re.findall(r"([+-]\d\.\d{3}) \[([+-]\d\.\d{3}), ([+-]\d\.\d{3})\]", flat(text))
    assert len(quoted) > 200

    def rounds_to(q, s) -> bool:  # 3 decimals of a value a file may hold to only 4
        return all(abs(float(a) - b) <= 0.0005 + 1e-9 for a, b in zip(q, s))

    missing = [" ".join(q) for q in quoted if not any(rounds_to(q, s) for s in stored)]
    assert missing == []


def _summary(configuration: str, seed: int) -> dict:
    path = TUNING / configuration / f"repeat-{seed}" / "summary.json"
    return json.loads(path.read_text(encoding="utf-8"))["heldout"]["paired"]


def test_the_noiseless_penalty_ranges_of_the_tuning_runs_are_their_summaries():
    # R2: the paper's VPG raised it 74-193 % (seed 2: +74.4 %), not 75-193 %
    text = flat(README)
    for configuration, seeds, quoted in [("vpg", range(5), "noiseless movement penalty {}-{} %"),
                                         ("vpg-fanin", range(5), "(+{} % to +{} %; the target"),
                                         ("ppo-fanin", range(5), "(+{} % to +{} %). So four"),
                                         ("vpg-fanin-128", range(5), "noiseless penalty +{} % to +{} %")]:
        change = [100 * _summary(configuration, s)["movement_penalty_noiseless"]["relative_change"]
                  for s in seeds]
        assert quoted.format(round(min(change)), round(max(change))) in text, configuration


def test_the_ppo_clip_and_kl_figures_are_the_runs_metrics():
    # R2: the clip fraction peaked at 41.4 % (not 42 %), the mean KL is 0.017-0.018 by seed
    means, peaks, kls = [], [], []
    for seed in range(5):
        with open(TUNING / "ppo-fanin" / f"repeat-{seed}" / "metrics.csv", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        clip = [float(r["ppo_clip_fraction"]) for r in rows]
        means.append(sum(clip) / len(clip))
        peaks.append(max(clip))
        kls.append(sum(float(r["ppo_approx_kl"]) for r in rows) / len(rows))
    text = flat(README)
    assert f"{100 * min(means):.0f}-{100 * max(means):.0f} % of the motions' ratios" in text
    assert f"at most {100 * max(peaks):.0f} %; approximate KL {min(kls):.3f}-{max(kls):.3f};" in text


def test_the_speed_table_is_the_cited_bench_file():
    # R3: the physics row said 12,550 steps/s with PyBullet's defaults; the file has 12,654
    runs = load("bench_nvm_before_after_2026-12-17.json")["runs"]
    after = [r for r in runs if r["code"].startswith("after")]
    before = [r for r in runs if r["code"].startswith("before")]

    def span(rows, key, step):
        values = [round(r[key] / step) * step for r in rows]
        return f"{min(values):,}-{max(values):,}"

    physics = next(r for r in after if "physics_steps_per_s" in r)
    row = (f"| NVM, one instance (ticks/s) | {span(after, 'nvm_ticks_per_s_b1', 100)} "
           f"({span(after, 'nvm_ticks_per_s_b1_autograd', 100)} with autograd) | 1,270 (880) |")
    text = flat(README)
    assert row in text
    assert f"together (instance-ticks/s) | {span(after, 'nvm_ticks_per_s_b16', 100)} |" in text
    assert f"together (instance-ticks/s) | {span(after, 'nvm_ticks_per_s_b256', 1000)} |" in text
    assert f"| RVM (ticks/s) | {span(after, 'rvm_ticks_per_s', 1000)} |" in text
    steps = round(physics["physics_steps_per_s"], -3)
    default = round(physics["physics_steps_per_s_default"], -1)
    assert f"arm moving (steps/s) | {steps:,} ({default:,} with PyBullet defaults) |" in text
    assert f"| one 5-block NVM episode in PyBullet (s) | {physics['episode_seconds_5_blocks']:.2f} |" in text
    assert (f"gave {span(before, 'nvm_ticks_per_s_b1', 100)} and "
            f"{span(before, 'nvm_ticks_per_s_b256', 1000)}.") in text


def _pose_outcomes():
    import importlib.util

    spec = importlib.util.spec_from_file_location("pose_outcomes",
                                                  ROOT / "benchmarks" / "pose_outcomes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_signed_rank_p_of_a_few_differences_is_exact():
    # R4: two equal nonzero differences among 500 gave p 0.35 (normal approximation); under H0
    # each of the 4 sign patterns is equally likely and 2 of them are as extreme: p = 0.5
    import numpy as np

    p = _pose_outcomes().wilcoxon_p
    assert p(np.array([0.0] * 498 + [1.0, 1.0])) == 0.5
    assert p(np.array([1.0])) == 1.0
    # 8 distinct ranks, negatives at ranks 2 and 8: W- = 10; 40 of 256 patterns as extreme each side
    assert abs(p(np.array([1.0, -2, 3, 4, 5, 6, 7, -8])) - 80 / 256) < 1e-12
    assert p(np.array([1.0, 1, 2, -2, 3])) == 12 / 32  # mid-ranked ties


def test_the_settle_paragraph_quotes_the_exact_p_not_the_normal_approximation():
    report = load("settle_outcomes_500.json")
    distance = report["nvm"]["vs_before_exact"]["paired_distance"]
    assert (distance["worse"], distance["better"]) == (2, 0)
    import numpy as np

    before = report["nvm"]["per_problem"]["exact+settle_steps=0"]["distance"]
    after = report["nvm"]["per_problem"]["exact"]["distance"]
    exact = _pose_outcomes().wilcoxon_p(np.asarray(after, float) - np.asarray(before, float))
    text = flat(README)
    assert f"2 worse, none better: exact p {exact:.1f};" in text
    assert f"Wilcoxon p {distance['wilcoxon_p']:.2f})" not in text


def test_the_tuned_ik_share_of_the_noisy_distance_gain_is_the_files():
    # R2: the run's noisy distance fell by 0.0417 (-0.042), not -0.041
    whole = _summary("vpg-fanin", 0)["symbolic_distance"]["difference"]["mean"]
    variants = load("tuned_attribution_vpg_fanin_0_noisy.json")["variants"]
    only_ik = (variants["only ik"]["noisy symbolic_distance"]
               - variants["compiled"]["noisy symbolic_distance"])
    assert f"whole noisy-distance gain ({only_ik:+.3f} of {whole:+.3f})" in flat(README)
    bench = flat((ROOT / "benchmarks" / "README.md").read_text(encoding="utf-8"))
    assert f"| all tuned (the run's check) | +0.107 [+0.091, +0.122] | 0.167 | {whole:+.3f} |" in bench
    assert f"| 1 | +0.107 [+0.091, +0.122] | 0.167 | {whole:+.3f} |" in bench


def test_the_attribution_shares_are_the_ratios_of_the_files_effects():
    # R2: the squeeze alone keeps 0.0393 / 0.0659 = 60 % of the reward gain (not 59 %); m2 + m6
    # at their compiled angles remove 1 - 0.0207 / 0.056 = 63 % of it (not 60 %)
    grip = load("grip_projection_vpg_fanin_0.json")["variants"]
    share = (grip["tc squeeze only"]["against W(0)"]["noisy_reward"][0]
             / grip["all tuned"]["against W(0)"]["noisy_reward"][0])
    joints = load("ik_joint_attribution_vpg_fanin_0_k8.json")["variants"]
    removed = 1 - joints["tc* m2+m6 compiled"]["noisy_reward"][0] / joints["all tuned"]["noisy_reward"][0]
    cost = 1 - (joints["tc* m2+m6 compiled"]["noiseless_penalty"][0]
                / joints["all tuned"]["noiseless_penalty"][0])
    text = flat(README)
    assert f"({100 * share:.0f} % of the reward gain)" in text
    assert round(cost, 2) == 0.66  # "two thirds of the cost"
    assert f"two thirds of the cost and {100 * removed:.0f} % of the reward gain:" in text


def test_the_per_iteration_estimate_is_the_quoted_division():
    # R2: 34.6 s / 1.31 is 26.4 s, not 26.5
    seconds = load("train_iteration_seconds.json")["back_to_back_2_workers"]
    ratio = seconds[0]["seconds"] / seconds[1]["seconds"]
    text = flat(README)
    assert f"the estimate for the defaults at {ratio:.2f}× is ≈ {34.6 / round(ratio, 2):.1f} s" in text


def test_a_speed_row_the_cited_file_lacks_says_so():
    # R5: the traced-run row sits under "measured ... bench_nvm_before_after_2026-12-17.json",
    # whose runs have no nvm_traced_run_ms (it was measured a day later, and not committed)
    runs = load("bench_nvm_before_after_2026-12-17.json")["runs"]
    assert not any("nvm_traced_run_ms" in r for r in runs)
    assert not any("nvm_traced_run_ms" in json.dumps(load(p.name))
                   for p in RESULTS.glob("bench*.json"))
    row = next(line for line in README.splitlines() if "`nvm_traced_run_ms`" in line)
    assert "not in the file above, no file was committed" in row


def test_the_256_instance_gain_per_round_is_the_files():
    # R2: the three interleaved rounds gained +28 %, +18 % and +23 % (README said +17 to +29 %)
    rounds = load("bench_nvm_before_after_2026-12-18.json")["rounds"]
    gains = [100 * (r["after"]["b256"] / r["before"]["b256"] - 1) for r in rounds]
    before = [r["before"]["b256"] for r in rounds]
    after = [r["after"]["b256"] for r in rounds]
    text = flat(README)
    assert (f"{round(min(before), -2):,}-{round(max(before), -2):,} -> "
            f"{round(min(after), -2):,}-{round(max(after), -2):,}").replace("->", "\u2192") in text
    assert f"(+{min(gains):.0f} to +{max(gains):.0f} % per round)" in text


def test_the_full_run_time_quoted_beside_figure_10a_is_the_vpg_runs():
    # R2: "takes 38-47 min on the idle machine" matched no run; the paper's VPG runs took
    # 33.5-41.4 min (summary.json wall_seconds), with other jobs beside most of them
    minutes = [json.loads((TUNING / "vpg" / f"repeat-{s}" / "summary.json").read_text())
               ["wall_seconds"] / 60 for s in range(5)]
    assert f"(which took {min(minutes):.1f}-{max(minutes):.1f} min a run here," in flat(README)


def test_the_landing_share_of_the_penalty_is_the_settle_files():
    # R2: "0.014 ..., about a fifth of a typical episode's penalty": 0.014 is 6 % of 0.224; the
    # fifth is the file's mean landing charge, 0.049 (22 % of the penalty on the same problems)
    rvm = load("settle_outcomes_500.json")["rvm"]["per_problem"]
    before, after = rvm["exact+settle_steps=0"]["penalty"], rvm["exact"]["penalty"]
    landing = sum(b - a for b, a in zip(before, after)) / len(before)
    share = landing / (sum(before) / len(before))
    assert round(share, 1) == 0.2
    assert (f"and {landing:.3f} on the average problem below, about a fifth of a typical "
            "episode's penalty.") in flat(README)


def _mean_column(configuration: str, seed: int, column: str) -> float:
    path = TUNING / configuration / f"repeat-{seed}" / "metrics.csv"
    with open(path, encoding="utf-8") as f:
        values = [float(r[column]) for r in csv.DictReader(f)]
    return sum(values) / len(values)


def test_the_ppo_epochs_cost_is_the_runs_backward_time():
    # R2: "about 2.6 s per iteration": PPO's backward time exceeds fan-in VPG's by 2.5-3.4 s a
    # seed, 3.0 s on average (so 3 min a run)
    extra = [_mean_column("ppo-fanin", s, "backward_seconds")
             - _mean_column("vpg-fanin", s, "backward_seconds") for s in range(5)]
    mean = sum(extra) / len(extra)
    assert round(64 * mean / 60) == 3
    assert (f"epochs add about {mean:.1f} s per iteration (backward time, {min(extra):.1f}-"
            f"{max(extra):.1f} s by seed") in flat(README)


def test_the_one_instance_best_of_15_names_which_is_before():
    # R2: "(best of 15: 25,100 against 24,400)" read as a gain; the file has before 25,097,
    # after 24,371
    best = load("bench_nvm_before_after_2026-12-18.json")["b1_best_of_15_interleaved"]
    assert best["after"] < best["before"]
    assert (f"(best of 15: {round(best['after'], -2):,} after against "
            f"{round(best['before'], -2):,} before)") in flat(README)


def test_the_wider_opening_cost_is_compared_with_the_right_baseline():
    # R2: "-12 % at a sixteenth of the squeeze's noiseless cost": +0.015 is a third of the
    # squeeze's +0.042; a sixteenth is of W(0)'s whole noiseless penalty, 0.244
    wider = load("open_scan_64x7.json")["steps"]["o+2"]
    squeeze = load("squeeze_scan_64x7.json")
    cost = wider["against W(0)"]["noiseless_penalty"][0]
    squeezed = squeeze["steps"]["-0.8"]["against W(0)"]["noiseless_penalty"][0]
    base = squeeze["W(0)"]["noiseless_penalty"]
    assert round(squeezed / cost) == 3 and round(base / cost) == 16
    assert (f"({100 * wider['noisy_distance_change']:.0f} % for {cost:+.3f} of noiseless penalty, "
            f"a third of the squeeze's {squeezed:+.3f} and a sixteenth of W(0)'s {base:.3f})"
            ) in flat(README)
