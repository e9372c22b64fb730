"""api35: the Python library as a notebook or script uses it. Bad arguments are refused by
name (ValueError, TypeError or NeurovmError, one line), not failed on inside numpy, torch or
Python, and never taken into a silently wrong result; valid ones of other array kinds give
the answer the plain kind gives (checked against the RVM or a hand computation)."""

from __future__ import annotations

import numpy as np
import pytest

from clihelp import ROOT


@pytest.fixture(scope="module")
def echo():
    from neurovm.asm import assemble_file

    return assemble_file(str(ROOT / "examples" / "echo.nasm"))


# ------------------------------------------------------------------ X1: array input sources
# `inputs=np.array(["a", "b", "eof"])` failed in every machine with numpy's "The truth value
# of an array with more than one element is ambiguous" (InputStream's `source or ()`); a
# row of a 2-D array failed the same way in the symbol check, and a list among run_program's
# inputs was "unhashable type: 'list'". The RVM also kept numpy's str_ in its state.


def test_a_numpy_array_of_symbols_is_an_input_source_as_its_list(echo) -> None:
    from neurovm.nvm import NVM, compile_program
    from neurovm.runner import run_program
    from neurovm.rvm import run_rvm

    symbols = ["a", "b", "eof"]
    ref = run_rvm(echo, inputs=symbols)
    got = run_rvm(echo, inputs=np.array(symbols))
    assert got.final == ref.final and got.trace == ref.trace
    assert type(got.final["__in"]) is str and ref.final["out"] == "b"
    nvm = NVM(compile_program(echo))
    run = nvm.run(1, inputs=np.array(symbols), record=True).result(0)
    assert run.trace == ref.trace and run.final == ref.final
    two = nvm.run(2, inputs=np.array([["a", "eof"], ["b", "eof"]]))
    assert [two.result(i).final["out"] for i in range(2)] == ["a", "b"]
    for machine in ("rvm", "nvm"):
        assert run_program(echo, machine, inputs=np.array(symbols)).final == ref.final


def test_an_input_that_is_no_symbol_is_refused_by_name(echo) -> None:
    from neurovm.errors import NeurovmError
    from neurovm.nvm import NVM, compile_program
    from neurovm.runner import run_program
    from neurovm.rvm import run_rvm

    nvm = NVM(compile_program(echo))
    calls = [lambda: run_rvm(echo, inputs=np.array([["a", "b"]])),
             lambda: nvm.run(1, inputs=np.array([["a", "b"]])),
             lambda: run_program(echo, "rvm", inputs=[["a"]]),
             lambda: run_program(echo, "nvm", inputs=[["a"], "eof"])]
    for call in calls:
        with pytest.raises(NeurovmError, match=r"^input .*\['a'.* (is not one of its symbols"
                                               r"|is not a symbol of r0)"):
            call()
