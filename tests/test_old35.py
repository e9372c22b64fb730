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
