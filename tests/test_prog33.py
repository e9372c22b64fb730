"""prog33: a held-out campaign of general programs on the NVM against the RVM (oracle: the
RVM's trace), at the default codecs and at random ones round the capacity rules' bounds."""

from __future__ import annotations

from pathlib import Path

import pytest

from neurovm.asm import assemble, assemble_file
from neurovm.nvm import compile_program
from neurovm.runner import run_program
from neurovm.trace import first_divergence, first_memory_divergence

pytestmark = pytest.mark.usefixtures("one_torch_thread")

DATA = Path(__file__).parent / "data" / "prog33"


def _many_symbols(n: int) -> str:
    syms = " ".join(f"s{i}" for i in range(n))
    return (f".register a {syms}\n.register b {syms}\n.connection f a a\n"
            ".memory f s0 s1\n.memory f s1 s2\n.memory f s2 s3\n"
            ".codec a random x16\n.codec b random x16\n"
            "put a s0 | put b s2\nrecall f\nrecall f\ncmp a b\njeq y\nhalt\ny:\nput a s5\nhalt\n")


# X1: the chain check's walk compared the whole [N, N] product of a self-recall table with
# its weights (torch.allclose) to choose the factored recall: for a register of many symbols
# and a table of three, most of the compile (600 symbols at x16: 40 s and 4.5 GB of memory
# for a 16-line program; 18 s and 2.3 GB with the probes)
def test_x1_the_walk_makes_no_full_comparison_of_a_tables_weights(monkeypatch):
    import warnings

    import torch

    big = []
    for name in ("allclose", "isclose"):
        real = getattr(torch, name)

        def spy(a, b, *args, _real=real, **kwargs):
            if a.dim() == 2 and min(a.shape) >= 256:
                big.append(tuple(a.shape))
            return _real(a, b, *args, **kwargs)

        monkeypatch.setattr(torch, name, spy)
    p = assemble(_many_symbols(40))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        compile_program(p)
    assert big == []
    monkeypatch.undo()
    rvm = run_program(p, "rvm", record=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nvm = run_program(p, "nvm", record=True)
    assert first_divergence(rvm.trace, nvm.trace) is None and rvm.final == nvm.final


def test_x1_the_probes_still_refuse_weights_off_the_keys_span():
    import torch

    from neurovm.nvm.cycle_rules import _table_recall

    p = assemble(_many_symbols(40))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        compiled = compile_program(p)
    cd = compiled.codecs["a"]
    keys = cd.patterns[[cd.index[k] for k in p.memories["f"]]]
    w = compiled.weights["f"].double()
    x = torch.randn(5, w.shape[1], generator=torch.Generator().manual_seed(3),
                    dtype=torch.float64)
    assert float((_table_recall(w, keys)(x) - x @ w.T).abs().max()) < 1e-9
    off = w.clone()
    off[7, 11] += 1e-6 * float(w.abs().max())  # one entry off the span
    recall = _table_recall(off, keys)
    assert "xk" not in recall.__code__.co_freevars
    assert torch.equal(recall(x), x @ off.T)


# regression guards: programs of the campaign that ran equal (Hadamard codes, the default)
@pytest.mark.parametrize("name, start, inputs", [
    ("p02_postfix", None, "d3 d4 plus d2 minus d5 plus end"), ("p04_mutual", "seven", None),
    ("p06_fsm", None, "a b a b b end"), ("p07_bubble", None, None), ("p08_bst", "low", None),
    ("p10_copy", None, None), ("p11_dispatch", None, None), ("p13_prv", None, None)])
def test_guard_programs_run_equal(name, start, inputs):
    p = assemble_file(DATA / f"{name}.nasm")
    args = {"start": start, "inputs": inputs.split() if inputs else None, "record": True}
    rvm, nvm = run_program(p, "rvm", **args), run_program(p, "nvm", **args)
    assert rvm.outcome == "halt" and (nvm.outcome, nvm.ticks) == (rvm.outcome, rvm.ticks)
    assert first_divergence(rvm.trace, nvm.trace) is None
    assert first_memory_divergence(rvm.memories, nvm.memories) is None
    assert nvm.final == rvm.final


# X2: a program name that is no string: a list was a bare "unhashable type: 'list'"
# TypeError, a number or bytes "no program named 5" (a NeurovmError, as for a misspelt name)
@pytest.mark.parametrize("name", [["main"], 5, b"main", ("main",), {"main": 1}])
def test_x2_a_program_name_must_be_a_string(name):
    from neurovm.nvm import NVM
    from neurovm.rvm import run_rvm

    p = assemble_file(DATA / "p08_bst.nasm")
    words = r"a program name must be a string or None, got "
    with pytest.raises(TypeError, match=words):
        run_rvm(p, start=name)
    with pytest.raises(TypeError, match=words):
        run_program(p, "nvm", start=name)
    with pytest.raises(TypeError, match=words):
        NVM(compile_program(p)).run(2, starts=["main", name])
    assert run_rvm(p, start="low").final["found"] == "yes"  # (names still work)


def test_x2_an_empty_program_name_is_refused_by_the_nvm_as_by_the_rvm():
    from neurovm.errors import NeurovmError
    from neurovm.nvm import NVM
    from neurovm.rvm import run_rvm

    p = assemble_file(DATA / "p08_bst.nasm")
    with pytest.raises(NeurovmError, match="no program named ''"):
        run_rvm(p, start="")
    nvm = NVM(compile_program(p))
    for starts, batch in (("", 1), (["main", ""], 2)):
        with pytest.raises(NeurovmError, match="no program named ''"):
            nvm.run(batch, starts=starts)  # (it ran `main`, 94 ticks)
    assert nvm.run(2, starts=["low", None]).result(0).ticks == run_rvm(p, start="low").ticks


# X3: a random layer's margin refusal or warning, and a chain that loses a symbol, said only
# "give it more neurons (.codec REGISTER random SIZE|xFACTOR)": now the size that works on
# that seed, found by building the program again (checked here: its warning is gone there)
def _capacity_messages(text: str, seed: int = 0) -> list[str]:
    import warnings

    from neurovm.nvm import CapacityError

    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        try:
            compile_program(assemble(text), seed=seed)
        except CapacityError as e:
            return [str(e)]
    return [str(w.message) for w in got]


@pytest.mark.parametrize("codec, words", [
    ("random 15", r"layer 'num' \(15 random neurons, 16 symbols\) is too small: connection 'dec'"),
    ("random x4", r"layer 'num' \(64 random neurons, 16 symbols\) loses symbol"),
])
def test_x3_the_hint_names_a_size_that_works(codec, words):
    import re

    text = (DATA / "p03_rec.nasm").read_text()
    said = [m for m in _capacity_messages(text + f".codec num {codec}\n") if re.search(words, m)]
    assert len(said) == 1 and "REGISTER" not in said[0]
    size = re.search(r"\(\.codec num random (x\d+): .* there, on seed 0\)$", said[0]).group(1)
    after = _capacity_messages(text + f".codec num random {size}\n")
    assert not [m for m in after if re.search(words.split(r" \(")[0] + r" .*(too small|loses)", m)]


def test_x3_two_symbols_drawn_one_code_name_a_size_too():
    text = ".register r x y nil\n.register q a b\n.codec r random 2\nput q b\nhalt\n"
    said = _capacity_messages(text, seed=2)
    assert len(said) == 1 and "'x' and 'y' drew the same random code" in said[0]
    assert said[0].endswith("give it more neurons (.codec r random x16: its symbols draw "
                            "distinct codes there, on seed 2)")
    assert _capacity_messages(text.replace("random 2", "random x16"), seed=2) == []


# X3: a `cmp` thin or wrong with random codes said "16 or more per symbol", also to
# registers already at 16 (200 symbols at x16: a thin margin); now the size that works
def test_x3_a_thin_comparison_names_a_size_that_works():
    text = (DATA / "p22_count.nasm").read_text().replace(".codec num random 24\n", "")
    said = [m for m in _capacity_messages(text + ".codec num random 96\n", seed=3)
            if "`cmp num nil`" in m]
    assert len(said) == 1 and said[0].endswith(
        "give the compared registers more neurons (.codec num random x16: every `cmp` "
        "answers with a margin of 0.5 or more there, on seed 3) or Hadamard codes")
    after = _capacity_messages(text + ".codec num random x16\n", seed=3)
    assert not [m for m in after if "`cmp num nil`" in m]


def test_x3_no_size_found_asks_for_more_than_the_layer_has(monkeypatch):
    from neurovm.nvm import suggest

    monkeypatch.setattr(suggest, "MAX_NEURONS", 0)  # (no layer rebuilt: the form)
    said = [m for m in _capacity_messages(_many_symbols(200)) if "`cmp a b`" in m
            and "thin margin" in m]
    assert len(said) == 1
    assert "(.codec REGISTER random SIZE|xFACTOR, more than 16 per symbol)" in said[0]


# X4: compile_program(memories=...) with random codes: the capacity checks recalled the
# program's own pairs from weights that held the given ones, so a key given another value
# was refused as "layer 'k' (192 random neurons, 3 symbols) is too small" (and X3's hint
# named a size that passed only because the rebuild left the given memories out)
TABLE = """.register k a b c
.register v p q r
.connection f k v
.memory f a p
.memory f b q
.memory f c r
.codec k random x64
.codec v random x64
put k b
recall f
halt
"""


def test_x4_given_memories_are_what_the_capacity_check_reads():
    from neurovm.nvm import NVM, CapacityError
    from neurovm.rvm import run_rvm

    p = assemble(TABLE)
    for given in ({"f": {"b": "r"}}, {"f": {"b": "q", "a": "r"}}):
        res = NVM(compile_program(p, memories=given)).run(1, watch=True).result(0)
        assert res.final["v"] == run_rvm(p, memories=given).final["v"] == given["f"]["b"]
    with pytest.raises(CapacityError, match="layer 'k' .* too small: connection 'f'"):
        compile_program(assemble(TABLE.replace("random x64", "random 1", 1)),
                        memories={"f": {"b": "r"}})


def test_x4_a_batch_of_arrays_given_as_memories_runs_equal_at_x64():
    import torch

    from neurovm.nvm import NVM
    from neurovm.rvm import run_rvm

    text = (DATA / "p07_bubble.nasm").read_text() + "".join(
        f".codec {r} random x64\n" for r in ("ix", "jx", "x", "y", "w", "flag"))
    p = assemble(text)
    arrays = [["v4", "v3", "v2", "v1", "v0"], ["v2", "v2", "v1", "v1", "v0"]]
    given = [{"arr": {f"i{k}": v for k, v in enumerate(a)}} for a in arrays]
    stacked = torch.stack([compile_program(p, memories=m).weights["arr"] for m in given])
    run = NVM(compile_program(p)).run(2, weights={"arr": stacked}, record=True)
    for i, m in enumerate(given):
        rvm = run_rvm(p, memories=m, trace=True)
        assert first_divergence(rvm.trace, run.trace(i)) is None
        assert run.result(i).memories["arr"] == rvm.memories["arr"]


# X3: the mixed-chain warning said "give both 16 or more per symbol (.codec REGISTER random
# x16)", also where the chain runs from a register into itself: now the registers by name
@pytest.mark.parametrize("name, regs, said", [
    ("p01_rev", ("val", "prev", "cur", "nx", "head", "seen", "cnt"),
     ("give 'cur' and 'prev' 16 or more per symbol (.codec cur random x16, .codec prev "
      "random x16)")),
    ("p03_rec", ("num", "acc", "r0"), "give 'num' 16 or more per symbol (.codec num random x16)"),
])
def test_x3_a_mixed_chain_names_its_registers(name, regs, said):
    text = (DATA / f"{name}.nasm").read_text()
    got = [m for m in _capacity_messages(text + "".join(f".codec {r} random x8\n" for r in regs))
           if "takes patterns recalled from random codes" in m]
    assert len(got) == 1 and got[0].endswith(said)


# X5 (on landing): a cycle of movs and fixed tables through a random register and Hadamard
# ones had no word (the README's known gap "a cycle through a Hadamard register"): with only
# one register random, prog33's rotation parted at x8 with exit 0 (`b = s`, the RVM `p`), the
# bubble sort at x8-x12 and Hanoi at x4 faulted, and a random register swapped thirty times
# with a Hadamard one parted on 6 of 24 seeds at x16, 5 of 24 at x32, none at x64. The cycle
# rule now follows Hadamard registers too: a warning under 64 random neurons per symbol.
SWAP_HADAMARD = (".register r0 s0 s1\n.register r1 s0 s1\n.codec r0 random {f}\n.mov r0 r1\n"
                 "main:\n    put r0 s0 | put r1 s1\n" + "    mov r0 r1 | mov r1 r0\n" * 30
                 + "    halt\n")


def _with_codec(name: str, reg: str, factor: str) -> str:
    text = (DATA / f"{name}.nasm").read_text()
    return text.replace("main:", f".codec {reg} random {factor}\nmain:", 1)


@pytest.mark.parametrize("text, cycle, through", [
    (SWAP_HADAMARD.format(f="x32"), "'r0' go round r0 -> r1 -> r0", "register 'r1'"),
    (_with_codec("p12_rotate", "a", "x8"), "'a' go round a -> b -> a", "register 'b'"),
    (_with_codec("p07_bubble", "y", "x12"), "'y' go round y -> x -> y", "register 'x'"),
    (_with_codec("p14_hanoi", "from", "x4"), "'from' go round from -> t -> via -> from",
     "registers 't', 'via'")])
def test_x5_a_cycle_through_hadamard_registers_warns(text, cycle, through):
    said = [m for m in _capacity_messages(text) if "go round" in m]
    assert len(said) == 1, said
    assert f"the patterns of {cycle}" in said[0]
    assert f"through the Hadamard {through})" in said[0]
    assert f"(.codec {cycle.split(chr(39))[1]} random x64)" in said[0]


@pytest.mark.parametrize("seed", [0, 1])
def test_x5_at_64_per_symbol_the_cycles_have_no_word_and_run_equal(seed):
    import warnings

    from neurovm.nvm.capacity import CapacityWarning

    for text in (SWAP_HADAMARD.format(f="x64"), _with_codec("p12_rotate", "a", "x64"),
                 _with_codec("p14_hanoi", "from", "x64")):
        p = assemble(text)
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            rvm, nvm = run_program(p, "rvm"), run_program(p, "nvm", seed=seed)
        assert rvm.outcome == "halt" and (nvm.outcome, nvm.ticks) == (rvm.outcome, rvm.ticks)
        assert nvm.final == rvm.final
