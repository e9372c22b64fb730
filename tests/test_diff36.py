"""diff36: held-out differential checks of the NVM against the RVM (programs of a generator
of its own, not tests/strategies.py), each family's smallest program, the RVM or the
README's rule the oracle."""

from __future__ import annotations

import pytest

from neurovm.asm import assemble
from neurovm.nvm import NVM, compile_program
from neurovm.runner import run_program
from neurovm.rvm import run_rvm

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# X1: `pop r0` with no r0 pushed faults at tick 3 (RVM); the NVM runs on past it, and its
# input runs dry at the `in` of tick 4, after the fault
POP_THEN_DRY = """\
.register r0 a b
.register r1 a b
main:
    push r1
    pop r0
    in r1
    ret
"""


def fault_tick(message: str) -> int:
    assert message.startswith("tick "), message
    return int(message.split(":")[0].split()[1])


@pytest.mark.parametrize("how", ["run_program recorded", "NVM.run recorded", "batch of 2"])
def test_a_recorded_fault_is_not_named_after_an_input_that_ran_dry_later(how: str) -> None:
    """X1: a recorded NVM run (``--machine both``, ``--trace``, a batch) that faulted at tick
    3 said "fault after 3 ticks (tick 4: no input left for 'r1')": the input had run dry at
    a tick after the fault, which the RVM never reaches. The message names the fault's tick,
    as the unrecorded run and the RVM do."""
    program = assemble(POP_THEN_DRY)
    rvm = run_rvm(program, inputs=[])
    assert rvm.outcome == "fault" and "pop r0" in rvm.message
    plain = run_program(program, "nvm", inputs=[])
    assert (plain.outcome, plain.ticks) == (rvm.outcome, rvm.ticks)
    if how == "run_program recorded":
        results = [run_program(program, "nvm", inputs=[], record=True)]
    elif how == "NVM.run recorded":
        results = [NVM(compile_program(program)).run(1, record=True, inputs=[]).result(0)]
    else:
        run = NVM(compile_program(program)).run(2, record=True, inputs=[[], []])
        results = [run.result(0), run.result(1)]
    for got in results:
        assert (got.outcome, got.ticks) == (rvm.outcome, rvm.ticks)
        assert fault_tick(got.message) == fault_tick(rvm.message) == rvm.ticks, got.message
        assert "no input left" not in got.message
        assert got.message == plain.message


def wide_real_table(n_symbols: int, big: float) -> str:
    """A real table of ``n_symbols`` Hadamard keys holding ``big`` beside 0.1 (the
    README's "a 1e4 beside a 0.1"), every key recalled once."""
    syms = [f"s{i}" for i in range(n_symbols)]
    text = (".register r " + " ".join(syms) + "\n.real v 2\n"
            ".connection t r v default [0.1, -0.3]\n"
            f".memory t s0 [{big}, 0.1]\n.memory t s2 [-{big / 3}, 7]\nmain:\n")
    return text + "".join(f"    put r {s}\n    recall t\n" for s in syms)


@pytest.mark.parametrize(("n_symbols", "big"), [(16, 30000.0), (16, 10000.0), (9, 5000.0)])
def test_a_real_table_float32_cannot_hold_is_refused_not_run_off(n_symbols: int,
                                                                 big: float) -> None:
    """X2: the float32 check of a real table recalled every key in one product, which
    rounds otherwise than a run's recall of its one key: at 16 symbols [3e4, 0.1] beside
    [0.1, -0.3] passed (1e-4) and the run recalled 0.1 as 0.0992 (exit 0, --machine both
    exit 1). The README: a table the run's dtype cannot hold to 1e-4 is refused; a network
    that compiles runs equal to the RVM."""
    from neurovm.errors import NeurovmError
    from neurovm.trace import first_divergence

    program = assemble(wide_real_table(n_symbols, big))
    rvm = run_program(program, "rvm", record=True)
    assert rvm.outcome == "halt"
    wide = run_program(program, "nvm", record=True, dtype="float64")  # the same keys, exact
    assert first_divergence(rvm.trace, wide.trace) is None
    try:
        nvm = run_program(program, "nvm", record=True)
    except NeurovmError as e:
        assert "--dtype float64" in str(e)
    else:
        assert first_divergence(rvm.trace, nvm.trace) is None
