"""prog34: a held-out campaign of general programs in the 2019 NVM's style (loops, recursion,
stack depth, the heap, every jump, many keys, registers and symbols) on the NVM against the
RVM (oracle: the RVM's trace and memories), and the command line's answers on them."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from clihelp import invoke
from neurovm.asm import assemble
from neurovm.runner import run_program
from neurovm.trace import first_divergence, first_memory_divergence

pytestmark = pytest.mark.usefixtures("one_torch_thread")

DATA = Path(__file__).parent / "data" / "prog34"


def _both(text: str, seed: int = 0, **kw):
    p = assemble(text, "prog34")
    rvm = run_program(p, "rvm", record=True, **kw)
    with warnings.catch_warnings(record=True) as ws:
        warnings.simplefilter("always")
        nvm = run_program(p, "nvm", record=True, seed=seed, **kw)
    return rvm, nvm, [str(w.message) for w in ws]


# X1: the memories an NVM run reports were decoded from the bare sum W k of each clean key,
# not from sigma(W k), what a recall of that key leaves in the layer: with hp random at x16
# (no warning: the heap-store rule warns under 16) a heap cell never written, whose sum four
# `mem`s had worn to a similarity under 0.5 with `nil`, was reported as `?`, and
# `run --machine both` said "final memories differ", exit 1, on 3 of 24 seeds, where the
# machine's own `rem` of that cell read `nil` (traces equal)
HEAP_REF = (DATA / "heap_ref.nasm").read_text() + ".codec hp random x16\n"


@pytest.mark.parametrize("seed", [0, 6, 15])
def test_x1_a_cell_the_machine_reads_right_is_reported_right(seed):
    rvm, nvm, ws = _both(HEAP_REF, seed)
    assert ws == []
    assert first_divergence(rvm.trace, nvm.trace) is None
    assert first_memory_divergence(rvm.memories, nvm.memories) is None
    assert nvm.memories["__heap"] == rvm.memories["__heap"]


@pytest.mark.parametrize("seed, cell", [(0, "h4"), (15, "h5")])
def test_x1_the_reported_cell_is_what_a_rem_of_it_reads(seed, cell):
    # the oracle: the same stores, then the machine reads the cell itself
    text = HEAP_REF.replace("    rem\n    halt\n", f"    rem\n    put hp {cell}\n    rem\n    halt\n")
    rvm, nvm, _ = _both(text, seed)
    assert first_divergence(rvm.trace, nvm.trace) is None
    assert nvm.final["hv"] == rvm.final["hv"] == "nil" == nvm.memories["__heap"][cell]


def test_x1_run_both_says_equal_and_exits_0(tmp_path):
    f = tmp_path / "heap_ref.nasm"
    f.write_text(HEAP_REF)
    code, _out, err = invoke("run", str(f), "--machine", "both")
    assert code == 0, err
    assert "traces equal at every tick" in err and "memories differ" not in err


# X2: the assembler made every token of a line before it looked at the line's first
# statement, and checked statements only after every line of the file was read: a 60 MB
# line `nop nop ...` took 28 s and 3.3 GB to say "usage: nop" at its second token, and a
# 61 MB file whose first line is `mov a b | ... | nop` 77 s and 4.3 GB to name that line.
# Statements are now checked (instruction, operand count, whether it may share a tick) as
# their tokens are read; the errors are the same lines and columns as before
def _counting_tokens(monkeypatch) -> list[int]:
    from neurovm.asm import syntax

    made = [0]
    real = syntax.Tok

    def counted(text, col):
        made[0] += 1
        return real(text, col)

    monkeypatch.setattr(syntax, "Tok", counted)
    return made


@pytest.mark.parametrize("text, where, says", [
    ("nop " * 100_000, "1:5", "usage: nop"),
    ("halt x" + "\nnop" * 50_000, "1:6", "usage: halt"),
    ("mov a b | " * 3 + "call f" + "\nmov a b" * 50_000, "1:31", "'call' cannot share a tick"),
    ("frob a b\n" + "nop\n" * 50_000, "1:1", "unknown instruction 'frob'"),
    ("put a\n" + "nop\n" * 50_000, "1:1", "usage: put DST SYMBOL"),
    ("main: | nop\n" + "nop\n" * 50_000, "1:7", "empty statement around '|'"),
])
def test_x2_a_statement_is_refused_at_the_token_that_shows_it(monkeypatch, text, where, says):
    from neurovm.errors import NeurovmError

    made = _counting_tokens(monkeypatch)
    with pytest.raises(NeurovmError) as e:
        assemble(text, "big.nasm")
    assert str(e.value).startswith(f"big.nasm:{where}: {says}")
    assert made[0] < 20  # (the first line's tokens, not the file's)


@pytest.mark.parametrize("line, col, says", [
    ("mov a", 1, "usage: mov DST SRC"), ("mov a b c", 9, "usage: mov DST SRC"),
    ("nop | mov a b", 1, "'nop' cannot share a tick"),
    ("mov a b | ret", 11, "'ret' cannot share a tick"), ("mov a b |", 9, "empty statement"),
    ("| nop", 1, "empty statement"), ("cmp a", 1, "usage: cmp REGISTER REGISTER|SYMBOL"),
    ("push", 1, "usage: push REGISTER"), ("alloc x", 7, "usage: alloc"),
    ("x: y: nop", 4, "unknown instruction 'y:'"), ("x : nop", 3, "no space allowed"),
    ("mov a b | mov b a | in", 21, "usage: in REGISTER")])
def test_x2_small_lines_are_refused_as_before(line, col, says):
    from neurovm.errors import NeurovmError

    with pytest.raises(NeurovmError) as e:
        assemble(".register a x y\n.register b x y\n.mov a b\n" + line + "\n", "p")
    assert str(e.value).startswith(f"p:4:{col}: {says}")


# regression guards: 2019-NVM-style programs of the campaign (Hadamard codes, the default):
# tick for tick equal, and the final registers worked out by hand
@pytest.mark.parametrize("name, inputs, want", [
    ("count_up", None, {"c": "k7"}), ("fact", None, {"n": "n5", "acc": "a6"}),
    ("fib", None, {"a": "f6", "b": "f7", "cnt": "c6"}), ("even_odd", None, {"ans": "even"}),
    ("heap_walk", None, {"out": "x"}), ("tree", None, {"seen": "a", "l": "h9", "rr": "nil"}),
    ("jumps", None, {"trace": "t5", "lab": "done"}), ("store_many", None, {"out": "v38", "v": "v39"}),
    ("stack_depth", None, {"r": "s0"}), ("odd_labels", None, {"r": "x", "ipt": "5"}),
    ("inputs", " ".join(f"i{j % 20}" for j in range(25)) + " end", {"n": "c25", "last": "i4"})])
def test_guard_programs_run_equal(name, inputs, want):
    text = (DATA / f"{name}.nasm").read_text()
    rvm, nvm, ws = _both(text, inputs=inputs.split() if inputs else None)
    assert ws == [] and rvm.outcome == nvm.outcome == "halt" and rvm.ticks == nvm.ticks
    assert first_divergence(rvm.trace, nvm.trace) is None
    assert first_memory_divergence(rvm.memories, nvm.memories) is None
    assert nvm.final == rvm.final and {k: rvm.final[k] for k in want} == want
