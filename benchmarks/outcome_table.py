"""The outcome table of pose_outcomes.py results (markdown, one row per setting and machine).

Usage: ``python benchmarks/outcome_table.py benchmarks/results/X.json [...]``

Columns: steps per episode for 3..7 blocks, mean eq. 10 distance and movement penalty, and
against the run's ``--before``: the mean paired difference with its 95% CI for both, the
problems ending in different towers, and the verdict "same or better" when neither CI lies
wholly above 0 (issue 11's rule).
"""

from __future__ import annotations

import json
import sys

from neurovm.experiments.bench_cli import UsageError, guard


def _ci(p: dict) -> str:
    lo, hi = p["ci95"]
    return f"{p['mean_difference']:+.4f} [{lo:+.4f}, {hi:+.4f}]"


def rows(report: dict) -> list[str]:
    out = []
    before = report["before"]
    for setting in [before, *report["after"]]:
        for m in ("rvm", "nvm"):
            if m not in report:
                continue
            s = report[m][setting]
            steps = " / ".join(f"{b['mean_steps']:.0f}" for b in s["by_blocks"].values())
            cells = [setting, m.upper(), steps, f"{s['mean_symbolic_distance']:.3f}",
                     f"{s['mean_movement_penalty']:.4f}"]
            if setting == before:
                cells += ["–", "–", "–", "(before)"]
            else:
                c = report[m][f"vs_before_{setting}"]
                d, p = c["paired_distance"], c["paired_penalty"]
                ok = d["ci95"][0] <= 0 and p["ci95"][0] <= 0
                cells += [_ci(d), _ci(p), str(c["different_towers"]),
                          "same or better" if ok else "**worse**"]
            out.append("| " + " | ".join(cells) + " |")
    return out


def main() -> None:
    if not sys.argv[1:]:
        raise UsageError("give one or more pose_outcomes.py result files")
    tables = []
    for path in sys.argv[1:]:
        with open(path) as f:
            try:
                tables.append(rows(json.load(f)))
            except (ValueError, KeyError, TypeError) as e:
                raise UsageError(f"{path}: not a pose_outcomes.py result ({e!r})") from None
    print("| setting | machine | steps/episode 3..7 blocks | distance | penalty "
          "| Δ distance [95% CI] | Δ penalty [95% CI] | different towers | verdict |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for table in tables:
        print("\n".join(table))


if __name__ == "__main__":
    guard(main, help_text=__doc__)
