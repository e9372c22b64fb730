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
