"""expl31: what the analysis and reporting commands print, checked against an independent
reading (the traces, the weights, the listing's own rows)."""

from __future__ import annotations

import json

from tests.clihelp import invoke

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
