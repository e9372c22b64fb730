"""old35: the 2019 NVM's own test programs (Katz et al., `nvm`'s tests.py: noop ... dir_ptr),
re-expressed in neurovm's assembly as an outside user would write them from the README, run on
the RVM and the NVM (Hadamard and random codes) against the 2019 expected register traces
(an independent oracle), and the messages a 2019-style line gets."""

from __future__ import annotations

import pytest

from clihelp import assert_one_line_error, invoke
from neurovm.asm import assemble
from neurovm.errors import NeurovmError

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
    from neurovm.runner import run_program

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
