"""Compilation in closed form equals the fast store-erase rule applied step by step.

Oracle: ``compile_program(..., sequential=True)`` and ``compile_memory(..., sequential=True)``
store one association at a time, exactly as eq. 4 reads; the closed form (one product, or a
Walsh–Hadamard transform, per connection) must give the same weights to rounding.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from neurovm.asm import assemble, assemble_file
from neurovm.blocks.machine import problem_memories, restack_program
from neurovm.blocks.problem import sample_problem
from neurovm.nvm import NVM, Codec, compile_program, hadamard
from neurovm.nvm.closed_form import fwht_, stored_weights
from neurovm.nvm.compile_bench import compile_figure, straight_line_source
from strategies import programs

pytestmark = pytest.mark.usefixtures("one_torch_thread")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def assert_same_weights(a, b, atol: float = 1e-12) -> None:
    assert a.weights.keys() == b.weights.keys()
    for k in a.weights:
        assert torch.allclose(a.weights[k], b.weights[k], atol=atol, rtol=0), k
    assert torch.allclose(a.exe, b.exe, atol=atol, rtol=0)


@pytest.mark.parametrize("n", [1, 2, 32, 64, 256])
def test_fwht_is_a_product_with_the_sylvester_matrix(n: int) -> None:
    x = torch.randn(5, n, dtype=torch.float64, generator=torch.Generator().manual_seed(n))
    want = x @ torch.from_numpy(hadamard(n))
    assert torch.allclose(fwht_(x.clone()), want, atol=1e-9)


def test_restack_compiles_to_the_sequential_weights() -> None:
    p = restack_program(7, 3)
    assert_same_weights(compile_program(p, seed=5), compile_program(p, seed=5, sequential=True))


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.nasm")))
def test_examples_compile_to_the_sequential_weights(name: str) -> None:
    p = assemble_file(EXAMPLES / name)
    assert_same_weights(compile_program(p, seed=1), compile_program(p, seed=1, sequential=True))


def test_long_program_uses_the_transform_and_still_agrees() -> None:
    p = assemble(straight_line_source(300), "straight.nasm")  # inc, exe, put: hundreds of keys
    assert_same_weights(compile_program(p), compile_program(p, sequential=True), atol=1e-11)


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(gen=programs(), seed=st.integers(0, 1000))
def test_random_programs_compile_to_the_sequential_weights(gen, seed: int) -> None:
    p = assemble(gen.text, "gen.nasm")
    assert_same_weights(compile_program(p, seed=seed), compile_program(p, seed=seed, sequential=True))


def test_problem_memories_on_top_of_compiled_weights() -> None:
    """compile_memory from a non-zero base: the keys' old values are erased, others kept."""
    p = restack_program(7, 3)
    c = compile_program(p, seed=2)
    prob = sample_problem(np.random.default_rng(3), 5, 7)
    for conn, pairs in problem_memories(prob).items():
        fast = c.compile_memory(conn, pairs)
        slow = c.compile_memory(conn, pairs, sequential=True)
        assert torch.allclose(fast, slow, atol=1e-12, rtol=0), conn
        assert c.decode_memory(conn, fast) == c.decode_memory(conn, slow)


@pytest.mark.parametrize("kind", ["hadamard", "random"])
@pytest.mark.parametrize("k", [3, 200])  # the product path and the transform path
def test_stored_weights_over_a_base_by_hand(k: int, kind: str) -> None:
    """Random keys take the low-rank path (the Gram matrix of the keys, one product at the
    end); a repeated key must be overwritten as the rule does it, step by step."""
    keys = Codec(tuple(f"k{i}" for i in range(256)), 256, np.random.default_rng(0), kind=kind)
    vals = Codec(tuple(f"v{i}" for i in range(8)), None, np.random.default_rng(1))
    rng = np.random.default_rng(k)
    base = torch.from_numpy(rng.standard_normal((vals.size, keys.size)))
    key_idx = rng.permutation(256)[:k]
    if kind == "random":
        key_idx[-1] = key_idx[0]  # stored again, later, with another value
    val_idx = rng.integers(0, 8, size=k)
    w = base.clone()
    for a, b in zip(key_idx, val_idx):
        x, y = torch.from_numpy(keys.patterns[a]), torch.from_numpy(vals.patterns[b])
        w = w + torch.outer(y - w @ x, x) / keys.size
    got = stored_weights(keys, key_idx, vals.patterns, val_idx, base)
    assert torch.allclose(got, w, atol=1e-10)


def test_compile_figure_reports_time_and_memory() -> None:
    fig = compile_figure(200)
    assert fig["addresses"] == 200 and fig["ipt_neurons"] == 256
    assert fig["held_bytes"] <= fig["estimated_bytes"]
    assert fig["compile_s"] >= 0 and fig["max_rss_bytes"] > 0


# ---------------------------------------------------------------------- random codes


RANDOM = """
.register num n0 n1 n2 n3 n4 n5 n6 n7 nil
.codec num random {size}
.connection succ num num default nil
.memory succ n0 n1
.memory succ n1 n2
.memory succ n2 n3
.memory succ n3 n4
main:
    put num n0
    recall succ
    recall succ
    recall succ
"""


def test_random_codec_sizes_and_patterns() -> None:
    p = assemble(RANDOM.format(size="x8"), "r.nasm")
    assert p.register("num").code == "random" and p.register("num").size == 72  # 8 x 9
    c = compile_program(p)
    cd = c.codecs["num"]
    assert cd.kind == "random" and not cd.orthogonal and cd.patterns.shape == (9, 72)
    assert set(np.unique(cd.patterns)) == {-1.0, 1.0}
    assert assemble(RANDOM.format(size="100"), "r.nasm").register("num").size == 100


def test_small_random_layer_warns_or_is_refused_by_its_margin() -> None:
    from neurovm.nvm.capacity import (
        CapacityError,
        CapacityWarning,
        check_capacity,
        pattern_crosstalk,
        recall_margins,
    )

    # x2: every clean key still recalls its own value, with a thin margin: a warning
    with pytest.warns(CapacityWarning, match=r"layer 'num' \(18 random neurons, 9 symbols\) "
                      r"is too small: connection 'succ' recalls key '\w+' with decoding margin 0\.17"):
        thin = compile_program(assemble(RANDOM.format(size="x2"), "r.nasm"), seed=0)
    assert 0 < recall_margins(thin, "succ")[0] < 0.5
    # x1: a stored association recalls the wrong symbol from its own clean key: refused
    tiny = assemble(RANDOM.format(size="x1"), "r.nasm")
    with pytest.raises(CapacityError, match=r"layer 'num' \(9 random neurons, 9 symbols\) is too "
                       r"small: .* margin -0\.82 \(a wrong symbol or none\)"):  # (cap32 X1:
        # 'n4' recalls none, at 0.5 - 0.82 = -0.32; -0.57 was another key's wrong symbol)
        compile_program(tiny, seed=0)
    with pytest.warns(CapacityWarning, match="a wrong symbol or none"):  # asked only to warn
        broken = compile_program(tiny, seed=0, strict_capacity=False)
    margin, key = recall_margins(broken, "succ")
    num = broken.codecs["num"]
    recalled = torch.tanh(broken.weights["succ"] @ torch.from_numpy(num.encode(key))) / np.tanh(1)
    assert margin <= 0 and num.decode(recalled.numpy())[0] != tiny.memories["succ"][key]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a roomy layer: no warning at all
        big = compile_program(assemble(RANDOM.format(size="x64"), "r.nasm"), seed=0)
    margins = check_capacity(big)
    assert margins["succ"] > 0.5 and pattern_crosstalk(big.codecs["num"]) < 0.5
    assert pattern_crosstalk(big.codecs["ipt"]) == 0.0  # Hadamard: exactly orthogonal


def chain_program(symbols: int, factor: int) -> str:
    """A chain of ``symbols`` walked by self-recall, in random codes of ``factor`` neurons
    per symbol."""
    names = [f"w{i}" for i in range(symbols)]
    return (f".register x {' '.join(names)} nil\n.codec x random x{factor}\n"
            ".connection nxt x x default nil\n"
            + "".join(f".memory nxt {a} {b}\n" for a, b in itertools.pairwise(names))
            + f"main:\n    put x w0\nloop:\n    recall nxt\n    cmp x {names[-1]}\n"
            "    jne loop\n    halt\n")


def test_a_chain_of_recalls_that_loses_its_symbol_warns() -> None:
    """Every clean recall of the x8 chain decodes with a margin above 0.5, but a recalled
    pattern is no clean code, and used as the next key its crosstalk compounds: the check
    follows the chain and warns where a symbol is lost; the oracle is the network itself,
    whose trace parts from the RVM's (tests/test_nvm_vs_rvm.py: CHAIN40, the same program).
    At x16 the chain holds, and nothing warns."""
    import warnings

    from neurovm.nvm.capacity import CapacityWarning, chained_recalls, recall_margins
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    p = assemble(chain_program(40, 8), "chain.nasm")
    with pytest.warns(CapacityWarning, match=r"layer 'x' \(328 random neurons, 41 symbols\) "
                      r"loses symbol 'w\d+' after \d+ recalls in a row"):
        c = compile_program(p, seed=0)
    assert recall_margins(c, "nxt")[0] > 0.5  # the clean-key check alone sees nothing
    sim, layer, _, depth = chained_recalls(c)
    assert layer == "x" and sim <= 0.5 and depth > 1
    run = NVM(c).run(1, record=True)
    assert first_divergence(run_rvm(p, trace=True).trace, run.trace(0)) is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        roomy = compile_program(assemble(chain_program(40, 16), "chain.nasm"), seed=0)
    assert chained_recalls(roomy) is None


def _countdown_program(factor: str, start: int, n: int = 100) -> str:
    """b counts down from v{start} by a self-recall table (random codes) until `cmp b zero`
    (a Hadamard register holding v0) says eq."""
    syms = " ".join(f"v{i}" for i in range(n)) + " nil"
    return (f".register b {syms}\n.register zero v0\n.connection pred b b default nil\n"
            + "".join(f".memory pred v{i + 1} v{i}\n" for i in range(n - 1))
            + f".codec b random {factor}\n.program main main b=v{start}\n"
            "main:\n    cmp b zero\n    jeq done\n    recall pred\n    jmp main\ndone:\n"
            "    halt\n")


def test_cmp_after_a_chain_of_recalls_is_checked_on_the_drifted_patterns() -> None:
    """valid15 A1: at x12 the keys of clean codes compare right, but b reaches v0 by recalls,
    and the pattern they leave is not v0's code: the NVM answered ne and looped with no
    warning. The check now replays each comparison with the chains' worst patterns too and
    warns (not refuses: a run that starts at v0 never meets the drift). Against the oracle,
    the RVM, on six seeds: a drifted margin at or below 0 is a run that parts, one of 0.5 or
    more a run equal with no word; with Hadamard codes for b nothing is said and all is equal."""
    import warnings

    from neurovm.nvm.capacity import CapacityWarning, drifted_patterns
    from neurovm.nvm.compare_check import compare_margin
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    program = assemble(_countdown_program("x12", 40, 60), "count.nasm")
    ref = run_rvm(program)
    assert ref.outcome == "halt" and ref.final["b"] == "v0"
    seen = set()
    for seed in range(6):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            compiled = compile_program(program, seed=seed)
        said = [str(w.message) for w in caught if issubclass(w.category, CapacityWarning)
                and "`cmp b zero`" in str(w.message)]
        assert compare_margin(compiled)[0] > 0  # the clean codes alone: a right answer
        margin = compare_margin(compiled, drifted_patterns(compiled))[0]
        run = NVM(compiled).run(1, record=True, max_ticks=2000).result(0)
        equal = first_divergence(ref.trace, run.trace) is None
        if margin <= 0:
            assert not equal and said and "after a chain of recalls" in said[0], (seed, margin)
            seen.add("parts")
        elif margin >= 0.5:
            assert equal and not said, (seed, margin)
            seen.add("clean")
        else:
            assert said, (seed, margin)
    assert seen == {"parts", "clean"}
    plain = assemble(_countdown_program("x12", 40, 60).replace(".codec b random x12\n", ""),
                     "h.nasm")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning at all
        clean = compile_program(plain, seed=0)
    assert first_divergence(run_rvm(plain).trace,
                            NVM(clean).run(1, record=True).result(0).trace) is None


def test_random_codes_compile_step_by_step() -> None:
    """Keys that are not orthogonal: the closed form does not apply; both paths are the rule."""
    p = assemble(RANDOM.format(size="x16"), "r.nasm")
    assert_same_weights(compile_program(p, seed=4), compile_program(p, seed=4, sequential=True))


def _all_pairs_program(factor: str) -> str:
    """Every pair of 6 symbols compared by `cmp c d` (random codes on both), counting the
    equal answers in `hits`: the RVM ends at k6."""
    syms = ["a", "b", "c", "d", "e", "f"]
    pairs = list(itertools.product(syms, syms))
    text = (f".codec c random {factor}\n.codec d random {factor}\n"
            f".register c {' '.join(syms)}\n.register d {' '.join(syms)}\n"
            f".register hits {' '.join(f'k{i}' for i in range(len(pairs) + 1))}\n"
            ".connection inc_h hits hits\n"
            + "".join(f".memory inc_h k{i} k{i + 1}\n" for i in range(len(pairs)))
            + ".program main main hits=k0\nmain:\n")
    for i, (x, y) in enumerate(pairs):
        text += f"    put c {x} | put d {y}\n    cmp c d\n    jne s{i}\n    recall inc_h\ns{i}:\n"
    return text + "    halt\n"


def test_cmp_with_random_codes_is_checked_against_what_the_network_answers() -> None:
    """The comparison check (nvm.compare_check) against the oracle, the RVM: a site whose
    replayed answer is wrong (margin <= 0) is refused, and the network does answer wrongly
    there; a margin of 0.5 or more runs equal to the RVM with no warning; between, a
    warning. Seeds of 5, 6 and 16 neurons per symbol."""
    import warnings

    from neurovm.nvm.capacity import CapacityError, CapacityWarning
    from neurovm.nvm.compare_check import compare_margin
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    seen = set()
    for factor, seeds in (("x5", range(6)), ("x6", range(6)), ("x16", range(3))):
        program = assemble(_all_pairs_program(factor), "pairs.nasm")
        ref = run_rvm(program)
        assert ref.final["hits"] == "k6"
        for seed in seeds:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                loose = compile_program(program, seed=seed, strict_capacity=False)
            margin = compare_margin(loose)[0]
            run = NVM(loose).run(1, record=True).result(0)
            equal = first_divergence(ref.trace, run.trace) is None
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                if margin <= 0:
                    with pytest.raises(CapacityError, match="`cmp c d` with random codes"):
                        compile_program(program, seed=seed)
                else:
                    compile_program(program, seed=seed)
            said = [w for w in caught if issubclass(w.category, CapacityWarning)
                    and "`cmp c d`" in str(w.message)]
            if margin <= 0:
                assert not equal, (factor, seed, margin)  # the refusal is a real failure
                seen.add("refused")
            elif margin >= 0.5:
                assert equal and not said, (factor, seed, margin)
                seen.add("clean")
            else:
                assert said, (factor, seed, margin)
                seen.add("warned")
    assert seen == {"refused", "clean", "warned"}


def _walk_to(factor: str) -> str:
    """t walks d0, d1, ... by a self-recall table until `cmp t y` (y random too) says eq."""
    syms = " ".join(f"d{i}" for i in range(10)) + " nil"
    return (f".register t {syms}\n.register y {syms}\n.connection succ t t default nil\n"
            + "".join(f".memory succ d{i} d{i + 1}\n" for i in range(9))
            + f".codec t random {factor}\n.codec y random {factor}\n"
            "main:\n    put y d7 | put t d0\nloop:\n    cmp t y\n    jeq done\n    recall succ\n"
            "    jmp loop\ndone:\n    halt\n")


def test_cmp_of_two_random_registers_one_walked_warns_under_32_per_symbol() -> None:
    """valid17 A1: a search tree compared a walked t with y (`cmp t y`, both random) on one
    table again and again; at 16 per symbol one seed of 12 faulted with no warning (the
    replay starts from W(0) each time). Under 32 per symbol such a site warns now; at 32
    it does not, and the runs equal the RVM's."""
    import warnings

    from neurovm.nvm.capacity import CapacityWarning
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    with pytest.warns(CapacityWarning, match=r"`cmp t y` compares 't', which a chain of recalls "
                      r"walks, at 16 random neurons per symbol.*x32"):
        compile_program(assemble(_walk_to("x16"), "walk.nasm"), seed=0)
    program = assemble(_walk_to("x32"), "walk.nasm")
    ref = run_rvm(program)
    assert ref.outcome == "halt" and ref.final["t"] == "d7"
    for seed in range(3):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            compiled = compile_program(program, seed=seed)
        assert first_divergence(ref.trace, NVM(compiled).run(1, record=True).result(0).trace) is None


def test_cmp_of_a_register_a_mov_fills_from_random_recalls_warns_under_32_per_symbol() -> None:
    """valid19 A1: `recall pick` into t, `mov u t`, `cmp u y` (all random, x16): a `mov`
    carries the recalled pattern to the comparison, and 5 seeds of 16 faulted with no word.
    The rule now follows `mov` chains (t -> u -> v); at 32 per symbol nothing warns and the
    runs equal the RVM's."""
    import warnings

    from neurovm.nvm.capacity import CapacityWarning
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    syms = " ".join(f"d{i}" for i in range(10)) + " nil"

    def text(factor: str) -> str:
        return ("".join(f".register {r} {syms}\n" for r in "stuvy")
                + ".connection pick s t default nil\n.mov u t\n.mov v u\n"
                + "".join(f".memory pick d{i} d{i + 1}\n" for i in range(9))
                + "".join(f".codec {r} random {factor}\n" for r in "stuvy")
                + "main:\n    put s d3 | put y d4\n    recall pick\n    mov u t\n    mov v u\n"
                "    cmp v y\n    jeq yes\n    halt\nyes:\n    put s d0\n    halt\n")

    with pytest.warns(CapacityWarning, match=r"`cmp v y` compares 'v', which a `mov` fills from "
                      r"patterns recalled from 's', at 16 random neurons per symbol"):
        compile_program(assemble(text("x16"), "pick.nasm"), seed=0)
    hadamard_y = text("x16").replace(".codec y random x16\n", "")  # (valid19 A1: w Hadamard
    with pytest.warns(CapacityWarning, match=r"`cmp v y` compares 'v', which a `mov` fills"):
        compile_program(assemble(hadamard_y, "pick.nasm"), seed=0)  # answered wrongly, exit 0)
    program = assemble(text("x32"), "pick.nasm")
    ref = run_rvm(program)
    assert ref.final["s"] == "d0" and ref.final["v"] == "d4"
    for seed in range(3):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            compiled = compile_program(program, seed=seed)
        assert first_divergence(ref.trace, NVM(compiled).run(1, record=True).result(0).trace) is None


def test_a_hadamard_register_random_recalls_write_and_cmp_compares_warns_under_16() -> None:
    """valid19 A3: x random -> `recall f` -> y Hadamard -> `cmp y w`: at x4 and x8 the NVM
    faulted or took an extra gate with no word (the chain warning looked only at random
    middle registers). Under 16 per symbol of x it warns now, naming x; at 16 nothing warns
    and the runs equal the RVM's."""
    import warnings

    from neurovm.nvm.capacity import CapacityWarning
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    syms = " ".join(f"d{i}" for i in range(10)) + " nil"

    def text(factor: str) -> str:
        return (f".register x {syms}\n.register y {syms}\n.register w {syms}\n"
                ".connection f x y default nil\n"
                + "".join(f".memory f d{i} d{(i + 3) % 10}\n" for i in range(10))
                + f".codec x random {factor}\nmain:\n    put x d2 | put w d4\n    recall f\n"
                "    cmp y w\n    jne no\n    put w d0\n    halt\nno:\n    put w d9\n    halt\n")

    with pytest.warns(CapacityWarning, match=r"'y' takes patterns recalled from random codes of "
                      r"'x' \('f'\) and keys a `cmp` with them, at 8 random neurons per symbol.*"
                      r"give 'x' 16 or more per symbol \(\.codec x random x16\)"):
        compile_program(assemble(text("x8"), "up.nasm"), seed=0)
    program = assemble(text("x16"), "up.nasm")
    ref = run_rvm(program)
    assert ref.final["y"] == "d5" and ref.final["w"] == "d9"
    for seed in range(3):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            compiled = compile_program(program, seed=seed)
        assert first_divergence(ref.trace, NVM(compiled).run(1, record=True).result(0).trace) is None


def test_cmp_of_a_register_random_recalls_write_warns_under_32_per_symbol() -> None:
    """valid18 A4: `cmp r2 r5`, r5 written by a recall from r6's random codes (no self-recall
    chain): at 16 per symbol seed 1 faulted with no warning. Such a site warns under 32 now;
    at 32 it does not, and the runs equal the RVM's."""
    import warnings

    from neurovm.nvm.capacity import CapacityWarning
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    syms = " ".join(f"d{i}" for i in range(10)) + " nil"

    def text(factor: str) -> str:
        return (f".register s {syms}\n.register t {syms}\n.register y {syms}\n"
                ".connection pick s t default nil\n"
                + "".join(f".memory pick d{i} d{i + 1}\n" for i in range(9))
                + "".join(f".codec {r} random {factor}\n" for r in "sty")
                + "main:\n    put s d3 | put y d4\n    recall pick\n    cmp t y\n    jeq yes\n"
                "    halt\nyes:\n    put s d0\n    halt\n")

    with pytest.warns(CapacityWarning, match=r"`cmp t y` compares 't', which recalls from random "
                      r"codes of 's' write, at 16 random neurons per symbol"):
        compile_program(assemble(text("x16"), "pick.nasm"), seed=0)
    program = assemble(text("x32"), "pick.nasm")
    ref = run_rvm(program)
    assert ref.final["s"] == "d0"
    for seed in range(3):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            compiled = compile_program(program, seed=seed)
        assert first_divergence(ref.trace, NVM(compiled).run(1, record=True).result(0).trace) is None
