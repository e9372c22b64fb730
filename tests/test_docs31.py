"""docs31: the README as a new user reads it -- its claims about the commands, checked against
the commands themselves (every flag it names, every option a command has, what a copy-paste
example prints)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import click
import pytest

from clihelp import ROOT, assert_one_line_error, invoke

README = (ROOT / "README.md").read_text(encoding="utf-8")
ONE_RUN = ROOT / "benchmarks" / "results" / "tuning" / "vpg-fanin-lr0.0025"


def commands() -> dict[str, click.Command]:
    from neurovm.cli import cli

    return dict(cli.commands)


def option_names(cmd: click.Command) -> set[str]:
    return {o for p in cmd.params if isinstance(p, click.Option) for o in p.opts + p.secondary_opts
            if o.startswith("--")}


def test_every_command_takes_seed_as_the_readme_says():
    """D1: README "Every command takes `--help` and `--seed`"; tune-table had no --seed (its
    `--seed 0` was "No such option")."""
    assert "Every command takes `--help` and `--seed`" in README
    lacking = sorted(name for name, cmd in commands().items() if "--seed" not in option_names(cmd))
    assert lacking == []


def test_tune_table_accepts_a_seed_and_refuses_a_negative_one():
    code, out, err = invoke("tune-table", str(ONE_RUN), "--seed", "3")
    assert code == 0, err
    plain = invoke("tune-table", str(ONE_RUN))
    assert out == plain[1] and "vpg-fanin-lr0.0025 (vpg)" in out  # deterministic
    code, _, err = invoke("tune-table", str(ONE_RUN), "--seed", "-1")
    assert_one_line_error(code, err, "--seed")


def test_the_commands_without_json_are_the_ones_the_readme_names():
    """D2: README "those that report figures take `--json`": `train` reports figures (its
    held-out check) and has no --json; the README now names the commands without it."""
    m = re.search(r"every one but (.*?) takes `--json`", README, re.DOTALL)
    assert m, "the README's Commands section names the commands without --json"
    named = set(re.findall(r"`([a-z-]+)`", re.sub(r"\(.*?\)", "", m.group(1), flags=re.DOTALL)))
    lacking = {name for name, cmd in commands().items() if "--json" not in option_names(cmd)}
    assert lacking == named == {"train", "render"}


def test_the_readme_gym_env_line_makes_the_env_in_a_fresh_interpreter():
    """D3: README "The Gym env (`gymnasium.make("neurovm/PoppyBlocks-v0")`" failed as written
    (gymnasium's NamespaceNotFound: the id is registered by importing neurovm.sim)."""
    m = re.search(r"The Gym env \((.*?)\) pays eq\. 14", README, re.DOTALL)
    assert m
    code = [c for c in re.findall(r"`([^`]+)`", m.group(1)) if "import" in c or "make(" in c]
    assert any("gymnasium.make(" in c for c in code)
    script = "\n".join(["import gymnasium", *code[:-1], f"env = {code[-1]}",
                        "env.reset(seed=0)", "env.close()", "print('made')"])
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=120, check=False)
    assert p.returncode == 0 and "made" in p.stdout, p.stderr[-1500:]


def test_the_readme_says_what_a_named_pipe_input_does(tmp_path):
    """D4: README said "a named pipe given as an input file blocks until something writes to
    it, as `cat` would", against its own limits table and the code: an idle FIFO is read as
    an empty file, at once."""
    flat = " ".join(README.split())
    assert "blocks until something writes to it" not in flat
    assert "an idle one is an empty file" in flat
    fifo = tmp_path / "idle.nasm"
    os.mkfifo(fifo)
    p = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", str(fifo), "--machine", "rvm"],
                       capture_output=True, text=True, timeout=60, check=False)
    assert p.returncode == 0 and "halt after 1 tick" in p.stderr, p.stderr[-800:]


def figure_rows() -> list[tuple[str, str]]:
    """(figures, command cell) of the README's "Reproducing the paper's figures" table."""
    part = README.split("## Reproducing the paper's figures", 1)[1].split("\n## ", 1)[0]
    rows = [ln.split(" | ", 1) for ln in part.splitlines() if ln.startswith("| ")]
    return [(f[2:], c) for f, c in rows[2:]]


def test_each_figure_row_names_a_command_that_can_draw_it():
    """D5: the row "3C / 11 (the failure case, before and after training)" gave `neurovm solve
    ... --record before.gif`, which runs the compiled weights only (solve takes no checkpoint:
    no "after"), and fail.json does not fail in our world (distance 0). Figure 11 comes from
    `survey --checkpoint` (fig11_fixed_case.gif); Figure 14 of `train --repeats` is
    figures/fig14_repeats.png."""
    from neurovm.experiments.train_records import FIGURE_14

    rows = figure_rows()
    assert rows
    solve = option_names(commands()["solve"])
    assert "--checkpoint" not in solve
    for figs, cell in rows:
        names = re.findall(r"\d+[A-D]?", figs.split("(")[0])
        if "11" in names or "after training" in figs:
            assert "--checkpoint" in cell, (figs, cell)
        if "14" in names and "--repeats" in cell:
            assert f"figures/{FIGURE_14}" in cell, cell


def readme_units() -> list[str]:
    """The README cut into paragraphs; a table's rows each one unit, with the paragraph before
    the table (what names its command) in front."""
    units, before = [], ""
    for block in re.split(r"\n\s*\n", README):
        rows = [ln for ln in block.splitlines() if ln.startswith("|")]
        if rows and len(rows) == len(block.strip().splitlines()):
            units += [before + "\n" + r for r in rows]
        else:
            units.append(block)
            before = block
    return units


def named(word: str, text: str) -> bool:
    return re.search(rf"(?<![\w-]){re.escape(word)}(?![\w-])", text) is not None


def test_every_option_of_every_command_is_in_the_readme_beside_its_command():
    """D6: bench --quick and --physics/--no-physics, explain --top, demo --bases, the --device
    and --dtype of solve/compare/trace (and train's --dtype), solve's --gui were in no README
    paragraph (or table row) that names their command (--help, --seed, --json: said of every
    command at once)."""
    units = readme_units()
    missing = []
    for name, cmd in sorted(commands().items()):
        for opt in sorted(option_names(cmd) - {"--help", "--seed", "--json"}):
            if not any(named(opt, u) and named(name, u) for u in units):
                missing.append(f"{name} {opt}")
    assert missing == []


def test_demo_record_help_names_the_formats_the_readme_and_the_check_accept():
    """D7: demo --help said "Record the episode (.gif)", where the README ("`--record FILE`
    (`solve`, `demo`) ... `.gif` or `.mp4`") and the check it runs accept .mp4 too."""
    from neurovm.sim.render import VIDEO_SUFFIXES

    for name in ("demo", "solve"):
        code, out, _ = invoke(name, "--help")
        assert code == 0
        flat = " ".join(out.split())
        assert all(s in flat for s in VIDEO_SUFFIXES), (name, flat)
    code, _, err = invoke("demo", "--record", "x.avi")
    assert_one_line_error(code, err, "--record")


def test_the_readme_ray_example_prints_where_the_trials_ran_as_validate_says_it():
    """D8: the README's `validate ... --backend ray --address ...` example printed "2 workers";
    on Ray without --workers validate says "Ray, one job per cluster CPU" (since e8a6ae5)."""
    from neurovm.experiments.validate import _where

    m = re.search(r"\$ (neurovm validate [^\n]*--backend ray[^\n]*)\n(\d+ trials \(([^)]*)\))",
                  README)
    assert m, "the README shows a validate run on Ray with its output"
    command, parts = m.group(1), m.group(3).split(", ")
    assert "--workers" not in command
    where = _where({"workers": None, "backend": "ray"})
    assert where in m.group(3), (where, m.group(2))
    assert parts[2].startswith("seed ") and ", ".join(parts[3:5]) == where


def test_the_readme_assembly_example_assembles_and_runs_equal(tmp_path):
    """D9: the README's ```nasm example named registers no line declares (`.connection heap
    ptr val`: "unknown register 'ptr'"), a `.program` on a label and registers that do not
    exist (`swap`, `a`, `b`) and ended in `...`: copied, it did not assemble."""
    m = re.search(r"```nasm\n(.*?)```", README, re.DOTALL)
    assert m
    prog = tmp_path / "example.nasm"
    prog.write_text(m.group(1), encoding="utf-8")
    for extra in ((), ("--program", "other")):
        code, _, err = invoke("run", str(prog), "--machine", "both", *extra)
        assert code == 0, err[-1500:]
        assert "traces equal at every tick" in err


def readme_command_lines() -> list[str]:
    """Every `neurovm CMD ...` the README gives: in backticks, on a code block's line (a `\\`
    continuation joined), or after a `$ ` prompt; a `#` comment cut off."""
    flat = README.replace("\\\n", " ")
    found = re.findall(r"`(neurovm [a-z-]+ [^`]*)`", flat)
    for line in flat.splitlines():
        s = line.strip().removeprefix("$ ")
        if s.startswith("neurovm "):
            found.append(s.split(" #")[0].strip())
    return list(dict.fromkeys(found))


def test_every_readme_command_line_parses_with_its_required_options(tmp_path, monkeypatch):
    """D10: `neurovm validate --seed 0`, `neurovm train --seed 0`, `neurovm train --iterations
    16 ... --heldout-problems 0` and the `survey --checkpoint runs/train-short/...` after it
    (and three more) were given without the --out they require: "Missing option '--out'"."""
    import shlex

    monkeypatch.chdir(tmp_path)
    (tmp_path / "fail.json").write_text(
        re.search(r"cat > fail.json <<'EOF'\n(.*?)EOF", README, re.DOTALL).group(1))
    cmds, lines, bad = commands(), readme_command_lines(), []
    assert len(lines) > 40
    for line in lines:
        if any(p in line for p in ("…", "<", "CKPT", "CHECKPOINT", "FOLDER")):
            continue  # a placeholder, not a command to paste
        name, *args = shlex.split(line)[1:]
        try:
            cmds[name].make_context(name, args)
        except click.ClickException as e:
            bad.append(f"{line}: {e.format_message()}")
    assert bad == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fail.json"]  # parsing made nothing


def test_explain_top_limits_keys_and_poses_as_its_help_and_the_readme_say():
    """D11: explain --help said --top is "How many poses to list by gripper shift"; it also cuts
    every symbolic connection's list of changed keys (`--top 2`: two keys under `next`)."""
    ckpt = ROOT / "benchmarks" / "results" / "tuning" / "vpg-fanin" / "repeat-0" / "checkpoint.pt"
    code, out, err = invoke("explain", str(ckpt), "--top", "2")
    assert code == 0, err
    blocks = re.split(r"\n(?=\s+\w+: max \|dW\|)", out)
    nxt = next(b for b in blocks if b.lstrip().startswith("next:"))
    ik = next(b for b in blocks if b.lstrip().startswith("ik:"))
    assert len(re.findall(r" -> .*\(tuned: ", nxt)) == 2
    assert len(re.findall(r"gripper moved", ik)) == 2
    code, help_text, _ = invoke("explain", "--help")
    flat = " ".join(help_text.split())
    assert "keys" in flat.split("--top", 1)[1].split("--seed", 1)[0]
    row = next(ln for ln in README.splitlines() if ln.startswith("| explain |"))
    assert "`--top N`: how many keys" in row


def test_every_option_has_a_help_line():
    """D12: 14 options showed no help in their command's --help (bench --physics, demo --bases
    and --sim, evaluate --problems/--workers/--backend/--address, render --width, run
    --max-ticks, solve --machine and --sim, trace --start/--ticks/--machine)."""
    bare = sorted(f"{name} {p.opts[0]}" for name, cmd in commands().items() for p in cmd.params
                  if isinstance(p, click.Option) and not (p.help or "").strip()
                  and "--help" not in p.opts)
    assert bare == []


def test_bench_help_says_what_it_prints_without_json(monkeypatch):
    """D13: bench --help said "Performance figures (...) as JSON", but without --json it prints
    one figure per line (`rvm_ticks_per_s  545987`), as every command's --json is optional."""
    import json

    import neurovm.bench

    monkeypatch.setattr(neurovm.bench, "run_bench", lambda **kw: {"rvm_ticks_per_s": 5})
    code, out, err = invoke("bench", "--quick", "--no-physics")
    assert code == 0, err
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)
    code, help_text, _ = invoke("bench", "--help")
    summary = " ".join(help_text.split("Options:")[0].split())
    assert "as JSON" not in summary and "--json" in summary


def test_the_readme_figure_7c_table_is_what_trace_prints(tmp_path):
    """D14: `neurovm trace fail.json --start 40 --ticks 10 --registers ipt,spt,obj,loc,jmp`
    printed every line padded with spaces after its last column, so the README's table (as a
    user copies it, and as an editor keeps it) differed from the output line by line."""
    m = re.search(r"```console\n\$ (neurovm trace fail\.json [^\n]*)\n(.*?)```", README, re.DOTALL)
    assert m
    (tmp_path / "fail.json").write_text(
        re.search(r"cat > fail.json <<'EOF'\n(.*?)EOF", README, re.DOTALL).group(1))
    args = m.group(1).split()[1:]
    args[1] = str(tmp_path / "fail.json")
    code, out, err = invoke(*args)
    assert code == 0, err
    assert out.splitlines() == m.group(2).splitlines()
