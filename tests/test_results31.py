"""results31: the README's measured numbers, recomputed from the committed result files it cites
(benchmarks/results/**), so that an edit of either cannot drift from the other."""

from __future__ import annotations

import json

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
