"""old35: the 2019 NVM's own test programs (Katz et al., `nvm`'s tests.py: noop ... dir_ptr),
re-expressed in neurovm's assembly as an outside user would write them from the README, run on
the RVM and the NVM (Hadamard and random codes) against the 2019 expected register traces
(an independent oracle), and the messages a 2019-style line gets."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest

from clihelp import assert_one_line_error, invoke
from neurovm.asm import assemble
from neurovm.errors import NeurovmError
from neurovm.runner import run_program
from neurovm.trace import first_divergence, first_memory_divergence

pytestmark = pytest.mark.usefixtures("one_torch_thread")

HEAD = ".heap 4\n.register r0 A B nil\n.register r1 foo nil\n.mov r0 r1 hv\n"


def _refused(code: str) -> str:
    with pytest.raises(NeurovmError) as e:
        assemble(HEAD + code, "old.nasm")
    return str(e.value)


# O1: the 2019 NVM's instruction names (sub, jie, exit, movv/movd, jmpv/jmpd, cmpv/cmpd,
# subv/subd, mref/mdrf), the first thing a re-expression of its tests writes, were a bare
# "unknown instruction 'sub'" naming nothing to write instead; each now names neurovm's own
# (and mref/mdrf say there is no pointer to a pointer, and what to use)
@pytest.mark.parametrize("code, where, op, instead", [
    ("start: sub foo\nfoo: ret", "5:8", "sub", "`call LABEL|REGISTER`"),
    ("start: sub r1\nfoo: ret", "5:8", "sub", "`call LABEL|REGISTER`"),
    ("  subv foo\nfoo: ret", "5:3", "subv", "`call LABEL`"),
    ("  subd r1\nfoo: ret", "5:3", "subd", "`call REGISTER`"),
    ("  cmp r0 A\n  jie x\nx: halt", "6:3", "jie", "`jeq LABEL`"),
    ("  exit", "5:3", "exit", "`halt`"), ("  nop\n  exit r0", "6:3", "exit", "`halt`"),
    ("  movv r0 A", "5:3", "movv", "`put DST SYMBOL`"),
    ("  movd r0 r1", "5:3", "movd", "`mov DST SRC`"),
    ("  jmpv foo\nfoo: halt", "5:3", "jmpv", "`jmp LABEL`"),
    ("  jmpd r1\nfoo: halt", "5:3", "jmpd", "`jmp REGISTER`"),
    ("  cmpv r0 A", "5:3", "cmpv", "`cmp REGISTER SYMBOL`"),
    ("  cmpd r0 r1", "5:3", "cmpd", "`cmp REGISTER REGISTER`"),
    ("  mref r1", "5:3", "mref", "no pointer to a pointer"),
    ("  mdrf", "5:3", "mdrf", "no pointer to a pointer")])
def test_o1_a_2019_instruction_names_neurovms_own(code, where, op, instead):
    text = _refused(code)
    assert text.startswith(f"old.nasm:{where}: unknown instruction '{op}' (the 2019 NVM's"), text
    assert instead in text and "\n" not in text


def test_o1_other_unknown_instructions_say_what_they_said():
    assert _refused("  frob r0").endswith("unknown instruction 'frob'")
    assert _refused("  jump foo\nfoo: halt").endswith("unknown instruction 'jump'")


def test_o1_on_the_command_line(tmp_path):
    f = tmp_path / "old.nasm"
    f.write_text(HEAD + "start: sub foo\n  exit\nfoo: ret\n")
    code, _out, err = invoke("run", str(f))
    assert_one_line_error(code, err, "old.nasm:5:8: unknown instruction 'sub'", "`call")


# O2: the 2019 NVM's operand forms: `mov r0 A` (its mov of a symbol) said "unknown register
# 'A'", and `mem r0` / `rem r0` / `ref r1` / `drf r1` (its heap moved the named register) a
# bare "usage: mem"; now the first names `put`, the others what the instruction moves (hv)
# and the two lines that do the 2019 one
@pytest.mark.parametrize("code, where, says", [
    ("  mov r0 A", "5:10", ("'A' is a symbol, not a register: `mov` copies a register; write"
                           " the symbol with `put r0 A`")),
    ("  mov r1 foo\nfoo: halt", "5:10", "write the symbol with `put r1 foo`"),
    ("  mem r0", "5:7", ("usage: mem (it takes no operand: it writes hv into the cell at hp;"
                        " for the 2019 NVM's `mem r0` write `mov hv r0`, then `mem`)")),
    ("  rem r0", "5:7", "for the 2019 NVM's `rem r0` write `rem`, then `mov r0 hv`"),
    ("  ref r1", "5:7", ("files hp under the symbol in hv; for the 2019 NVM's `ref r1` write"
                        " `mov hv r1`, then `ref`")),
    ("  drf r1", "5:7", ("restores hp from the symbol in hv; for the 2019 NVM's `drf r1`"
                        " write `mov hv r1`, then `drf`")),
    ("  nop\n  mov r0 hv | rem r0", "6:19", "`rem`, then `mov r0 hv`")])
def test_o2_a_2019_operand_form_names_the_lines_to_write(code, where, says):
    text = _refused(code)
    assert text.startswith(f"old.nasm:{where}: ") and says in text and "\n" not in text, text


@pytest.mark.parametrize("code, says", [
    ("  mov r0 zz", "unknown register 'zz'"), ("  rem 5", "usage: rem"),
    ("  nxt r0", "usage: nxt"), ("  alloc r0", "usage: alloc")])
def test_o2_other_operand_errors_stay_as_they_were(code, says):
    assert _refused(code).endswith(says)


def test_o2_the_hinted_lines_assemble_and_do_the_2019_instruction():
    # (the oracle: the 2019 semantics of mem r0 / rem r0 at one frame, by hand)
    p = assemble(HEAD + "  alloc\n  put r0 A\n  mov hv r0\n  mem\n  put r0 B\n  rem\n"
                 "  mov r0 hv\n  halt\n", "old.nasm")
    assert run_program(p, "rvm").final["r0"] == run_program(p, "nvm").final["r0"] == "A"


# O3: the 2019 NVM's memory frame starts at 0, and its memr and dref tests begin `mem r0`,
# `nxt`; re-expressed without an `alloc` (hp starts at nil) the RVM's fault said "nxt from
# nil: off either end of the heap" of a program that had never been on the heap; it now says
# hp holds nil until an alloc, a put or a preset sets it (and past either end)
@pytest.mark.parametrize("walk", ["nxt", "prv"])
def test_o3_a_walk_from_the_unset_hp_says_so(tmp_path, walk):
    f = tmp_path / "memr.nasm"
    f.write_text(".heap 4\n.register r0 A B nil\n.mov hv r0\nstart:\n  put r0 A\n  mov hv r0\n"
                 f"  mem\n  {walk}\n  halt\n")
    code, _out, err = invoke("run", str(f), "--machine", "rvm")
    assert code == 1 and "Traceback" not in err
    assert (f"RVM: fault after 4 ticks (tick 4: recall of unbound key 'nil' in "
            f"{'__hnx' if walk == 'nxt' else '__hpv'} ({walk} from nil: hp holds nil until an "
            "alloc, a put of hp or a preset sets it, and again past either end of the heap))"
            ) in err
    # with hp preset, as the 2019 frame 0, the same lines run to the halt on both machines
    f.write_text(f.read_text().replace("start:\n", ".program main start hp=h1\nstart:\n"))
    code, _out, err = invoke("run", str(f), "--machine", "both")
    assert code == 0 and "traces equal at every tick" in err, err


# The 2019 NVM's 15 test programs (tests/data/old35/NAME.nasm), each with the register trace its
# tests.py expects before every instruction, 2019 None as nil. (subv and subd list one state
# past their exit, which the 2019 loop, stopping at the exit, never compares: left out here.)
DATA = Path(__file__).parent / "data" / "old35"
N = "nil"


def _r0(*xs):
    return [{"r0": x} for x in xs]


def _r01(*pairs):
    return [{"r0": a, "r1": b} for a, b in pairs]


TRACES_2019 = {
    "noop": {None: _r0(N, N)},
    "movv": {None: _r0("B", "A")},
    "movd": {None: _r01((N, N), ("A", N), ("A", "A"))},
    "jmpv": {None: _r0(N, N)},
    "jmpd": {None: _r0(N, "end", "end")},
    "cmpv": {None: _r0(N, "A", "A", "A", "B", "C", "C", "C", "A")},
    "cmpd": {None: _r01((N, N), ("A", N), ("A", "B"), ("A", "B"), ("A", "B"), ("D", "B"),
                        ("C", "B"), ("C", "C"), ("C", "C"), ("C", "C"), ("A", "C"))},
    "memr": {None: _r0(N, "A", "A", "A", "B", "B", "A", "C", "C", "C", "D", "D", "C")},
    "subv": {None: _r0(N, N, "A", "A", "D", "D", "B", "B", "D", "D", "C", "C")},
    "subd": {None: _r01((N, "foo"), (N, "foo"), ("A", "foo"), ("A", "bar"), ("A", "bar"),
                        ("D", "bar"), ("D", "bar"), ("B", "bar"), ("B", "bar"), ("D", "bar"),
                        ("D", "bar"), ("C", "bar"), ("C", "bar"))},
    "dref": {None: _r01((N, N), ("A", N), ("A", N), ("A", "X"), ("A", "X"), ("A", "X"),
                        ("B", "X"), ("B", "X"), ("B", "X"), ("A", "X"))},
    "twop": {"one": _r01((N, N), ("A", N), ("A", "X")),
             "two": _r01((N, N), ("B", N), ("B", "Y"))},
    "xsub": {"one": _r01((N, N), ("A", N), ("A", N), ("B", N), ("B", N), ("C", N))},
    "memi": {None: _r01(("p0", N), ("p0", N), ("p0", "t2"), ("p0", "t2"), ("p0", "t2"),
                        ("t0", "t2"), ("p0", "t2"), ("p0", "t1"), ("p0", "t1"), ("p0", "t2"))},
    "dir_ptr": {None: _r01((N, N), (N, "P"), *[("X", "P")] * 5, *[("Y", "P")] * 5,
                           *[("Z", "P")] * 6, ("X", "P"), ("X", "P"), ("Y", "P"), ("Y", "P"),
                           ("Z", "P"), ("Z", "P"), ("X", "P"))},
}
#: registers a jmp or call goes through: Hadamard codes only (README's Limits)
JUMPED_THROUGH = {"jmpd": {"r0"}, "subd": {"r1"}}


def _as_2019(program, text: str, trace) -> list[dict]:
    """The registers r0, r1 before each 2019 instruction: at the tick whose gates are those
    of the first address of a line marked ;@ (the tick after ipt held it)."""
    marked = {i for i, ln in enumerate(text.splitlines(), 1) if ";@" in ln}
    firsts: dict[int, int] = {}
    for a, ins in enumerate(program.code):
        if ins.loc is not None and ins.loc.line in marked:
            firsts.setdefault(ins.loc.line, a)
    begins = set(firsts.values())
    regs = trace.registers
    ipt = regs.index("ipt")
    shown = [r for r in ("r0", "r1") if r in regs]
    return [{r: trace.rows[t][0][regs.index(r)] for r in shown}
            for t in range(1, len(trace.rows)) if int(trace.rows[t - 1][0][ipt]) in begins]


def _runs(text: str, name: str, start, seed: int = 0):
    p = assemble(text, f"{name}.nasm")
    rvm = run_program(p, "rvm", start=start, record=True)
    with warnings.catch_warnings(record=True) as ws:
        warnings.simplefilter("always")
        nvm = run_program(p, "nvm", start=start, record=True, seed=seed)
    return p, rvm, nvm, [str(w.message) for w in ws]


@pytest.mark.parametrize("name", sorted(TRACES_2019))
def test_the_2019_tests_give_their_traces_on_both_machines(name):
    text = (DATA / f"{name}.nasm").read_text()
    for start, want in TRACES_2019[name].items():
        p, rvm, nvm, ws = _runs(text, name, start)
        assert ws == [] and rvm.outcome == nvm.outcome == "halt"
        assert _as_2019(p, text, rvm.trace) == want
        assert first_divergence(rvm.trace, nvm.trace) is None
        assert first_memory_divergence(rvm.memories, nvm.memories) is None
        assert {r: nvm.final[r] for r in want[-1]} == want[-1]


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("name", sorted(TRACES_2019))
def test_the_2019_tests_with_random_codes_at_64_per_symbol(name, seed):
    # every register random at x64 (README: it clears every bound of the table), but those a
    # jump goes through, and jmp itself where a jeq reads it
    text = (DATA / f"{name}.nasm").read_text()
    regs = [ln.split()[1] for ln in text.splitlines() if ln.startswith(".register ")]
    regs += ["jmp"] + (["hp", "hv"] if ".heap" in text else [])
    text += "".join(f".codec {r} random x64\n" for r in regs
                    if r not in JUMPED_THROUGH.get(name, ()))
    for start, want in TRACES_2019[name].items():
        p, rvm, nvm, ws = _runs(text, name, start, seed=seed)
        assert ws == [] and nvm.outcome == "halt"
        assert first_divergence(rvm.trace, nvm.trace) is None
        assert first_memory_divergence(rvm.memories, nvm.memories) is None
        assert _as_2019(p, text, nvm.trace) == want


@pytest.mark.parametrize("name, reg", [("jmpd", "r0"), ("subd", "r1")])
def test_a_register_the_2019_test_jumps_through_takes_hadamard_codes_only(tmp_path, name, reg):
    f = tmp_path / f"{name}.nasm"
    f.write_text((DATA / f"{name}.nasm").read_text() + f".codec {reg} random x64\n")
    code, _out, err = invoke("run", str(f))
    assert_one_line_error(code, err, f"'{reg}' takes Hadamard codes only",
                          f"use .codec {reg} SIZE")


def test_the_2019_twop_runs_each_program_from_the_command_line(tmp_path):
    for prog, r0, r1 in (("one", "A", "X"), ("two", "B", "Y")):
        code, out, err = invoke("run", str(DATA / "twop.nasm"), "--program", prog,
                                "--machine", "both", "--json")
        assert code == 0, err
        d = json.loads(out)
        assert d["traces_equal"] and d["memories_equal"]
        assert (d["rvm"]["final"]["r0"], d["rvm"]["final"]["r1"]) == (r0, r1)
        assert d["nvm"]["final"] == d["rvm"]["final"]


# O5: the README did not say what a symbol may be, and a symbol it refuses in a program (the
# 2019 NVM's addition uses `/` as its list's end) was "not a valid symbol" or "bad literal
# '/'" with no rule, where `--input` names it; all three now state it
RULE = "(a symbol is ASCII letters, digits and _ . + -)"


@pytest.mark.parametrize("text, where, says", [
    (".register r0 a / nil\nmain: halt\n", "1:11", "symbol '/' of register 'r0' is not a valid symbol"),
    (".register r0 a nil\nmain: put r0 /\n", "2:14", "bad literal '/'"),
    (".register r0 a nil\nmain: cmp r0 a/b\n", "2:14", "bad literal 'a/b'"),
    (".register r0 a\u00e9 nil\nmain: halt\n", "1:11", "symbol 'a\u00e9' of register 'r0'")])
def test_o5_a_refused_symbol_names_the_rule(tmp_path, text, where, says):
    f = tmp_path / "sym.nasm"
    f.write_text(text, encoding="utf-8")
    code, _out, err = invoke("run", str(f))
    line = assert_one_line_error(code, err, f"sym.nasm:{where}: {says}", RULE)
    assert line.endswith(RULE)


def test_o5_the_symbols_the_rule_allows_run():
    p = assemble(".register r0 0 n+1 x.y a-b _ nil\nmain: put r0 n+1\n  cmp r0 n+1\n"
                 "  jeq ok\n  halt\nok: put r0 0\n  halt\n", "sym.nasm")
    assert run_program(p, "rvm").final["r0"] == run_program(p, "nvm").final["r0"] == "0"
