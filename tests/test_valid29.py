"""valid29: programs of the 2019 NVM's kind, run NVM against RVM, where a compile-time rule on
random codes said nothing and the machines parted."""

from __future__ import annotations

import warnings

import pytest

from neurovm.asm import assemble
from neurovm.nvm import NVM, compile_program
from neurovm.nvm.capacity import CapacityWarning
from neurovm.rvm import run_rvm
from neurovm.trace import first_divergence


def deep_recursion(levels: int, per_symbol: int) -> str:
    """down(n) calls itself, `rin` on n moved into jmp, until `dec` has walked n to nil; on the
    way back `up` counts c up, so c ends at z{levels} (the oracle)."""
    z = " ".join(f"z{i}" for i in range(levels + 1))
    dec = "".join(f".memory dec z{i + 1} z{i}\n" for i in range(levels))
    up = "".join(f".memory up z{i} z{i + 1}\n" for i in range(levels))
    return (f".register n {z} nil\n.register c {z} nil\n.register r0\n.mov r0 n jmp\n"
            f".connection dec n n default nil\n.connection up c c default nil\n.stack 128\n"
            f".codec n random x{per_symbol}\n"
            f"main:\n    put n z{levels - 1} | put c z0\n    call down\n    halt\n"
            "down:\n    mov jmp n\n    rin\n    recall dec\n    call down\n    recall up\n"
            f"    ret\n{dec}{up}")


def test_rin_on_a_register_walked_by_a_long_self_recall_chain_needs_64() -> None:
    """F1: 50 levels, `n` random at x32 (the `rin` rule's clean size) walked 47 steps by `dec`:
    the NVM's `rin` found no address at tick 475 on seed 0 with no word. It warns under 64
    now; at 64 it is silent and equal."""
    p = assemble(deep_recursion(50, 32), "deep50.nasm")
    ref = run_rvm(p)
    assert ref.outcome == "halt" and ref.final["c"] == "z50"  # z49 .. z0: 50 returns count up
    with pytest.warns(CapacityWarning, match=r"`rin` recalls ipt from jmp, and 'n', which "
                      r"writes jmp, walked n -> n \('dec'\), holds random codes at 32 neurons "
                      r"per symbol.*\(\.codec n random x64\)"):
        compiled = compile_program(p, seed=0)
    got = NVM(compiled).run(batch=1, record=True).trace(0)
    assert got.outcome == "fault" and first_divergence(ref.trace, got) is not None  # it parts
    wide = assemble(deep_recursion(50, 64), "deep50.nasm")
    with warnings.catch_warnings():
        warnings.simplefilter("error", CapacityWarning)
        for seed in (0, 1):
            got = NVM(compile_program(wide, seed=seed)).run(batch=1, record=True).trace(0)
            assert first_divergence(run_rvm(wide).trace, got) is None


def test_a_short_walk_into_rin_keeps_the_32_bound() -> None:
    """The countdown of examples/ (5 symbols, walked 3 steps) stays silent at x32."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", CapacityWarning)
        p = assemble(deep_recursion(3, 32), "short.nasm")  # 5 symbols: under 16
        got = NVM(compile_program(p, seed=0)).run(batch=1, record=True).trace(0)
    assert first_divergence(run_rvm(p).trace, got) is None


def test_the_rewritten_table_warning_names_the_table_the_value_came_from() -> None:
    """F4: a table only ever stored, with values the heap's `rem` recalled, was said to
    "store back what it recalled from it"; the warning names the heap now, and a table
    that does store back its own recall keeps the old words."""
    heap = (".heap 4\n.register val x0 x1 x2 x3 nil\n.register k k0 k1 k2 k3 nil\n"
            ".connection out k val plastic default nil\n.mov hv val\n.codec k random x16\n"
            ".codec hp random x16\nmain:\n    put hp h0 | put hv x1\n    mem\n"
            "    put hp h1 | put hv x2\n    mem\n" + "".join(
                f"    put hp h{i} | put k k{i}\n    rem\n    mov val hv\n    store out\n"
                for i in (0, 1)) + "    halt\n")
    with pytest.warns(CapacityWarning, match=r"the plastic table 'out' is keyed by random "
                      r"codes of 'k' at 16 neurons per symbol, and the run stores into it "
                      r"what it recalled from the heap, keyed by random codes too") as said:
        compile_program(assemble(heap, "f4.nasm"), seed=0)
    assert not any("stores back" in str(w.message) for w in said)
    own = (".register w a b nil\n.register n c0 c1 c2 nil\n.codec w random x16\n"
           ".connection freq w n plastic default c0\n.connection up n n default c2\n"
           ".memory up c0 c1\n.memory up c1 c2\nmain:\n    put w a\n    recall freq\n"
           "    recall up\n    store freq\n    halt\n")
    with pytest.warns(CapacityWarning, match="the run stores back what it recalled from it"):
        compile_program(assemble(own, "own.nasm"), seed=0)


def test_final_memories_are_compared_too() -> None:
    """F2: with every tick's registers equal, two keys of a plastic table that the run never
    stored read back `s1` on the NVM (`nil` on the RVM), and `run --machine both` said
    "traces equal" with exit 0. The final memories are compared now."""
    from clihelp import ROOT, invoke
    from neurovm.trace import first_memory_divergence

    rvm = {"q0": {"s4": "nil", "s2": "s9"}, "v": {"a": (1.0, 2.5)}}
    assert first_memory_divergence(rvm, {"q0": {"s4": "nil", "s2": "s9"},
                                         "v": {"a": (1.00001, 2.5), "b": (1e-9, 0.0)}}) is None
    assert first_memory_divergence(rvm, {"q0": {"s4": "s1", "s2": "s9"}, "v": rvm["v"]}) == {
        "connection": "q0", "key": "s4", "expected": "nil", "got": "s1"}
    assert first_memory_divergence(rvm, {"q0": {"s2": "s9", "s7": "s1"}, "v": rvm["v"]})[
        "key"] == "s4"  # a key one side lacks holds nothing there
    assert first_memory_divergence(rvm, {"q0": rvm["q0"], "v": {"a": (1.0, 2.6)}})["got"] == [
        1.0, 2.6]
    code, out, _ = invoke("run", str(ROOT / "examples" / "linked_list.nasm"), "--machine",
                          "both", "--json")
    import json

    got = json.loads(out)
    assert code == 0 and got["memories_equal"] and got["first_memory_divergence"] is None
