"""valid30: programs of the 2019 NVM's kind (counters, loops, recursion, stacks, heap lists,
dispatch tables), run on both machines; the families where the RVM itself or the rules
were wrong."""

from __future__ import annotations

import subprocess
import sys

import pytest

from neurovm.asm import assemble
from neurovm.errors import NeurovmError
from neurovm.machine import MachineBuilder
from neurovm.nvm import NVM, compile_program
from neurovm.rvm import run_rvm
from neurovm.trace import first_divergence

# A1: a stack slot keeps what an older frame at the same depth stored there
POP_OVER_CALL = """.register r0 a b nil
main:
    put r0 a
    push r0
    pop r0
    put r0 b
    call f
    halt
f:
    pop r0
    halt
"""

POP_OTHER_REGISTER = """.register r0 a b nil
.register r1 a b nil
main:
    put r0 a | put r1 b
    push r0
    pop r0
    put r0 b
    push r1
    pop r0
    halt
"""

RET_OVER_PUSH = """.register r0 a b nil
main:
    put r0 a
    call g
    push r0
    ret
g:
    ret
"""


def test_pop_over_a_call_frame_faults_even_where_an_older_push_left_the_slot() -> None:
    """V30-A1: `pop r0` in a routine pops the call's frame; stash_r0 at that depth still held
    the `a` an earlier push r0 / pop r0 left, and the RVM halted with r0 = a (exit 0)."""
    res = run_rvm(assemble(POP_OVER_CALL, "pop_call.nasm"))
    assert res.outcome == "fault" and res.ticks == 9
    assert "pop r0: the frame on top at stack depth 0 was left by a call or rin" in res.message


def test_push_one_register_pop_another_faults_on_a_reused_depth() -> None:
    """V30-A1: README: `push a` then `pop b` faults; it did only where b had never been pushed at
    that depth (r0 came back as the stale `a`)."""
    res = run_rvm(assemble(POP_OTHER_REGISTER, "pop_other.nasm"))
    assert res.outcome == "fault" and res.ticks == 8
    assert "was left by push r1, not push r0" in res.message
    assert res.final["r0"] == "b"  # the registers of the fault's tick


def test_ret_over_a_pushed_register_faults_where_an_earlier_call_used_the_depth() -> None:
    """V30-A1: the `ret` read the return address `call g` had left at depth 0 and went round
    push / ret for ever (limit, no word); it is the promised fault now."""
    res = run_rvm(assemble(RET_OVER_PUSH, "ret_push.nasm"), max_ticks=500)
    assert res.outcome == "fault" and res.ticks == 10
    assert "no return address at stack depth 0: the frame on top was left by push r0" in res.message


def test_balanced_frames_reusing_depths_still_run_equal() -> None:
    """The check follows the stack's discipline: pushes, pops, calls and `rin` frames that
    reuse the same depths many times run as before, on both machines."""
    text = (".register n n0 n1 n2 n3 nil\n.register m n0 n1 n2 n3 nil\n.mov m n\n.mov jmp m n\n"
            ".connection pred n n default nil\n.memory pred n1 n0\n.memory pred n2 n1\n"
            ".memory pred n3 n2\n.connection predm m m default nil\n.memory predm n1 n0\n"
            ".memory predm n2 n1\n.memory predm n3 n2\n"
            "main:\n    put n n3\n    call tri\n    halt\n"
            "tri:\n    mov jmp n\n    rin\n    push n\n    recall pred\n    call tri\n    pop n\n"
            "    mov m n\n    call walk\n    ret\n"
            "walk:\n    mov jmp m\n    rin\n    push m\n    recall predm\n    call walk\n"
            "    pop m\n    ret\n")
    p = assemble(text, "tri.nasm")
    ref = run_rvm(p)
    assert ref.outcome == "halt" and ref.final["n"] == "n3"
    got = NVM(compile_program(p)).run(batch=1, record=True).trace(0)
    assert first_divergence(ref.trace, got) is None


# A2: faults of a mov, a jump through a register and a user table named the connection only
@pytest.mark.parametrize(("text", "why"), [
    (".register t fa x nil\nmain:\n    put t x\n    jmp t\nfa:\n    halt\n",
     "in jump_t ('t' holds 'x', which is no label: `jmp t` and `call t` need one)"),
    ((".register end eof\n.register r0 a b eof\n.mov end r0\nmain:\n    put r0 b\n    mov end r0\n"
      "    halt\n"), "in mov_r0_end ('end' cannot hold 'b': it is not one of its symbols)"),
    ((".register k a b nil\n.register v p q\n.connection f k v\n.memory f a p\nmain:\n"
      "    put k b\n    recall f\n    halt\n"),
     "in f (no association of 'f' binds 'b', and it has no default)"),
])
def test_unbound_keys_of_movs_jumps_and_tables_say_why(text: str, why: str) -> None:
    """V30-A2: `recall of unbound key 'x' in jump_t` left the reader to work out that t held
    a symbol that is no label (and a mov's, that the register cannot hold the symbol)."""
    p = assemble(text, "why.nasm")
    res = run_rvm(p)
    assert res.outcome == "fault" and res.message.endswith(why), res.message
    got = NVM(compile_program(p)).run(batch=1, record=True).trace(0)
    assert got.outcome == "fault" and first_divergence(res.trace, got) is None


# A3: a connection named `halt` shared its gate neuron's name with the machine's halt gate
HALT_TABLE = (".register a p q nil\n.connection halt a a default nil\n.memory halt p q\n"
              "main:\n    put a p\n    recall halt\n    halt\n")


def test_a_connection_named_halt_is_refused_in_one_line(tmp_path) -> None:
    """V30-A3: the RVM ran it, and compiling the NVM raised IndexError (`run --machine nvm`
    or `both`: a traceback) as the gate names held 'halt' twice."""
    with pytest.raises(NeurovmError, match=r"halt.nasm:2:\d+: connection name 'halt' is "
                       r"reserved for the machine \(the gate that stops it\)"):
        assemble(HALT_TABLE, "halt.nasm")
    with pytest.raises(NeurovmError, match="connection name 'halt' is reserved"):
        MachineBuilder().register("a", ["p", "q"]).connection("halt", "a", "a")
    prog = tmp_path / "halt.nasm"
    prog.write_text(HALT_TABLE)
    out = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", str(prog), "--machine", "both"],
                         check=False, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "reserved" in out.stderr


def test_two_movs_one_name_would_stand_for_now_run() -> None:
    """V30-A4 refused `.mov x y_z` with `.mov x_y z` (both were `mov_x_y_z`); asm31 A1 names
    them apart (tests/test_asm31.py): the program runs."""
    text = (".register x p q nil\n.register y_z p q nil\n.register x_y p q nil\n"
            ".register z p q nil\n.mov x y_z\n.mov x_y z\nmain:\n    put x p | put x_y q\n"
            "    mov y_z x | mov z x_y\n    halt\n")
    assert run_rvm(assemble(text, "us.nasm")).final["z"] == "q"
