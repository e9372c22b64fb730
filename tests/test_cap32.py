"""cap32: a held-out campaign on the capacity rules and the codecs (oracle: the RVM)."""

from __future__ import annotations

import re

import pytest

from neurovm.asm import assemble
from neurovm.nvm import NVM, CapacityError, compile_program
from neurovm.rvm import run_rvm

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _table(keys: int, neurons: int, values: list[str], value_neurons: int, put: str) -> str:
    lines = [".register k " + " ".join(f"k{i}" for i in range(keys)),
             ".register v " + " ".join(values), ".connection f k v"]
    lines += [f".memory f k{i} {values[i % len(values)]}" for i in range(keys)]
    lines += [f".codec k random {neurons}", f".codec v random {value_neurons}",
              f"put k {put}", "recall f", "halt"]
    return "\n".join(lines) + "\n"


# X1: a clean key whose recall is no closer than 0.5 to any symbol (undecodable: the NVM
# faults) was passed as long as the other symbols lay further off still
@pytest.mark.parametrize("values, put, seed", [(["yes"], "k3", 0), (["a", "b"], "k0", 8),
                                               (["a", "b"], "k1", 41)])
def test_x1_an_undecodable_recall_is_refused(values, put, seed):
    text = _table(6 if seed < 41 else 16, 8 if seed < 41 else 16, values, 4, put)
    p = assemble(text)
    assert run_rvm(p).outcome == "halt"
    with pytest.raises(CapacityError, match=r"connection 'f' recalls key 'k\d+' with decoding "
                       r"margin -[0-9.]+ \(a wrong symbol or none\)"):
        compile_program(p, seed=seed)
    with pytest.warns(UserWarning, match="a wrong symbol or none"):
        loose = compile_program(p, seed=seed, strict_capacity=False)
    assert NVM(loose).run(1, watch=True).result(0).outcome == "fault"  # (the rule is right: it parts)


# X2: Codec and hadamard, public, took or tripped over what no codec is built from
@pytest.mark.parametrize("kwargs, error, words", [
    ({"size": 0, "kind": "random"}, ValueError, "codec size must be at least 1, got 0"),
    ({"size": -3, "kind": "random"}, ValueError, "codec size must be at least 1, got -3"),
    ({"size": 3.5, "kind": "random"}, TypeError, "codec size must be an integer or None"),
    ({"size": 2.0}, TypeError, "codec size must be an integer or None, got 2.0"),
    ({"size": True}, TypeError, "codec size must be an integer or None, got True"),
    ({"size": "4"}, TypeError, "codec size must be an integer or None, got '4'"),
    ({"kind": "hadamrd"}, ValueError, "codec kind must be 'hadamard' or 'random'"),
    ({"symbols": "ab"}, TypeError, "symbols must be a tuple or list of strings, got 'ab'"),
    ({"symbols": None}, TypeError, "symbols must be a tuple or list of strings, got None"),
    ({"symbols": ("a", "a")}, ValueError, "symbols must be distinct"),
    ({"rng": 5}, TypeError, "rng must be a numpy.random.Generator or None, got int"),
    ({"size": 2**40, "kind": "random"}, ValueError, "over the build limit"),
    ({"size": 2**62}, ValueError, "over the build limit"),
])
def test_x2_codec_arguments_are_checked(kwargs, error, words):
    from neurovm.nvm import Codec

    args = {"symbols": ("a", "b"), **kwargs}
    with pytest.raises(error, match=re.escape(words)) as got:
        Codec(**args)
    assert "\n" not in str(got.value)


@pytest.mark.parametrize("n, error, words", [
    (2.0, TypeError, "Hadamard size must be an integer, got 2.0"),
    ("4", TypeError, "Hadamard size must be an integer, got '4'"),
    (True, TypeError, "Hadamard size must be an integer, got True"),
    (2**40, ValueError, "over the build limit"),
])
def test_x2_hadamard_arguments_are_checked(n, error, words):
    from neurovm.nvm import hadamard

    with pytest.raises(error, match=re.escape(words)):
        hadamard(n)



COMPARED = """.register a s0 s1 s2 s3 s4 s5
.register b s0 s1 s2 s3 s4 s5
.codec a random 48
.codec b random 48
in a
in b
cmp a b
jeq same
put a s0
same:
halt
"""


# X3: a `cmp` whose answer names neither eq nor ne (both under 0.5: the NVM faults) passed
# the replay with no word where ne beat eq by 0.5 (seed 7), or only warned of a thin margin
@pytest.mark.parametrize("seed, inputs", [(7, ["s0", "s1"]), (19, ["s0", "s2"])])
def test_x3_a_comparison_answering_nothing_is_refused(seed, inputs):
    p = assemble(COMPARED)
    assert run_rvm(p, inputs=inputs).outcome == "halt"
    with pytest.raises(CapacityError, match=rf"`cmp a b` with random codes answers wrongly for "
                       rf"'{inputs[0]}' against '{inputs[1]}' \(margin -0\.\d+\)"):
        compile_program(p, seed=seed)
    with pytest.warns(UserWarning, match="`cmp a b` with random codes answers wrongly"):
        loose = compile_program(p, seed=seed, strict_capacity=False)
    assert NVM(loose).run(1, inputs=[inputs], watch=True).result(0).outcome == "fault"


# X4: two symbols of a random codec drawn the same pattern: a register no connection stores
# read its initial 'nil' as 'x' at tick 0, with no word (seeds 3, 5, 7 at 2 neurons)
@pytest.mark.parametrize("neurons, seed", [(2, 3), (2, 5), (4, 6), (4, 9)])
def test_x4_symbols_with_one_random_code_are_refused(neurons, seed):
    p = assemble(f".register a x y nil\n.register b p q\n.codec a random {neurons}\n"
                 "put b q\nhalt\n")
    with pytest.raises(CapacityError, match=rf"layer 'a' \({neurons} random neurons, 3 symbols\)"
                       r" is too small: symbols '\w+' and '\w+' drew the same random code"):
        compile_program(p, seed=seed)
    with pytest.warns(UserWarning, match="drew the same random code"):
        loose = compile_program(p, seed=seed, strict_capacity=False)
    nvm = NVM(loose).run(1, watch=True, record=True).result(0)
    assert nvm.trace.value(0, "a") != run_rvm(p, trace=True).trace.value(0, "a") == "nil"


# X5: a Hadamard size that is no power of two named no size that would do
@pytest.mark.parametrize("size, use", [("3", "8"), ("12", "8 or 16"), ("6", "8"),
                                       ("999999999999", "549,755,813,888 or 1,099,511,627,776")])
def test_x5_a_size_no_power_of_two_names_the_sizes_that_fit(size, use):
    from neurovm.errors import NeurovmError

    with pytest.raises(NeurovmError, match=rf"codec size {size} of register 'num' is not a power "
                       rf"of two; use {use} \(a power of two, at least its 6 symbols\)$"):
        assemble(f".register num n0 n1 n2 n3 n4 nil\n.codec num {size}\nput num n2\nhalt\n")


FIXED_POINT = """.register b s0 s1 s2
.connection t0 b b
.memory t0 s0 s0
.memory t0 s1 s2
.memory t0 s2 s1
.codec b random x64
put b s0
""" + "recall t0\n" * 40 + "halt\n"


# X6: the chain check stopped after 32 recalls although the pattern still lost 0.025 a round
# there: s0, its own fixed point, named nothing at the 33rd recall (x64, seed 35), no word
def test_x6_a_chain_still_drifting_after_32_recalls_is_followed_on():
    p = assemble(FIXED_POINT)
    assert run_rvm(p).outcome == "halt"
    with pytest.warns(UserWarning, match=r"layer 'b' \(192 random neurons, 3 symbols\) loses "
                      r"symbol 's0' after 33 recalls in a row \(similarity 0\.49\)"):
        c = compile_program(p, seed=35)
    nvm = NVM(c).run(1, watch=True).result(0)
    assert nvm.outcome == "fault" and nvm.ticks == 34


# X7: MachineBuilder.register took sizes and symbols of the wrong kind, or failed deep inside
@pytest.mark.parametrize("kwargs, words", [
    ({"symbols": ["a", "b"], "size": 2.0}, "size of register 'r' must be an integer, got 2.0"),
    ({"symbols": ["a", "b"], "size": "4"}, "size of register 'r' must be an integer, got '4'"),
    ({"symbols": ["a", "b"], "size": True}, "size of register 'r' must be an integer, got True"),
    ({"real": 2.5}, "real of register 'r' must be an integer, got 2.5"),
    ({"real": True}, "real of register 'r' must be an integer, got True"),
    ({"symbols": "ab"}, "symbols of register 'r' must be a list or tuple of strings, got 'ab'"),
    ({"symbols": ["a", 3]}, "symbols of register 'r' must be a list or tuple of strings"),
])
def test_x7_builder_register_arguments_are_checked(kwargs, words):
    from neurovm.machine import MachineBuilder

    with pytest.raises(TypeError, match=re.escape(words)):
        MachineBuilder().register("r", **kwargs)
    with pytest.raises(TypeError, match="register name must be a string, got 5"):
        MachineBuilder().register(5, ["a"])


# X6 too: a worst pattern kept only when it fell 1e-3 in one round froze at 0.56 a drift of
# 0.0009 a round, and the NVM lost s0 at the 95th recall (x32, seed 8; 1,500 recalls)
def test_x6_a_slow_drift_is_followed_until_it_settles():
    p = assemble(FIXED_POINT.replace("x64", "x32").replace("recall t0\n" * 40,
                                                           "recall t0\n" * 1500))
    with pytest.warns(UserWarning, match=r"layer 'b' \(96 random neurons, 3 symbols\) loses "
                      r"symbol 's0' after 95 recalls in a row \(similarity 0\.48\)"):
        c = compile_program(p, seed=8)
    nvm = NVM(c).run(1, watch=True, max_ticks=2000).result(0)
    assert nvm.outcome == "fault" and nvm.ticks == 96


# X8: check_capacity (public) took a NaN margin that silenced it, and failed deep on others
def test_x8_check_capacity_arguments_are_checked():
    from neurovm.nvm import check_capacity

    c = compile_program(assemble(".register a x y\nput a y\nhalt\n"))
    for kwargs, error, words in [
            ({"min_margin": float("nan")}, ValueError, "min_margin must be from 0 to 2"),
            ({"min_margin": -1}, ValueError, "min_margin must be from 0 to 2"),
            ({"min_margin": "a"}, TypeError, "min_margin must be a number, got 'a'"),
            ({"min_margin": None}, TypeError, "min_margin must be a number, got None"),
            ({"strict": "no"}, TypeError, "strict must be True or False, got 'no'")]:
        with pytest.raises(error, match=re.escape(words)):
            check_capacity(c, **kwargs)
    with pytest.raises(TypeError, match="compiled must be a CompiledNVM"):
        check_capacity("x")
    assert check_capacity(c, min_margin=1) == {}


def test_x8_the_other_capacity_helpers_check_their_arguments():
    from neurovm.nvm.capacity import (
        chained_recalls,
        drifted_patterns,
        pattern_crosstalk,
        recall_margins,
    )

    c = compile_program(assemble(".register a x y\nput a y\nhalt\n"))
    for call, error, words in [
            (lambda: chained_recalls(c, 0), ValueError, "rounds must be at least 1, got 0"),
            (lambda: drifted_patterns(c, 2.5), TypeError, "rounds must be an integer, got 2.5"),
            (lambda: recall_margins(c, "nope"), ValueError, "unknown connection 'nope'"),
            (lambda: recall_margins(c, 5), TypeError, "connection must be a connection's name"),
            (lambda: pattern_crosstalk("x"), TypeError, "codec must be a Codec, got str")]:
        with pytest.raises(error, match=re.escape(words)):
            call()
    assert recall_margins(c, "put_a")[0] == 1.0 and chained_recalls(c, 1) is None


MANY_TO_ONE = """.register b s0 s1 s2 s3 s4
.connection t b b
.memory t s0 s1
.memory t s1 s1
.memory t s2 s0
.memory t s3 s1
.memory t s4 s3
.codec b random x32
put b s3
""" + "recall t\n" * 140 + "halt\n"


# X6 too: the worst pattern of a round may come from another key each round (s1's from s0,
# s1 and s3), so the one long walk s3 -> s1 -> s1 ... was never followed: lost at the 32nd
# recall (x32, seed 966), no word; now every walk from a clean code is followed as well
def test_x6_a_walk_from_a_clean_code_is_followed_as_a_run_walks_it():
    p = assemble(MANY_TO_ONE)
    with pytest.warns(UserWarning, match=r"layer 'b' \(160 random neurons, 5 symbols\) loses "
                      r"symbol 's1' after 30 recalls in a row"):
        c = compile_program(p, seed=966)
    nvm = NVM(c).run(1, watch=True).result(0)
    assert nvm.outcome == "fault" and nvm.ticks == 33 and run_rvm(p).outcome == "halt"


def _ring(symbols: int, codec: str, seed: int = 3):
    import warnings

    names = [f"s{i}" for i in range(symbols)]
    lines = [".register w " + " ".join(names), ".connection t w w"]
    lines += [f".memory t s{i} s{(i + 1) % symbols}" for i in range(symbols)]
    lines += [f".codec w random {codec}", "put w s0", "recall t", "halt"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        compiled = compile_program(assemble("\n".join(lines) + "\n"), seed=seed,
                                   strict_capacity=False)
    cd = compiled.codecs["w"]
    return compiled, cd.patterns[[cd.index[k] for k in compiled.program.memories["t"]]]


@pytest.mark.parametrize("symbols, codec", [(10, "x16"), (24, "x8"), (40, "x32"), (5, "x4")])
def test_the_walks_factored_recall_is_the_dense_product(symbols, codec):
    """The walk's recall through the keys' span (W = (W X) G^-1 X^T) gives W x for any x,
    not only for the keys: a drifted pattern, a random vector (oracle: the dense product)."""
    import torch

    from neurovm.nvm.cycle_rules import _table_recall

    compiled, keys = _ring(symbols, codec)
    w = compiled.weights["t"].double()
    recall = _table_recall(compiled.weights["t"], keys)
    assert "xk" in recall.__code__.co_freevars  # the factored form was taken
    x = torch.randn(7, w.shape[1], generator=torch.Generator().manual_seed(1),
                    dtype=torch.float64)
    assert float((recall(x) - x @ w.T).abs().max()) < 1e-12


def test_weights_outside_the_keys_span_fall_back_to_the_dense_product():
    import torch

    from neurovm.nvm.cycle_rules import _table_recall

    compiled, keys = _ring(10, "x16")
    w = compiled.weights["t"].double().clone()
    g = torch.Generator().manual_seed(2)
    w += 0.01 * torch.outer(torch.randn(w.shape[0], generator=g, dtype=torch.float64),
                            torch.randn(w.shape[1], generator=g, dtype=torch.float64))
    x = torch.randn(3, w.shape[1], generator=g, dtype=torch.float64)
    w0 = compiled.weights["t"].double()
    # a row off the keys' span; a key given twice (a singular Gram matrix)
    for weights, k in ((w, keys), (w0, keys[[0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9]])):
        recall = _table_recall(weights, k)
        assert "xk" not in recall.__code__.co_freevars
        assert torch.equal(recall(x), x @ weights.T)
