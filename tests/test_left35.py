"""Session 27's own fixes of defects earlier campaigns found and left (one section each)."""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest

from clihelp import ROOT, invoke, run_subprocess


# --------------------------------------------------------------------------- L1: "1 random neurons"
def test_a_one_neuron_layer_is_named_in_the_singular(tmp_path) -> None:
    """L1: a capacity refusal of a one-neuron random layer read "(1 random neurons, 2
    symbols)"; now "(1 random neuron, 2 symbols)", and plurals stay plural."""
    one = tmp_path / "one.nasm"
    one.write_text(".register a p q\n.codec a random 1\nmain:\n  put a p\n  halt\n")
    code, _, err = invoke("run", str(one))
    assert code == 2
    assert "layer 'a' (1 random neuron, 2 symbols) is too small" in err, err
    two = tmp_path / "two.nasm"
    two.write_text(".register a p q r s t u v w\n.codec a random 2\nmain:\n  put a p\n  halt\n")
    code, _, err = invoke("run", str(two))
    assert code == 2
    assert "layer 'a' (2 random neurons, 8 symbols) is too small" in err, err


def test_codec_described_counts_in_the_singular_and_plural() -> None:
    from neurovm.nvm.codec import Codec

    assert Codec(("x",), 1, kind="random", rng=np.random.default_rng(0)).described() == "1 random neuron, 1 symbol"
    assert Codec(("x", "y"), 16).described() == "16 hadamard neurons, 2 symbols"


# --------------------------------------------------------------------------- L2: one trial's s.e.
def _record(blocks: int, index: int, rvm_d: float, nvm_d: float) -> dict:
    rec = {"blocks": blocks, "index": index, "error": None, "ticks_equal": True,
           "traces_equal": True}
    for m, d in (("rvm", rvm_d), ("nvm", nvm_d)):
        rec.update({f"{m}_ticks": 500, f"{m}_seconds": 1.0, f"{m}_network_seconds": 0.01,
                    f"{m}_symbolic_distance": d, f"{m}_physics_steps": 1000,
                    f"{m}_movement_penalty": 0.1})
    return rec


def test_one_trial_of_a_block_count_shows_no_standard_error() -> None:
    """L2: `validate --trials 1` printed "3: NVM 0.25±0.00" and wrote a standard error of 0.0
    for a block count of one trial, where there is none; it says so now (null in the
    JSON), while a count of several trials keeps its s.e. (recomputed here)."""
    from neurovm.experiments.validate import human_summary, summarize

    recs = [_record(3, 0, 0.0, 0.25), _record(4, 0, 0.0, 0.5), _record(4, 1, 0.0, 0.0)]
    s = summarize(recs, blocks=[3, 4], trials=2, seed=0, workers=1, wall_seconds=1.0,
                  trials_run=3)
    g3, g4 = s["by_blocks"]["3"], s["by_blocks"]["4"]
    assert g3["completed"] == 1 and g3["nvm"]["symbolic_distance_se"] is None
    se = math.sqrt(((0.5 - 0.25) ** 2 + (0.0 - 0.25) ** 2) / 1 / 2)  # sample sd / sqrt(n)
    assert g4["nvm"]["symbolic_distance_se"] == pytest.approx(se)
    assert g4["rvm"]["symbolic_distance_se"] == 0.0  # two equal values: a real 0
    text = human_summary(json.loads(json.dumps(s)))
    assert "3 (1 trial, no s.e.): NVM 0.25 RVM 0.00" in text, text
    assert f"4: NVM 0.25±{se:.2f} RVM 0.00±0.00" in text, text
    assert "0.25±0.00" not in text


# --------------------------------------------------------------------------- L3: render's problem
def test_render_says_when_the_program_cannot_solve_what_it_draws(tmp_path) -> None:
    """L3: `render` drew 4 blocks on 3 bases without a word, where solve, validate and the
    rest refuse the problem (the program needs a ground spot per block); it draws it and
    warns in one line now. A solvable problem draws without a warning."""
    rng = random.Random(0)
    for blocks, bases, warned in ((4, 3, True), (3, 3, False)):
        names = [f"b{i}" for i in range(blocks)]
        rng.shuffle(names)
        start = [names[:2], names[2:], []]
        goal = [names[::-1][:2], names[::-1][2:], []]
        path = tmp_path / f"p{blocks}.json"
        path.write_text(json.dumps({"bases": bases, "start": start, "goal": goal}))
        out = tmp_path / f"p{blocks}.png"
        p = run_subprocess("render", str(path), "--out", str(out), "--width", "64",
                           "--height", "48")
        err = p.stderr
        assert p.returncode == 0, err
        assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("wrote ")]
        if warned:
            want = (f"neurovm: warning: {path}: the restacking program needs at most one"
                    " block per base: 4 blocks on 3 bases; drawn as given")
            assert lines == [want], err
        else:
            assert lines == [], err


# --------------------------------------------------------------------------- L4: scripts' --help
SCRIPTS = sorted(p.name for p in (ROOT / "benchmarks").glob("*.py"))


@pytest.mark.parametrize("name", SCRIPTS)
def test_every_benchmark_script_answers_help_without_running(name) -> None:
    """L4: eleven scripts under benchmarks/ that read their arguments by hand took --help
    for one ("LENGTH must be an integer, not '--help'", exit 2), and nvm_digest.py ran its
    whole digest; every script prints its help now (its docstring's first line in it), exit
    0, and runs nothing (no JSON figures on stdout)."""
    import ast
    import os
    import subprocess
    import sys

    path = ROOT / "benchmarks" / name
    first = ast.get_docstring(ast.parse(path.read_text())).splitlines()[0]
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    p = subprocess.run([sys.executable, str(path), "--help"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120, check=False)
    assert p.returncode == 0, p.stderr[-2000:]
    assert " ".join(first.split()[:6]) in " ".join(p.stdout.split()), p.stdout[:500]
    assert not any(ln.lstrip().startswith("{") for ln in p.stdout.splitlines()), p.stdout[:500]


def test_the_digest_script_refuses_an_argument_in_one_line() -> None:
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "nvm_digest.py"), "40"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
                       check=False)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.splitlines() == ["nvm_digest.py: error: takes no arguments, got '40'"]
