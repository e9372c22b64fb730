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
