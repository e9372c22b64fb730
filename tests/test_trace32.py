"""trace32: the machines' results and traces as a library user handles them (final
registers, memories, comparisons, JSON) checked against an independent reading."""

from __future__ import annotations

from neurovm.asm import assemble
from neurovm.nvm import NVM, compile_program
from neurovm.runner import run_program
from neurovm.rvm import run_rvm
from neurovm.trace import first_divergence

# `in a` and a recall of a key nothing binds in one tick: the RVM faults at tick 2
IN_THEN_UNBOUND = """\
.register a x y nil
.register k p q
.register v u w nil
.connection t k v
.memory t p u
main:
    put k q
    in a | recall t
    halt
"""


def test_a_fault_in_a_tick_that_reads_input_leaves_the_registers_as_the_trace_shows() -> None:
    """X3: the RVM's final registers held the symbol the faulting tick's `in` had read
    (``__in = y``), where its own trace's last row, and the NVM, hold ``nil``."""
    program = assemble(IN_THEN_UNBOUND)
    rvm = run_rvm(program, inputs=["y"])
    assert rvm.outcome == "fault" and rvm.ticks == 2
    last = dict(zip(rvm.trace.registers, rvm.trace.rows[-1][0]))
    assert rvm.final == last
    assert rvm.final["__in"] == "nil" and rvm.final["v"] == "nil"
    nvm = run_program(program, "nvm", inputs=["y"])
    assert nvm.outcome == "fault" and nvm.ticks == 2
    assert nvm.final == rvm.final
    recorded = NVM(compile_program(program)).run(1, record=True, inputs=["y"]).result(0)
    assert first_divergence(rvm.trace, recorded.trace) is None
    assert recorded.final == rvm.final

