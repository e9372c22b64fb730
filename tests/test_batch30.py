"""batch30: the batched NVM and the Python API: every instance of a batch as its own run."""

from __future__ import annotations

import pytest

from neurovm.asm import assemble
from neurovm.nvm import NVM, compile_program
from neurovm.rvm import run_rvm

# `jmp r0` through the symbol `in` just read: an input run dry leaves ipt on no address, so
# the network ends the instance itself (no gate open) a few ticks after the RVM's fault
JUMP_IN = """\
.register r0 main l1 nil
main:
    in r0
    jmp r0
l1:
    halt
"""
FEEDS = [[], ["main"], ["l1"], ["main", "main"]]


@pytest.fixture(scope="module")
def jump_in():
    program = assemble(JUMP_IN)
    return program, NVM(compile_program(program))


@pytest.mark.parametrize("record", [True, False])
def test_each_instance_of_a_batch_reports_its_own_fault(jump_in, record) -> None:
    """A1: every instance took instance 0's message: a halted one said "tick 1: no input
    left for 'r0'", and instances whose input ran dry at ticks 4 and 7 said tick 1 too."""
    program, nvm = jump_in
    run = nvm.run(batch=len(FEEDS), record=record, inputs=FEEDS, max_ticks=50)
    for b, feed in enumerate(FEEDS):
        alone = nvm.run(batch=1, record=record, inputs=[feed], max_ticks=50).result(0)
        got = run.result(b)
        assert (got.ticks, got.outcome, got.message) == (alone.ticks, alone.outcome, alone.message)
        rvm = run_rvm(program, inputs=feed, max_ticks=50)
        assert got.message == rvm.message, (b, got.message, rvm.message)
        if record:
            assert (got.ticks, got.outcome) == (rvm.ticks, rvm.outcome)


ECHO_FEEDS = [["a", "b", "eof"], ["a"], []]


def test_an_input_run_dry_is_named_as_the_rvm_names_it() -> None:
    """A2: a recorded run (no watch: any batch) whose input ran dry said "tick 12: register
    'r0' undecodable" where the RVM says "tick 12: no input left for 'r0'" (the watched run
    of `neurovm run` already said it)."""
    from neurovm.asm import assemble_file

    program = assemble_file("examples/echo.nasm")
    nvm = NVM(compile_program(program))
    run = nvm.run(batch=len(ECHO_FEEDS), record=True, inputs=ECHO_FEEDS, max_ticks=60)
    for b, feed in enumerate(ECHO_FEEDS):
        rvm = run_rvm(program, inputs=feed, max_ticks=60)
        for got in (run.result(b), nvm.run(record=True, inputs=feed, max_ticks=60).result(0)):
            assert (got.ticks, got.outcome, got.message) == (rvm.ticks, rvm.outcome, rvm.message)
            assert got.trace.message == rvm.trace.message


def test_outputs_of_a_symbolic_register_are_symbols_as_on_the_rvm() -> None:
    """A3: result(b).outputs of a symbolic register held each write's raw +-1 pattern (a
    tuple of 8 floats) where the RVM's hold the symbol written ('q', 'r')."""
    from neurovm.asm import assemble_file
    from neurovm.rvm import RVM

    program = assemble_file("examples/two_programs.nasm")
    nvm = NVM(compile_program(program))
    starts = ["twice", "swap", "twice"]
    run = nvm.run(batch=3, record=True, starts=starts, outputs=("a", "b"))
    for b, start in enumerate(starts):
        want = RVM(program, start=start).run(outputs=("a", "b")).outputs
        assert run.result(b).outputs == want
        alone = nvm.run(starts=start, outputs=("a", "b")).result(0).outputs
        assert alone == want
    assert run.result(0).outputs["a"] == [(1, "q"), (2, "r")]


def test_a_batch_run_s_accessors_check_their_arguments() -> None:
    """A4: NVMRun.first_divergence(2, ...) of a batch of 2 said "list index out of range",
    ("0", ...) "list indices must be integers", a non-Trace an AttributeError, atol NaN was
    taken; code_matrix("nope") "tuple.index(x): x not in tuple"; weight("nope", 0) and
    decode_register("nope", 0) a bare KeyError, weight(name, 9) returned a matrix;
    result(0, plastic_memories="no") was taken as True."""
    from neurovm.asm import assemble_file

    program = assemble_file("examples/echo.nasm")
    run = NVM(compile_program(program)).run(batch=2, record=True, inputs=[["a", "eof"], ["eof"]])
    expected = run_rvm(program, inputs=["a", "eof"]).trace
    assert run.first_divergence(0, expected) is None
    cases = [
        (lambda: run.first_divergence(2, expected), IndexError, "instance 2 of a batch of 2"),
        (lambda: run.first_divergence("0", expected), TypeError, "instance must be an int"),
        (lambda: run.first_divergence(0, "x"), TypeError, "expected must be a Trace"),
        (lambda: run.first_divergence(0, expected, float("nan")), ValueError, "atol must be"),
        (lambda: run.code_matrix("nope"), ValueError, "'nope' is not a register"),
        (lambda: run.decode_register("nope", 0), ValueError, "'nope' is not a register"),
        (lambda: run.decode_register("r0", 9), IndexError, "instance 9 of a batch of 2"),
        (lambda: run.weight("nope", 0), ValueError, "'nope' is not a connection"),
        (lambda: run.weight("count", 9), IndexError, "instance 9 of a batch of 2"),
        (lambda: run.result(0, plastic_memories="no"), TypeError, "plastic_memories must be"),
    ]
    for call, err, needle in cases:
        with pytest.raises(err, match=needle):
            call()


# `in op` picks what a round does: `up` recalls dec, `st` stores num under op in the
# plastic `seen`, `bad` recalls `bump`, which binds n0 only (a fault from n1 up), `fin` halts
DISPATCH = """\
.register op go up st bad fin nil
.register num n0 n1 n2 n3 nil
.register r0
.connection dec num num default nil
.memory dec n1 n0
.memory dec n2 n1
.memory dec n3 n2
.connection seen op num plastic
.connection bump num op
.memory bump n0 go
.mov r0 op jmp num
.register fin_sym fin
.register up_sym up
.register st_sym st
.register bad_sym bad
.program main main num=n3
main:
    in op
    mov jmp op
    cmp op fin_sym
    jeq done
    cmp op up_sym
    jeq doup
    cmp op st_sym
    jeq dost
    cmp op bad_sym
    jeq dobad
    jmp main
doup:
    recall dec
    jmp main
dost:
    store seen
    jmp main
dobad:
    recall bump
    jmp main
done:
    halt
"""


def test_a_faulted_instance_reports_the_memories_and_outputs_at_its_fault() -> None:
    """A5: a recorded run reported a faulted instance's registers at the fault (as the RVM)
    but the plastic memories and outputs the network went on to make after it: `bad` then
    `st` gave seen = {st: n3} and a second write of num where the RVM stopped at `bad`."""
    program = assemble(DISPATCH)
    nvm = NVM(compile_program(program))
    feeds = [["bad", "st", "fin"], ["up", "bad", "up", "st", "fin"], ["st", "up", "fin"]]
    run = nvm.run(batch=3, record=True, inputs=feeds, outputs=("num", "op"), max_ticks=150)
    for b, feed in enumerate(feeds):
        rvm = run_rvm(program, inputs=feed, outputs=("num", "op"), max_ticks=150)
        alone = nvm.run(record=True, inputs=feed, outputs=("num", "op"), max_ticks=150).result(0)
        for got in (run.result(b), alone):
            assert (got.ticks, got.outcome, got.final) == (rvm.ticks, rvm.outcome, rvm.final)
            assert got.memories == rvm.memories, (b, got.memories, rvm.memories)
            assert got.outputs == rvm.outputs
    assert run_rvm(program, inputs=feeds[0]).outcome == "fault"


def test_first_divergence_refuses_traces_of_different_registers() -> None:
    """A6: traces compared column by column whatever their registers: one lacking register
    y was called equal (None) to one that has it, and two programs declaring x and y in the
    other order parted at tick 2 "x: expected q, got p" where both hold x = q."""
    from neurovm.trace import first_divergence

    both = run_rvm(assemble(".register x p q\n.register y p q\nmain:\n    put x q\n    halt\n"))
    swapped = run_rvm(assemble(".register y p q\n.register x p q\nmain:\n    put x q\n    halt\n"))
    lacking = run_rvm(assemble(".register x p q\nmain:\n    put x q\n    halt\n"))
    assert first_divergence(both.trace, both.trace) is None
    for a, b, needle in ((both, lacking, "column 4: 'y' against nothing"),
                         (lacking, both, "column 4: nothing against 'y'"),
                         (both, swapped, "column 3: 'x' against 'y'")):
        with pytest.raises(ValueError, match=f"the traces hold different registers \\({needle}"):
            first_divergence(a.trace, b.trace)
    run = NVM(compile_program(assemble(".register x p q\nmain:\n    put x q\n    halt\n"))).run(
        batch=2, record=True)
    assert run.first_divergence(1, lacking.trace) is None
    with pytest.raises(ValueError, match="different registers"):
        run.first_divergence(1, both.trace)


def test_a_batch_s_first_divergence_names_a_gate_its_network_lacks() -> None:
    """A6: NVMRun.first_divergence against the trace of a program with the same registers
    but a connection this network lacks failed with a bare KeyError: 'f'."""
    same_registers = ".register x p q\n.connection f x x\n.memory f p q\nmain:\n    recall f\n    halt\n"
    expected = run_rvm(assemble(same_registers)).trace
    run = NVM(compile_program(assemble(".register x p q\nmain:\n    put x q\n    halt\n"))).run(
        batch=2, record=True)
    assert run.first_divergence(1, expected) == {
        "tick": 1, "register": "gts", "expected": ["f", "inc"], "got": ["inc", "put_x"]}


def test_a_symbol_an_instance_cannot_read_names_the_instance() -> None:
    """A7: one instance of a batch reading a symbol its register cannot hold stopped the
    whole batch with "input 'zz' for register 'r0' is not one of its symbols": which of the
    instances, and when, was not said."""
    from neurovm.asm import assemble_file
    from neurovm.errors import NeurovmError

    nvm = NVM(compile_program(assemble_file("examples/echo.nasm")))
    with pytest.raises(NeurovmError, match=r"^instance 2, tick 12: input 'zz' for register 'r0'"):
        nvm.run(batch=3, inputs=[["a", "eof"], ["b"], ["a", "zz"]])
    with pytest.raises(NeurovmError, match=r"^input 'zz' for register 'r0' is not one of its"):
        nvm.run(batch=1, inputs=["a", "zz"])  # one instance: as the RVM says it


def test_an_rvm_object_runs_once() -> None:
    """A8: RVM(...).run() a second time went on from where the first ended: a halted one
    returned ticks 20 with a trace of one row (trace.ticks 0); one stopped by max_ticks=10
    and run to 40 gave ticks 40 with a 31-row trace whose tick 0 was tick 10."""
    from neurovm.asm import assemble_file
    from neurovm.rvm import RVM

    program = assemble_file("examples/echo.nasm")
    machine = RVM(program, inputs=["a", "eof"])
    assert machine.run().ticks == 20
    with pytest.raises(ValueError, match=r"this RVM already ran \(halt at tick 20\): an RVM runs"):
        machine.run()
    machine = RVM(program, inputs=["a", "b", "eof"])
    assert machine.run(max_ticks=10).outcome == "limit"
    with pytest.raises(ValueError, match=r"already ran \(limit at tick 10\)"):
        machine.run(max_ticks=40)
    again = run_rvm(program, inputs=["a", "eof"])
    assert again.ticks == again.trace.ticks == 20
