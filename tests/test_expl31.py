"""expl31: what the analysis and reporting commands print, checked against an independent
reading (the traces, the weights, the listing's own rows)."""

from __future__ import annotations

import json
import re

import pytest

from clihelp import invoke, tuned_checkpoint

FAIL = {"bases": 7,
        "start": [["b0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []],
        "goal": [["b0", "b4"], ["b1"], [], ["b2", "b3"], [], [], []]}


def _parting(monkeypatch, machine: str = "nvm", tick: int = 5) -> None:
    """``run_machine`` of ``machine`` with its trace altered at ``tick``: ``obj`` holds b9."""
    from neurovm import episode

    real = episode.run_machine

    def run_machine(problem, which="rvm", *args, **kwargs):
        res = real(problem, which, *args, **kwargs)
        if which == machine and res.trace is not None:
            i = res.trace.registers.index("obj")
            vals, gates = res.trace.rows[tick]
            res.trace.rows[tick] = (vals[:i] + ("b9",) + vals[i + 1:], gates)
        return res

    monkeypatch.setattr(episode, "run_machine", run_machine)


def test_compare_says_where_the_traces_part_in_words(tmp_path, monkeypatch) -> None:
    """X5: `compare` printed its divergence as a Python dict (``diverge: {'tick': 5, ...}``),
    where `run --machine both` says it in words; the words now, the JSON unchanged."""
    prob = tmp_path / "fail.json"
    prob.write_text(json.dumps(FAIL))
    _parting(monkeypatch)
    code, out, err = invoke("compare", str(prob))
    assert code == 1
    assert "{" not in err and "'tick'" not in err
    assert "traces diverge at tick 5: obj holds nil on the RVM, b9 on the NVM" in err
    code, out, _ = invoke("compare", str(prob), "--json")
    assert code == 1
    assert json.loads(out)["first_divergence"] == {"tick": 5, "register": "obj",
                                                   "expected": "nil", "got": "b9"}


def test_demo_says_where_the_traces_part_in_words(monkeypatch) -> None:
    """X5: `demo` printed ``no, {'tick': 5, ...}``; now the words `run --machine both` uses."""
    _parting(monkeypatch, "rvm")
    _, out, err = invoke("demo", "--sim", "none", "--blocks", "2", "--bases", "3")
    text = out + err
    assert "NVM trace == RVM trace at every tick: no, traces diverge at tick 5: obj holds b9 " \
        "on the RVM, nil on the NVM" in text, text
    assert "'tick'" not in text


def test_the_aligned_listing_keeps_its_columns_apart() -> None:
    """X4: `neurovm asm` printed ``main: the_long_label_name:1004  put r y`` (the label column
    fixed at 16 characters ran into a line number of four digits) and ``not_nil ret 1/2 inc
    pop`` (a 15-character note one space from the gates, which also part at spaces). Every
    column now ends at least two spaces before the next, read back from the rows."""
    from neurovm.asm import assemble

    text = (".register r x y nil\nmain:\n" + "; c\n" * 1000
            + "the_long_label_name:\n    put r y\n    rin\n    halt\n")
    p = assemble(text, "long.nasm")
    rows = p.listing(aligned=True).splitlines()
    assert len(rows) == len(p.code)
    labels = {a: [] for a in range(len(p.code))}
    for name, a in p.labels.items():
        labels[a].append(f"{name}:")
    for row, (a, ins) in zip(rows, enumerate(p.code)):
        label = " ".join(labels[a])
        assert row.startswith(f"{a:5d}  {label}")
        rest = row[len(f"{a:5d}  {label}"):]
        if ins.loc:
            assert re.match(f" {{2,}}{ins.loc.line}  ", rest), row
        gates = " ".join(ins.gate_names)
        assert re.search(re.escape(ins.note) + " {2,}" + re.escape(gates) + "$", row), row
    long_notes = [ins.note for ins in p.code if len(ins.note) >= 15]
    assert long_notes  # the firmware's `ret 1/2` notes
    assert p.listing().splitlines()[0].startswith("    0  main: the_long_label_name:1004")  # plain


def _cheap_bench(monkeypatch) -> dict:
    """``neurovm.bench`` with every timed part replaced by a stub; returns what the episode
    figures were asked for."""
    import torch

    import neurovm.sim.bench as sim_bench
    from neurovm import bench
    from neurovm.nvm import compile_bench

    asked: dict = {}
    monkeypatch.setattr(torch, "set_num_threads", lambda n: None)  # (this process's threads)

    def episodes(problems_per_count=2, seed=0):
        asked["seed"] = seed
        return {"episode_steps_3_blocks": 1.0}

    monkeypatch.setattr(bench, "rvm_rate", lambda probs: 1.0)
    monkeypatch.setattr(bench, "nvm_rate", lambda *a, **k: 1.0)
    monkeypatch.setattr(bench, "traced_seconds", lambda probs: 0.001)
    monkeypatch.setattr(bench, "episode_figures", episodes)
    monkeypatch.setattr(compile_bench, "compile_figures", lambda **k: {"compile": [
        {"addresses": 500, "compile_s": 0.034}, {"addresses": 1000, "compile_s": 0.174}]})
    monkeypatch.setattr(sim_bench, "physics_figures", lambda quick=False: {"physics_steps_per_s": 2})
    return asked


def test_bench_seed_reaches_the_episode_figures(monkeypatch) -> None:
    """X3: `bench --seed S` drew the episodes' problems (``episode_steps_<n>_blocks``) from
    seed 5 whatever S was; every seeded figure now follows --seed."""
    from neurovm.bench import run_bench

    asked = _cheap_bench(monkeypatch)
    run_bench(quick=True, seed=7)
    assert asked["seed"] == 7


def test_bench_text_shows_the_compile_figures_as_text(monkeypatch) -> None:
    """X3: without --json, bench printed the compile figures as a Python list of dicts
    (``[{'addresses': 500, ...}]``); one line per program length now, the JSON unchanged."""
    _cheap_bench(monkeypatch)
    code, out, _ = invoke("bench", "--quick")
    assert code == 0
    assert "{" not in out and "[{" not in out, out
    lines = [ln.split(None, 1) for ln in out.splitlines()]
    assert ["compile[0]", "addresses 500, compile_s 0.034"] in lines
    assert ["compile[1]", "addresses 1000, compile_s 0.174"] in lines
    code, out, _ = invoke("bench", "--quick", "--json")
    assert json.loads(out)["compile"][1] == {"addresses": 1000, "compile_s": 0.174}


_checkpoint = tuned_checkpoint  # (tests/clihelp.py)


def test_explain_calls_no_change_a_direction(tmp_path) -> None:
    """X2: explain listed an untouched connection as "0% of the change in directions keys
    use" with "away from b0 +0.0000" per key (a change of exactly 0 labelled a direction), and
    a key recalling nothing as "tuned: None". Read against the weights: `next` untouched,
    `above[l0_0]` rewired to l0_2, `above[l1_0]` erased (it recalls nothing)."""
    import torch

    from neurovm.episode import compiled_restack
    from neurovm.experiments.explain import explain_checkpoint

    c = compiled_restack(3, 3, "pybullet")
    w0 = c.weights["above"].double()
    x = torch.as_tensor(c.encode_value("loc", "l0_0"), dtype=torch.float64)
    y = torch.as_tensor(c.encode_value("loc", "l0_2"), dtype=torch.float64)
    w1 = w0 + torch.outer(y - w0 @ x, x) / x.numel()
    z = torch.as_tensor(c.encode_value("loc", "l1_0"), dtype=torch.float64)
    w1 = w1 - torch.outer(w1 @ z, z) / z.numel()
    path = _checkpoint(tmp_path, {"above": w1}, ("next", "above"))
    rep = explain_checkpoint(path, top=100)["connections"]
    nxt = rep["next"]["associations"]
    assert rep["next"]["max_abs_change"] == 0.0
    assert nxt["in_key_span"] is None  # no change has no share in any span
    moves = [m for k in nxt["largest_association_changes"] for m in k["associations"]]
    assert moves and all(m["association_change"] == 0.0 for m in moves)
    assert {m["direction"] for m in moves} == {"unchanged"}
    above = {k["key"]: k for k in rep["above"]["associations"]["largest_association_changes"]}
    assert rep["above"]["keys_decoding_differently"] == ["l0_0", "l1_0"]
    first = {m["symbol"]: m for m in above["l0_0"]["associations"]}
    assert first["l0_1"]["direction"] == "away from" and first["l0_2"]["direction"] == "towards"
    assert first["l0_2"]["association_change"] == pytest.approx(1.0, abs=1e-6)
    for k in above.values():  # a direction only where the change is one
        for m in k["associations"]:
            assert (m["direction"] == "unchanged") == (abs(m["association_change"]) <= 1e-6)
    assert above["l1_0"]["tuned"] is None
    code, out, err = invoke("explain", str(path), "--top", "100")
    assert code == 0, err
    block = out.split("      above:")[0].split("       next:")[1]
    assert "unchanged by training" in block and "away from" not in block and "%" not in \
        block.split("\n", 1)[1]
    assert "tuned: None" not in out and "(tuned: nothing, margin" in out


def test_evaluate_text_names_the_block_counts_as_text(tmp_path, monkeypatch) -> None:
    """X6: evaluate's text said "4 held-out problems, [3, 5] blocks on 7 bases" (a Python
    list); the counts now, as the command line takes them."""
    import neurovm.experiments.evaluate as ev

    figures = {"mean_symbolic_distance": 0.25, "mean_movement_penalty": 0.125,
               "machine_outcomes": ["halt"] * 4}
    res = {"checkpoint": "c.pt", "iterations_trained": 2, "problems": 4, "blocks": [3, 5],
           "bases": 7, "seed": 0, "noisy_episodes": 0, "compiled": figures, "tuned": figures}
    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: res)
    code, _, err = invoke("evaluate", str(tmp_path / "c.pt"), "--problems", "4")
    assert code == 0, err
    assert "4 held-out problems, 3, 5 blocks on 7 bases, after 2 iterations:" in err
    assert "[" not in err


def test_tune_table_counts_a_distance_rising_from_zero_as_missed() -> None:
    """X7: a run whose noisy held-out distance rose from 0 to 1 had no relative change (0 has
    none), and tune-table counted its "noisy distance -50 %" target undecided, not missed
    (``0/0 (1 undecided)``); nor did one missed target miss "all" while another was undecided.
    From the halving's own rule, tuned <= compiled / 2: 0 -> 1 misses it, 0 -> 0 decides
    nothing."""
    from neurovm.experiments.tune_table import markdown_table, run_row, targets_met

    def st(compiled, tuned, lo=None):
        rel = None if compiled == 0 else (tuned - compiled) / abs(compiled)
        return {"compiled": compiled, "tuned": tuned, "relative_change": rel,
                "difference": {"n": 1, "mean": tuned - compiled, "se": None, "ci_low": lo,
                               "ci_high": lo}}

    names = ("reward", "symbolic_distance_noiseless", "movement_penalty",
             "movement_penalty_noiseless")
    rising = {"symbolic_distance": st(0.0, 1.0), **{n: st(0.1, 0.1) for n in names}}
    staying = {"symbolic_distance": st(0.0, 0.0), **{n: st(0.1, 0.1) for n in names}}
    halved = {"symbolic_distance": st(0.4, 0.2), **{n: st(0.1, 0.1) for n in names}}
    assert targets_met(rising)["distance_halved"] is False
    assert targets_met(staying)["distance_halved"] is None
    assert targets_met(halved)["distance_halved"] is True
    summary = {"seed": 0, "algo": "vpg", "iterations": 1, "episodes": 3, "wall_seconds": 6.0}
    rows = [run_row({**summary, "seed": i, "heldout": {"problems": 1, "noisy_episodes": 1,
                                                        "paired": p}})
            for i, p in enumerate((rising, staying))]
    assert rows[0]["all_targets"] is False and rows[1]["all_targets"] is None
    counts = {t: sum(bool(r["targets"][t]) for r in rows) for t in ("reward", "distance_halved")}
    decided = {t: sum(r["targets"][t] is not None for r in rows) for t in counts}
    entry = {"label": "cfg", "algo": "vpg", "runs": rows,
             "targets_met": {**counts, "noiseless_distance": 0, "noiseless_penalty": 0,
                             "all": sum(bool(r["all_targets"]) for r in rows)},
             "targets_decided": {**decided, "noiseless_distance": 0, "noiseless_penalty": 0,
                                 "all": sum(r["all_targets"] is not None for r in rows)}}
    last = markdown_table({"configurations": [entry]}).strip().splitlines()[-1]
    assert last.split(" | ")[3] == "0/1 (1 undecided)"  # the halving: missed once, undecided once
    assert last.split(" | ")[-1] == "0/1 (1 undecided) |"


def test_the_held_out_report_counts_one_in_the_singular() -> None:
    """X8: a run of one iteration and one held-out problem reported "held-out check after 1
    iterations: 1 problems x ..."; the counts now take their nouns as `counted` gives them."""
    from neurovm.experiments.heldout import report_lines

    diff = {"n": 1, "mean": 0.5, "se": None, "ci_low": None, "ci_high": None}
    check = {"iteration": 1, "problems": 1, "noisy_episodes": 1,
             "paired": {"reward": {"compiled": -0.5, "tuned": 0.0, "relative_change": 1.0,
                                   "difference": diff}}}
    head = report_lines(check)[0]
    assert head.startswith("held-out check after 1 iteration: 1 problem x (1 noiseless + 1 "
                           "noisy) episodes"), head
    check = {**check, "iteration": 64, "problems": 2}
    assert report_lines(check)[0].startswith("held-out check after 64 iterations: 2 problems x")


def test_format_table_refuses_a_window_past_the_trace() -> None:
    """X9: format_table(trace, program, start=S) with S past the last tick returned a table
    of headers and no rows (`neurovm trace --start` refuses it in one line), and
    registers=[] showed every register. Both are ValueErrors now, the last tick still shown."""
    from neurovm.asm import assemble
    from neurovm.rvm import run_rvm
    from neurovm.trace import format_table

    p = assemble(".register r x y nil\nmain:\n    put r x\n    put r y\n    halt\n", "t.nasm")
    tr = run_rvm(p, trace=True).trace
    assert tr.ticks == 3
    last = format_table(tr, p, 3, 10).splitlines()
    assert len(last) == 3 and last[2].split()[0] == "3" and "halt" in last[2]
    with pytest.raises(ValueError, match=r"start 4 is past the trace's last tick \(3\)"):
        format_table(tr, p, 4, 10)
    with pytest.raises(ValueError, match="name at least one register"):
        format_table(tr, p, 0, 10, [])


def test_explain_and_evaluate_count_one_in_the_singular(tmp_path, monkeypatch) -> None:
    """X8: "ck.pt: 1 iterations of training" (explain) and "1 held-out problems, 3 blocks on 3
    bases, after 1 iterations:" (evaluate)."""
    import neurovm.experiments.evaluate as ev

    path = _checkpoint(tmp_path, {}, ("next",))
    code, out, err = invoke("explain", str(path))
    assert code == 0, err
    assert out.splitlines()[0] == f"{path}: 1 iteration of training"
    figures = {"mean_symbolic_distance": 0.0, "mean_movement_penalty": 0.1,
               "machine_outcomes": ["halt"]}
    figures["noisy"] = {"mean_reward": -0.1, "mean_symbolic_distance": 0.0,
                        "mean_movement_penalty": 0.1}
    res = {"checkpoint": str(path), "iterations_trained": 1, "problems": 1, "blocks": [3],
           "bases": 3, "seed": 0, "noisy_episodes": 1, "compiled": figures, "tuned": figures}
    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: res)
    code, _, err = invoke("evaluate", str(path), "--problems", "1", "--noisy", "1")
    assert code == 0, err
    assert err.splitlines()[0] == "1 held-out problem, 3 blocks on 3 bases, after 1 iteration:"
    assert "with noise (1 episode each): mean reward -0.1000" in err


def test_the_aligned_listing_cuts_a_long_note() -> None:
    """X4: a `call` note holds its label, so one long label widened every row's note column
    (or, before, ran its note into the gates); past LISTING_NOTE_MAX characters the aligned
    listing cuts the note with "…", two spaces before the gates, and the plain one keeps it."""
    from neurovm.asm import assemble

    name = "a_really_quite_long_label_name_for_a_routine_somewhere"
    p = assemble(f".register r x y nil\nmain:\n    call {name}\n    halt\n{name}:\n"
                 "    put r x\n    ret\n", "long.nasm")
    rows = p.listing(aligned=True).splitlines()
    cut = f"call {name}"[:39] + "…"  # LISTING_NOTE_MAX, 40
    assert re.search(re.escape(cut) + r"  +call push ret\(store\)$", rows[0]), rows[0]
    assert all(len(r) < 200 for r in rows)
    assert f"call {name} call push ret(store)" in p.listing().splitlines()[0]
