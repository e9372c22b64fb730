"""docs36: the README as a new user reads it, held to what the product does (a preset's
written-out form, which commands take --world, what evaluate --json reports)."""

from __future__ import annotations

import re

from clihelp import ROOT

README = (ROOT / "README.md").read_text(encoding="utf-8")
FLAT = " ".join(README.split())


def test_the_hard_preset_is_written_out_as_the_readme_shows_it():
    """X1: "Checkpoints, `config.json` and validation files record the setting written out
    (`servo_bias=0.03,...`, not `hard`)": `hard` is written `servo_bias=0.04,grip_bias=0.025`
    (its table says 0.04 and 0.025), so the example named a setting no preset writes."""
    from neurovm.sim.perturb import parse_world

    m = re.search(r"validation files record the setting written out \(`([^`]*)`, not `hard`\)",
                  FLAT)
    assert m, "the README says how a preset is recorded"
    assert m.group(1) == parse_world("hard").spec


def test_the_hard_world_section_names_every_command_that_takes_world():
    """X2: "A world as hard as the paper's" said `--world` is "on `validate`, `train`,
    `evaluate`"; `survey` takes it too (its --help sends the reader to that very section)."""
    import click

    from neurovm.cli import cli

    part = FLAT.split("## A world as hard as the paper's", 1)[1]
    m = re.search(r"`--world` \(on ([^)]*)\) adds", part)
    assert m, "the section says which commands take --world"
    named = set(re.findall(r"`([a-z-]+)`", m.group(1)))
    having = {name for name, cmd in cli.commands.items()
              if any(isinstance(p, click.Option) and "--world" in p.opts for p in cmd.params)}
    assert named == having


def test_evaluate_json_reports_machine_outcomes_as_the_readme_says():
    """X3: the evaluate row said `machine_outcomes` is "on how many of them a weight set's NVM
    did not halt" (a count, at the top); `evaluate --json` gives, under `compiled` and
    `tuned`, each problem's outcome (`halt`, `fault`, `limit`), and the text says the count."""
    import json

    from clihelp import invoke

    row = next(ln for ln in README.splitlines() if ln.startswith("| evaluate |"))
    assert "`compiled.machine_outcomes` and `tuned.machine_outcomes`, one per problem" in row
    ckpt = ROOT / "benchmarks" / "results" / "tuning" / "vpg-fanin" / "repeat-0" / "checkpoint.pt"
    code, out, err = invoke("evaluate", str(ckpt), "--problems", "2", "--blocks", "2",
                            "--workers", "1", "--json")
    assert code == 0, err[-1500:]
    res = json.loads(out)
    assert "machine_outcomes" not in res
    for name in ("compiled", "tuned"):
        outcomes = res[name]["machine_outcomes"]
        assert len(outcomes) == 2 and set(outcomes) <= {"halt", "fault", "limit"}, outcomes
