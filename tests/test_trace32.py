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


# a plastic table into a real register: the run stores under p0 only
REAL_STORE = """\
.register loc p0 p1 nil
.real jnt 3
.connection pose loc jnt
.memory pose p0 [1,2.5,-0.3]
.memory pose p1 [0,0,4]
.memory pose nil [0,0,0]
.connection keep loc jnt plastic
main:
    put loc p0
    recall pose
    store keep
    halt
"""


def test_a_real_vector_only_the_second_run_holds_is_a_memory_divergence() -> None:
    """X1: for a real table only the first argument's keys were compared, so a vector the
    NVM held under a key the RVM never stored (crosstalk, drift) was called equal, while
    the same two memories the other way round parted."""
    import pytest

    from neurovm.trace import first_memory_divergence

    program = assemble(REAL_STORE)
    rvm = run_rvm(program).memories
    nvm = run_program(program, "nvm").memories
    assert rvm == {"keep": {"p0": (1.0, 2.5, -0.3)}}  # the RVM lists what it stored
    assert set(nvm["keep"]) == {"p0", "p1", "nil"}  # the NVM recalls every key: p1 ~0
    assert first_memory_divergence(rvm, nvm) is None
    drifted = {"keep": {**nvm["keep"], "p1": (0.0, 0.3, 0.0)}}
    want = {"connection": "keep", "key": "p1", "expected": None, "got": [0.0, 0.3, 0.0]}
    assert first_memory_divergence(rvm, drifted) == want
    assert first_memory_divergence(drifted, rvm) == {**want, "expected": want["got"],
                                                     "got": None}
    assert first_memory_divergence({"keep": {}}, {"keep": {"p1": (9.0,)}})["key"] == "p1"
    # an unset key on either side is the zero vector: ~0 there is no divergence
    assert first_memory_divergence({"keep": {"p0": (0.0, 1e-9)}}, {}) is None
    for bad in ([], None, "keep", {"keep": [("p0", (1.0,))]}):  # (a list was "equal")
        with pytest.raises(TypeError, match="memories"):
            first_memory_divergence(bad, {})
