"""The neural VM against its oracle: NVM trace == RVM trace, tick by tick.

Random machines and programs come from :mod:`strategies` (assembly text, so the assembler
is in the loop too). Batched runs give every instance its own data: initial weights of the
user connections built with ``compile_memory`` and passed as ``[B, N, M]``, while the RVM
oracle of instance ``b`` gets the same pairs as ``memories``.
"""

from __future__ import annotations

import contextlib
import re
import warnings
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, Phase, assume, given, note, settings
from hypothesis import strategies as st

from neurovm.asm import assemble, assemble_file
from neurovm.asm.program import Program
from neurovm.errors import NeurovmError
from neurovm.nvm import NVM, NVMRun, compile_program
from neurovm.rvm import RVM, RunResult, run_rvm
from neurovm.trace import Trace, first_divergence
from strategies import GenProgram, SeededInputs, instance_memories, programs

pytestmark = pytest.mark.usefixtures("one_torch_thread")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
MAX_TICKS = 5000  # generated programs halt in a few hundred ticks at most
DTYPES = [pytest.param(torch.float32, id="float32"), pytest.param(torch.float64, id="float64")]
PROPERTY = settings(
    deadline=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.data_too_large,
        HealthCheck.large_base_example,
    ],
)


def run_both(
    program: Program, dtype: torch.dtype, memories: list[dict] | None = None, seed: int = 0,
    starts: list[str | None] | None = None, inputs: list[list[str] | None] | None = None,
) -> tuple[list[RunResult], NVMRun]:
    """RVM results, one per instance, and one batched NVM run over the same instances
    (``starts``: the named program of each instance; ``inputs``: each one's input stream)."""
    B = max(len(x) for x in (memories, starts, inputs) if x is not None) if any(
        x is not None for x in (memories, starts, inputs)) else 1
    memories = memories if memories is not None else [{}] * B
    starts = starts if starts is not None else [None] * B
    inputs = inputs if inputs is not None else [None] * B
    compiled = compile_program(program, seed=seed)
    names = sorted({n for m in memories for n in m})
    weights = {
        n: torch.stack([compiled.compile_memory(n, m.get(n, {})) for m in memories])  # [B, N, M]
        for n in names
    }
    run = NVM(compiled, dtype=dtype).run(
        batch=B, weights=weights or None, record=True, max_ticks=MAX_TICKS,
        starts=starts, inputs=inputs,
    )
    refs = [RVM(program, memories=m, start=s, inputs=i).run(max_ticks=MAX_TICKS)
            for m, s, i in zip(memories, starts, inputs)]
    return refs, run


def fault_tick(trace: Trace) -> str:
    return trace.message.split(":")[0]  # "tick N"


def assert_same_runs(program: Program, refs: list[RunResult], run: NVMRun) -> None:
    user_plastic = [c.name for c in program.connections if c.plastic and c.kind in ("user", "heap")]
    for b, ref in enumerate(refs):
        assert ref.outcome != "limit", "a generated program must halt (or fault)"
        got = run.trace(b)
        div = first_divergence(ref.trace, got)
        assert div is None, f"instance {b} diverges: {div}\n{program.listing()}"
        if ref.outcome == "fault":
            assert fault_tick(got) == fault_tick(ref.trace), (ref.trace.message, got.message)
            continue
        # the final state (read from the final activities, not the trace) and the learned
        # memories (decoded from the final weights) agree too
        res = run.result(b)
        for reg, v in ref.final.items():
            if isinstance(v, tuple):
                assert res.final[reg] == pytest.approx(v, abs=1e-4), reg
            else:
                assert res.final[reg] == v, (b, reg)
        mems = res.memories
        for name in user_plastic:
            conn = program.connection(name)
            if program.register(conn.dst).real:
                for k, v in ref.memories[name].items():
                    assert mems[name][k] == pytest.approx(v, abs=1e-4)
            else:
                assert mems[name] == ref.memories[name], name


# ---------------------------------------------------------------------- random programs


@pytest.mark.parametrize("dtype", DTYPES)
@settings(PROPERTY, max_examples=300)
@given(data=st.data(), gen=programs(), seed=st.integers(0, 2**16))
def test_random_programs_single_instance(data, gen: GenProgram, seed: int, dtype) -> None:
    note(gen.text)
    program = assemble(gen.text, "gen.nasm")
    start = data.draw(st.sampled_from(gen.starts), label="start")
    refs, run = run_both(program, dtype, seed=seed, starts=[start],
                         inputs=[SeededInputs(program, seed)])
    assert_same_runs(program, refs, run)


@pytest.mark.parametrize("dtype", DTYPES)
@settings(PROPERTY, max_examples=200)
@given(data=st.data(), seed=st.integers(0, 2**16))
def test_random_programs_batched_with_per_instance_data(data, seed: int, dtype) -> None:
    gen = data.draw(programs(data_driven=True), label="program")
    note(gen.text)
    program = assemble(gen.text, "gen.nasm")
    batch = data.draw(st.integers(2, 4), label="batch")
    memories = [
        data.draw(instance_memories(program, gen.user_connections), label=f"data {b}")
        for b in range(batch)
    ]
    assume(any(m != memories[0] for m in memories[1:]))  # the point: different data
    starts = [data.draw(st.sampled_from(gen.starts), label=f"start {b}") for b in range(batch)]
    inputs = [SeededInputs(program, seed + b) for b in range(batch)]  # diverging streams
    refs, run = run_both(program, dtype, memories, seed=seed, starts=starts, inputs=inputs)
    assert_same_runs(program, refs, run)


@pytest.mark.parametrize("data_driven", [False, True], ids=["plain", "data_driven"])
def test_most_generated_programs_halt(data_driven: bool) -> None:
    """Faults are valid comparisons, but the generator must mostly make halting programs
    (and never one that runs on forever)."""
    outcomes: list[str] = []

    @settings(
        max_examples=200,
        deadline=None,
        database=None,
        derandomize=True,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(programs(data_driven=data_driven))
    def draw(gen: GenProgram) -> None:
        p = assemble(gen.text)
        for start in gen.starts:
            r = run_rvm(p, start=start, inputs=SeededInputs(p, 0), max_ticks=MAX_TICKS, trace=False)
            outcomes.append(r.outcome)

    draw()
    assert "limit" not in outcomes
    assert outcomes.count("halt") >= 0.75 * len(outcomes), outcomes


# ---------------------------------------------------------------------- examples

#: What each example computes, worked out by hand (see the comment atop each file).
EXAMPLE_FINALS = {
    "countdown.nasm": {"num": "nil", "jmp": "nil", "spt": "0"},
    "linked_list.nasm": {
        "cur": "nil",
        "prv": "a1",
        "nxt": "nil",
        "val": "w",
        "pt": "m8",
        "r0": "nil",
        "jmp": "nil",
        "spt": "0",
    },
    "counter.nasm": {"num": "n5", "odd": "k2", "jmp": "nil", "r0": "nil", "spt": "0"},
    "loop.nasm": {"num": "nil", "cnt": "k10", "jmp": "eq", "spt": "0"},
    "strcmp.nasm": {"same": "no", "c1": "t", "ch": "r", "e1": "h3", "spt": "0"},
    "heap_list.nasm": {"seen": "z", "visits": "v3", "hp": "h2", "hv": "y", "head": "h4"},
    "two_programs.nasm": {"a": "q", "b": "p"},  # the default program: swap
    "echo.nasm": {"r0": "eof", "out": "c", "n": "k3"},
}
#: How each example is run when it needs more than its default program: starts, inputs.
EXAMPLE_RUNS = {"echo.nasm": {"inputs": [["a", "b", "c", "eof"]]}}
EXAMPLE_MEMORIES = {
    "linked_list.nasm": {
        "heap": {
            "m0": "w",
            "m1": "x",
            "m2": "y",
            "m3": "z",
            "m4": "z",
            "m5": "y",
            "m6": "x",
            "m7": "w",
            "m8": "nil",
            "nil": "nil",
        },
        "next": {"a1": "a3", "a3": "a0", "a0": "a2", "a2": "nil", "nil": "nil"},
    },
    "counter.nasm": {"stop": {**{f"n{i}": "go" for i in range(8)}, "n5": "nil"}},
}


def test_every_example_is_checked() -> None:
    assert sorted(p.name for p in EXAMPLES.glob("*.nasm")) == sorted(EXAMPLE_FINALS)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("name", sorted(EXAMPLE_FINALS))
def test_examples_run_equal_on_both_machines(name: str, dtype) -> None:
    program = assemble_file(EXAMPLES / name)
    refs, run = run_both(program, dtype, **EXAMPLE_RUNS.get(name, {}))
    assert refs[0].outcome == "halt", refs[0].message
    assert_same_runs(program, refs, run)
    for reg, sym in EXAMPLE_FINALS[name].items():
        assert refs[0].final[reg] == sym, reg
        assert run.result(0).final[reg] == sym, reg
    for conn, pairs in EXAMPLE_MEMORIES.get(name, {}).items():
        assert refs[0].memories[conn] == pairs
        assert run.result(0).memories[conn] == pairs


@pytest.mark.parametrize("dtype", DTYPES)
def test_countdown_batched_per_instance_start(dtype) -> None:
    """Different data per instance: each instance counts down a differently wired chain,
    so instances run for different numbers of ticks and take different branches."""
    program = assemble_file(EXAMPLES / "countdown.nasm")
    memories = [
        {},
        {"dec": {"n3": "n0"}},
        {"dec": {"n3": "nil"}},
        {"dec": {"n2": "n3", "n3": "n1"}},
    ]
    refs, run = run_both(program, dtype, memories, seed=3)
    assert len({r.ticks for r in refs}) == 4  # really different runs
    assert_same_runs(program, refs, run)


# ---------------------------------------------------------------------- faults

RECURSE = """
.register num n0 n1 n2 n3 nil
.connection dec num num default nil
.memory dec n1 n0
.memory dec n2 n1
.memory dec n3 n2
.mov num jmp
.stack {depth}
main:
    put num n3
    call down
    halt
down:
    mov jmp num
    rin
    recall dec
    call down
    ret
"""


@pytest.mark.parametrize("dtype", DTYPES)
def test_stack_overflow_faults_both_at_same_tick(dtype) -> None:
    program = assemble(RECURSE.format(depth=2), "deep.nasm")
    refs, run = run_both(program, dtype)
    ref, got = refs[0].trace, run.trace(0)
    assert ref.outcome == "fault" and "in push (stack overflow" in ref.message
    assert got.outcome == "fault" and "spt" in got.message
    assert first_divergence(ref, got) is None
    assert fault_tick(got) == fault_tick(ref)
    # and a deep enough stack makes the same program halt on both
    program = assemble(RECURSE.format(depth=6), "deep.nasm")  # 5 calls + 1 rin
    refs, run = run_both(program, dtype)
    assert refs[0].outcome == "halt"
    assert_same_runs(program, refs, run)


#: Faults in the machine's own connections, and the hint the RVM gives beside the key.
MACHINE_FAULTS = {
    "pop another register": ((".register a x nil\n.register b x nil\nmain:\n    put a x\n"
                             "    push a\n    pop b\n    halt\n"),
                             "in stash_b (pop b: no b was pushed at stack depth 0"),
    "ret over a pushed register": ((".register a x nil\nmain:\n    call f\n    halt\nf:\n"
                                   "    put a x\n    push a\n    ret\n"),
                                   "in ret (no return address at stack depth 1"),
    "heap full": ((".heap 2\n.register v p nil\n.mov hv v\nmain:\n    put v p\nfill:\n"
                  "    alloc\n    mov hv v\n    mem\n    jmp fill\n"),
                  "in mov___hf_hp (heap full"),
    "nxt off the heap": (".heap 2\nmain:\n    put hp h1\n    nxt\n    nxt\n    halt\n",
                         "in __hnx (nxt from nil: hp holds nil until an alloc"),
    "drf of no ref": ((".heap 2\n.register k apple pear nil\n.mov hv k\nmain:\n    alloc\n"
                      "    put hv pear\n    drf\n    halt\n"),
                      "in __ref (drf pear: no ref stored the heap address of 'pear')"),
}


@pytest.mark.parametrize("case", sorted(MACHINE_FAULTS))
def test_machine_faults_say_why_and_fault_both_at_the_same_tick(case) -> None:
    text, hint = MACHINE_FAULTS[case]
    program = assemble(text, "fault.nasm")
    refs, run = run_both(program, torch.float32)
    ref, got = refs[0].trace, run.trace(0)
    assert ref.outcome == "fault" and hint in ref.message, ref.message
    assert got.outcome == "fault" and first_divergence(ref, got) is None
    assert fault_tick(got) == fault_tick(ref)


NIL_CELL = """
.heap 1
.register v x y nil
.mov hv v
main:
    put hv x
    mem | ref            ; hp starts at nil: the cell named nil
    put hv y
    rem
    mov v hv
    alloc
    nxt                  ; past the end: nil again
    rem
    halt
"""


def test_the_heap_cell_at_nil_is_one_more_cell_on_both_machines() -> None:
    """valid15 B2, as documented (docs/language.md): mem, rem and ref at hp = nil use a
    cell named nil, no fault; the RVM and the NVM agree on it, tick by tick, and on the
    memories that list it."""
    from neurovm.runner import run_program

    program = assemble(NIL_CELL, "nil.nasm")
    refs, run = run_both(program, torch.float32)
    ref = refs[0]
    assert ref.outcome == "halt" and ref.final["v"] == "x" and ref.final["hv"] == "x"
    assert ref.final["hp"] == "nil"
    assert first_divergence(ref.trace, run.trace(0)) is None
    rvm, nvm = (run_program(program, m) for m in ("rvm", "nvm"))
    assert rvm.memories["__heap"]["nil"] == nvm.memories["__heap"]["nil"] == "x"
    assert rvm.memories["__ref"]["x"] == nvm.memories["__ref"]["x"] == "nil"
    assert rvm.memories == nvm.memories


def test_a_fault_with_live_inputs_reports_the_fault_ticks_registers() -> None:
    """valid15 B3: with a function (or an iterator) as the input, run_program did not re-run
    to a fault's tick (the input could not be read again) and reported registers from past
    it ('?' where the RVM has symbols). What the source gave is replayed now: the NVM's
    outcome, tick, registers and memories are the RVM's on the same inputs given as a list."""
    from neurovm.runner import run_program

    program = assemble_file(EXAMPLES / "echo.nasm")
    given = ["a", "b"]  # then the input runs dry: a fault at the third `in`
    rvm = run_program(program, "rvm", inputs=given)
    assert rvm.outcome == "fault"
    for kind in ("function", "iterator"):
        feed = iter(given)
        source = (lambda tick, reg, feed=feed: next(feed, None)) if kind == "function" else feed
        nvm = run_program(program, "nvm", inputs=source)
        assert (nvm.outcome, nvm.ticks, nvm.final, nvm.memories) == (
            rvm.outcome, rvm.ticks, rvm.final, rvm.memories), kind


UNBOUND = """
.register key k0 k1 k2
.register val v0 v1 nil
.connection tab key val          ; no default: k2 is unbound
.memory tab k0 v0
.memory tab k1 v1
main:
    put key k1
    recall tab
    put key k2
    nop
    recall tab
    halt
"""


@pytest.mark.parametrize("dtype", DTYPES)
def test_recall_of_unbound_key_faults_both_at_same_tick(dtype) -> None:
    program = assemble(UNBOUND, "unbound.nasm")
    refs, run = run_both(program, dtype)
    ref, got = refs[0].trace, run.trace(0)
    assert ref.outcome == got.outcome == "fault"
    assert "unbound key 'k2'" in ref.message
    assert first_divergence(ref, got) is None
    assert fault_tick(got) == fault_tick(ref)
    assert ref.value(ref.ticks, "val") == "v1"  # the last good value


@pytest.mark.parametrize("dtype", DTYPES)
def test_batch_where_only_some_instances_fault(dtype) -> None:
    """Instance 1 binds k2 and halts; instances 0 and 2 fault; all at their own ticks."""
    program = assemble(UNBOUND, "unbound.nasm")
    memories = [{}, {"tab": {"k2": "v0"}}, {"tab": {"k0": "v1"}}]
    refs, run = run_both(program, dtype, memories)
    assert [r.outcome for r in refs] == ["fault", "halt", "fault"]
    assert_same_runs(program, refs, run)
    assert run.result(1).final["val"] == "v0"


UNDERFLOW = """
.register a x y nil
.mov a jmp
main:
    push a
    pop a
    pop a           ; nothing left to pop: spt would go below 0
    halt
"""


@pytest.mark.parametrize("dtype", DTYPES)
def test_unbalanced_pop_faults_both_at_same_tick(dtype) -> None:
    program = assemble(UNDERFLOW, "underflow.nasm")
    refs, run = run_both(program, dtype)
    ref, got = refs[0].trace, run.trace(0)
    assert ref.outcome == got.outcome == "fault"
    assert "in pop (stack underflow" in ref.message
    assert first_divergence(ref, got) is None
    assert fault_tick(got) == fault_tick(ref)


MOV_MISSING = """
.register big a b c nil
.register small a nil
.mov big small
main:
    put big a
    mov small big
    put big c
    mov small big   ; small has no symbol c
    halt
"""


@pytest.mark.parametrize("dtype", DTYPES)
def test_mov_of_symbol_the_destination_lacks_faults_both(dtype) -> None:
    program = assemble(MOV_MISSING, "mov.nasm")
    refs, run = run_both(program, dtype)
    ref, got = refs[0].trace, run.trace(0)
    assert ref.outcome == got.outcome == "fault"
    assert "mov_big_small" in ref.message
    assert first_divergence(ref, got) is None
    assert fault_tick(got) == fault_tick(ref)


# ---------------------------------------------------------------------- the new instructions


@pytest.mark.parametrize("dtype", DTYPES)
def test_loop_with_jmp_is_not_bounded_by_the_stack(dtype) -> None:
    """.stack 1, 10 iterations: a loop by `jmp` never pushes."""
    program = assemble_file(EXAMPLES / "loop.nasm")
    refs, run = run_both(program, dtype)
    tr = refs[0].trace
    assert refs[0].outcome == "halt" and {tr.value(t, "spt") for t in range(tr.ticks + 1)} == {"0"}
    assert_same_runs(program, refs, run)


@pytest.mark.parametrize("dtype", DTYPES)
def test_strcmp_equal_strings(dtype) -> None:
    program = assemble((EXAMPLES / "strcmp.nasm").read_text().replace("put hv r", "put hv t"),
                       "strcmp_same.nasm")
    refs, run = run_both(program, dtype)
    assert refs[0].final["same"] == "yes"
    assert_same_runs(program, refs, run)


PARALLEL_READS = """
.register r0 A B C
.heap 4
.mov r0 hv
main:  alloc
       put hv A
       put r0 B
       {write}
       put hv C
       rem                  ; hv <- what the cell holds
       halt
"""


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("write, cell", [("mov hv r0 | mem", "A"),   # mem reads hv of before the tick
                                         ("mov hv r0\n       mem", "B")])
def test_statements_of_one_tick_read_the_registers_of_before_it(write, cell, dtype) -> None:
    """Hand-computed: the network updates every layer at once, so in `mov hv r0 | mem` the
    cell gets the old hv (A); on two ticks it gets r0 (B)."""
    program = assemble(PARALLEL_READS.format(write=write), "parallel.nasm")
    refs, run = run_both(program, dtype)
    assert refs[0].outcome == "halt" and refs[0].final["hv"] == cell
    assert_same_runs(program, refs, run)


#: The 2019 NVM's standard-library logic routines (dotted labels, cmp against a literal),
#: re-expressed: one named program per (routine, a, b); the result lands in ra.
LOGIC = """
.register ra true false
.register rb true false
.register op not and or
{programs}
main:       cmp op not
            jeq do.not
            cmp op and
            jeq do.and
            call stl.or
            halt
do.not:     call stl.not
            halt
do.and:     call stl.and
            halt
stl.not:    cmp ra true
            jeq stl.not.false
            put ra true
            ret
stl.not.false:
            put ra false
            ret
stl.and:    cmp ra false
            jeq stl.and.false
            cmp rb false
            jeq stl.and.false
            put ra true
            ret
stl.and.false:
            put ra false
            ret
stl.or:     cmp ra true
            jeq stl.or.true
            cmp rb true
            jeq stl.or.true
            put ra false
            ret
stl.or.true:
            put ra true
            ret
"""


@pytest.mark.parametrize("dtype", DTYPES)
def test_2019_logic_routines_against_python_booleans(dtype) -> None:
    cases = [(op, a, b) for op in ("not", "and", "or") for a in (True, False) for b in (True, False)]
    word = {True: "true", False: "false"}
    programs = "\n".join(f".program {op}.{word[a]}.{word[b]} main op={op} ra={word[a]} rb={word[b]}"
                         for op, a, b in cases)
    program = assemble(LOGIC.format(programs=programs), "logic.nasm")
    starts = [f"{op}.{word[a]}.{word[b]}" for op, a, b in cases]
    refs, run = run_both(program, dtype, starts=starts)
    expect = {"not": lambda a, b: not a, "and": lambda a, b: a and b, "or": lambda a, b: a or b}
    assert [r.final["ra"] for r in refs] == [word[expect[op](a, b)] for op, a, b in cases]
    assert_same_runs(program, refs, run)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("a, lit, out", [("A", "A", "yes"), ("B", "A", "no")])
def test_cmp_against_a_literal_then_against_the_flag(a, lit, out, dtype) -> None:
    """`cmp r0 SYM` (the 2019 cmpv), then `cmp jmp eq` on the flag it left (hand-computed)."""
    src = (".register r0 A B nil\n.register out yes no\n"
           f"main: put r0 {a}\n cmp r0 {lit}\n cmp jmp eq\n jeq y\n put out no\n halt\n"
           "y: put out yes\n halt\n")
    program = assemble(src, "cmpv.nasm")
    refs, run = run_both(program, dtype)
    assert refs[0].final["out"] == out
    assert_same_runs(program, refs, run)


@pytest.mark.parametrize("dtype", DTYPES)
def test_two_programs_batched_each_with_its_start_state(dtype) -> None:
    program = assemble_file(EXAMPLES / "two_programs.nasm")
    assert sorted(program.starts) == ["swap", "twice"] and program.default_start == "swap"
    refs, run = run_both(program, dtype, starts=["twice", "swap", "twice"])
    assert [r.final["a"] for r in refs] == ["r", "q", "r"]
    assert refs[1].final["b"] == "p" and refs[0].ticks != refs[1].ticks
    assert_same_runs(program, refs, run)


@pytest.mark.parametrize("dtype", DTYPES)
def test_echo_streams_different_input_per_instance(dtype) -> None:
    program = assemble_file(EXAMPLES / "echo.nasm")
    streams = [["a", "eof"], ["c", "b", "a", "b", "eof"], ["eof"], ["a", "b"]]
    refs, run = run_both(program, dtype, inputs=streams)
    assert [r.final["n"] for r in refs[:3]] == ["k1", "k4", "k0"]
    assert [r.final["out"] for r in refs[:3]] == ["a", "b", "nil"]
    assert refs[3].outcome == "fault" and "no input left" in refs[3].message  # ran dry
    assert_same_runs(program, refs, run)
    # a live source: a function of (tick, register)
    live = RVM(program, inputs=lambda t, reg: "eof" if t > 20 else "b").run()
    nvm = NVM(compile_program(program), dtype).run(1, inputs=lambda t, reg: "eof" if t > 20 else "b")
    assert nvm.result(0).final == live.final and nvm.ticks[0] == live.ticks
    # fuzz24 B2: run dry, the NVM alone said "register 'r0' undecodable"; now the cause
    from neurovm.runner import run_program

    for stream in (["a", "b"], []):
        rvm = run_program(program, "rvm", inputs=stream)
        nvm_run = run_program(program, "nvm", inputs=stream, dtype=str(dtype).split(".")[-1])
        assert nvm_run.outcome == rvm.outcome == "fault"
        assert nvm_run.message == rvm.message and "no input left for 'r0'" in rvm.message


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("name", ["counter.nasm", "linked_list.nasm", "strcmp.nasm"])
def test_examples_with_random_codes_run_equal(name: str, dtype) -> None:
    """Random ±1 codes (32 neurons per symbol) on every user register: still NVM == RVM."""
    program = assemble_file(EXAMPLES / name)
    text = (EXAMPLES / name).read_text()
    regs = [r.name for r in program.registers if r.name not in ("ipt", "spt") and not r.real
            and not r.name.startswith("__")]
    text += "".join(f".codec {r} random x32\n" for r in regs)
    program = assemble(text, name)
    refs, run = run_both(program, dtype, seed=1)
    assert refs[0].outcome == "halt"
    assert_same_runs(program, refs, run)


def test_a_worn_memory_cell_is_reported_undecodable_not_left_out() -> None:
    """heap_list with 8 random neurons per symbol on hv and hp (seed 0): the traces are
    equal, but crosstalk of the stores wears the never-read cell h6 below the decoding
    threshold. The NVM's memories list every cell the RVM's do; each is the RVM's symbol or
    '?' where the recall names none (the cell held nil from the start, so it is not simply
    absent). With Hadamard codes every cell decodes to the RVM's symbol."""
    from neurovm.trace import UNDECODABLE

    text = (EXAMPLES / "heap_list.nasm").read_text()
    for extra, worn in (("", False), (".codec hv random x8\n.codec hp random x8\n", True)):
        program = assemble(extra + text, "heap_list.nasm")
        ref = RVM(program).run()
        # (cap32 X1: at x8 the clean key h1 recalls its initial nil at 0.49, no symbol, so a
        # strict compile refuses the network; the program stores h1 before it reads it)
        with pytest.warns(Warning) if worn else contextlib.nullcontext():
            run = NVM(compile_program(program, seed=0, strict_capacity=not worn),
                      torch.float64).run(1, record=True)
        assert first_divergence(ref.trace, run.trace(0)) is None
        got, want = run.result(0).memories["__heap"], ref.memories["__heap"]
        assert set(got) == set(want)
        assert all(got[k] in (want[k], UNDECODABLE) for k in want)
        bad = [k for k in want if got[k] == UNDECODABLE]
        assert bad == (["h6"] if worn else [])


def test_run_program_helper_on_both_machines() -> None:
    from neurovm.errors import NeurovmError
    from neurovm.runner import run_program

    p = assemble_file(EXAMPLES / "echo.nasm")
    rvm = run_program(p, "rvm", inputs=["b", "a", "eof"], record=True)
    nvm = run_program(p, "nvm", inputs=["b", "a", "eof"], record=True)
    assert rvm.final["n"] == nvm.final["n"] == "k2" and first_divergence(rvm.trace, nvm.trace) is None
    for machine in ("rvm", "nvm"):
        with pytest.raises(NeurovmError, match="input 'q' is not a symbol of r0"):
            run_program(p, machine, inputs=["q"])  # a list: refused before the run
        with pytest.raises(NeurovmError, match="input 'q' for register 'r0' is not one of its"):
            run_program(p, machine, inputs=lambda tick, reg: "q")  # live: at the tick it is read
    with pytest.raises(NeurovmError, match="no program named 'nope'"):
        run_program(assemble_file(EXAMPLES / "two_programs.nasm"), "nvm", start="nope")


@pytest.mark.parametrize("dtype", DTYPES)
def test_a_dry_input_faults_on_both_machines_without_a_recording(dtype) -> None:
    """echo with no input: the RVM faults at tick 1; the NVM, unrecorded, reads zeros,
    wanders off every symbol and runs into the tick limit, which its result reports as the
    fault it is (not as a program that merely never halts). Recorded, it finds the tick."""
    program = assemble_file(EXAMPLES / "echo.nasm")
    ref = RVM(program).run(max_ticks=500)
    assert ref.outcome == "fault" and ref.ticks == 1
    nvm = NVM(compile_program(program), dtype)
    plain = nvm.run(1, max_ticks=500).result(0)
    assert plain.outcome == "fault" and "undecodable" in plain.message
    recorded = nvm.run(1, max_ticks=500, record=True).result(0)
    assert (recorded.outcome, recorded.ticks) == ("fault", 1)
    # a program that loops for ever on valid symbols is still a limit, not a fault
    loop = assemble(".register r0 a b\nmain:\n    put r0 a\n    jmp main\n", "forever.nasm")
    assert RVM(loop).run(max_ticks=300).outcome == "limit"
    stopped = NVM(compile_program(loop), dtype).run(1, max_ticks=300).result(0)
    assert stopped.outcome == "limit"
    assert stopped.message == RVM(loop).run(max_ticks=300).message == "no halt within 300 ticks"


def test_run_program_finds_the_tick_of_an_nvm_fault_as_the_rvm_reports_it() -> None:
    """`neurovm run`'s call: an NVM fault is located by a recorded re-run (echo with too
    little input faults at the tick the RVM names), and no trace is returned unasked."""
    from neurovm.runner import run_program

    program = assemble_file(EXAMPLES / "echo.nasm")
    for inputs in (None, ["a", "b"], ["c"] * 40):
        ref = run_program(program, "rvm", inputs=inputs)
        got = run_program(program, "nvm", inputs=inputs)
        assert ref.outcome == got.outcome == "fault"
        assert got.ticks == ref.ticks and got.trace is None
        assert got.message == ref.message == f"tick {ref.ticks}: no input left for 'r0'"
        # the registers at the fault, as the RVM has them (not the network's later state,
        # which would depend on how long it ran on)
        assert got.final == ref.final
    # echo loops on after its input ran dry: unchecked it runs to the limit, checked it stops
    # at the first check after the fault; watched, at the tick the fault shows (23 + 1)
    nvm = NVM(compile_program(program))
    on = nvm.run(1, inputs=["a", "b"], max_ticks=3000)
    checked = nvm.run(1, inputs=["a", "b"], max_ticks=3000, check_every=256)
    watched = nvm.run(1, inputs=["a", "b"], max_ticks=3000, watch=True)
    assert on.ticks[0] == 3000 and on.result(0).outcome == "fault"
    assert checked.ticks[0] == 256 and checked.result(0).outcome == "fault"
    ref = run_program(program, "rvm", inputs=["a", "b"])
    assert watched.ticks[0] == ref.ticks and watched.outcome[0] == "fault"  # the fault's tick
    assert watched.result(0).message == ref.message  # (fuzz24 B2: the cause, not the symptom)
    # recorded and watched (run_program's recorded runs, --machine both): the recording's own
    # decoding stops the run at most 64 ticks past the fault, and its trace ends at the fault
    # exactly as the recording to the limit does
    full = nvm.run(1, inputs=["a", "b"], max_ticks=3000, record=True)
    seen = nvm.run(1, inputs=["a", "b"], max_ticks=3000, record=True, watch=True)
    assert full.ticks[0] == 3000 and len(seen.rows) <= ref.ticks + 1 + 64 + 1
    assert seen.ticks[0] == ref.ticks + 1 and seen.outcome[0] == "fault"
    traced = run_program(program, "rvm", inputs=["a", "b"], record=True).trace
    assert seen.trace(0).rows == full.trace(0).rows == traced.rows
    assert seen.trace(0).message == full.trace(0).message
    both = run_program(program, "nvm", inputs=["a", "b"], record=True, max_ticks=3000)
    assert (both.outcome, both.ticks, both.final) == ("fault", ref.ticks, ref.final)


#: A 40-symbol chain walked by self-recall in 320 random neurons (seed 0): the pattern of x
#: falls under the decoding threshold for one tick and the next recall brings it back.
CHAIN40 = (".register x " + " ".join(f"w{i}" for i in range(40)) + " nil\n.codec x random x8\n"
           ".connection nxt x x default nil\n"
           + "".join(f".memory nxt w{i} w{i + 1}\n" for i in range(39))
           + "main:\n    put x w0\nloop:\n    recall nxt\n    cmp x w39\n    jne loop\n"
           "    halt\n")


def test_a_pattern_that_leaves_every_symbol_is_a_fault_where_it_left() -> None:
    """A recorded run sees every tick: x falls off every symbol for a tick (the next recall
    brings it back), and that tick is the fault, reported with the registers of the tick
    before it (the RVM's trace, equal up to there), not those the network went on to. An
    unrecorded run watches every write too (in chunks), so it reports the same fault, tick,
    message and registers, though the network itself went on to the RVM's answer."""
    from neurovm.nvm import NVM, compile_program
    from neurovm.runner import run_program

    program = assemble(CHAIN40, "chain40.nasm")
    ref = run_program(program, "rvm", record=True)
    plain = run_program(program, "nvm")
    recorded = run_program(program, "nvm", record=True)
    assert ref.outcome == "halt" and ref.ticks == 314
    assert recorded.outcome == "fault" and recorded.message.endswith("register 'x' undecodable")
    t = recorded.ticks
    assert t < 314 and recorded.message == f"tick {t}: register 'x' undecodable"
    assert recorded.trace.rows == ref.trace.rows[: t + 1]  # equal up to the fault
    assert recorded.final == dict(zip(ref.trace.registers, ref.trace.rows[t][0]))
    assert (plain.outcome, plain.ticks, plain.message, plain.final) == (
        "fault", t, recorded.message, recorded.final)
    # unwatched, the network runs on to the RVM's answer: the pattern came back
    with pytest.warns(Warning):
        nvm = NVM(compile_program(program))
    blind = nvm.run(1).result(0)
    assert blind.outcome == "halt" and blind.ticks == 314 and blind.final == ref.final


@pytest.mark.parametrize("name", ["linked_list.nasm", "heap_list.nasm", "strcmp.nasm", "counter.nasm"])
def test_both_machines_report_the_same_learned_memories(name) -> None:
    """`neurovm run --json`'s `memories`: the program's own plastic connections (user and
    heap), the same set and pairs from both machines; the firmware's stay inside."""
    from neurovm.runner import run_program

    program = assemble_file(EXAMPLES / name)
    ref, got = run_program(program, "rvm"), run_program(program, "nvm")
    assert ref.outcome == got.outcome == "halt"
    assert ref.memories == got.memories
    kinds = {c.name: c.kind for c in program.connections}
    assert all(kinds[k] in ("user", "heap") for k in ref.memories)


def test_a_recording_is_the_same_whatever_its_decoding_chunk(monkeypatch) -> None:
    """Writes are decoded in chunks (neurovm.nvm.record): chunks of 1 (each write decoded as
    it happens), 7 (a boundary inside the run) and 10,000 (the whole run at the end) give the
    same codes and gates, and every instance's trace equals the RVM's."""
    from neurovm.nvm import record

    program = assemble_file(EXAMPLES / "countdown.nasm")
    nvm = NVM(compile_program(program))
    recordings = []
    for chunk in (1, 7, 10_000):
        monkeypatch.setattr(record, "CHUNK", chunk)
        run = nvm.run(3, record=True, max_ticks=MAX_TICKS)
        recordings.append(run.rows)
        for b in range(3):
            assert first_divergence(RVM(program).run(max_ticks=MAX_TICKS).trace, run.trace(b)) is None
    first = recordings[0]
    assert len(first) > 7
    for other in recordings[1:]:
        assert len(other) == len(first) and torch.equal(other.gates, first.gates)
        for name in first.names:
            assert torch.equal(other.codes(name), first.codes(name)), name


@pytest.mark.parametrize("code", [
    "    mov d0 d1\n    put d0 a\n",  # d1's nil is no symbol of d0: the copy faults
    "    recall f\n    put d0 a\n",  # f binds no key nil: the recall faults
])
def test_a_fault_that_a_later_write_hides_is_reported_unrecorded_too(code) -> None:
    """With Hadamard codes: the faulting register is written again before the halt, so the
    network ends on valid symbols; the plain run (what `neurovm run` does) still reports the
    RVM's fault, tick and registers (it used to say halt, exit 0)."""
    from neurovm.runner import run_program

    program = assemble(".register d0 a\n.register d1 a nil\n.mov d0 d1\n"
                       ".connection f d1 d0\n.memory f a a\nmain:\n" + code, "hide.nasm")
    ref = run_program(program, "rvm")
    got = run_program(program, "nvm")
    assert ref.outcome == "fault" and ref.ticks == 1
    assert (got.outcome, got.ticks, got.final) == (ref.outcome, ref.ticks, ref.final)
    assert got.message == "tick 1: register 'd0' undecodable"


@pytest.mark.parametrize("program_text, ticks, register", [
    # pop b with only a pushed: the network's own check (no gate open) ends the run a tick
    # after the bad write, before the watch decodes its chunk
    ((".register a p q nil\n.register b p q nil\nmain:\n    put a p\n    push a\n    pop b\n"
      "    halt\n"), 4, "b"),
    # a ret with nothing called: the program runs on for ticks past the fault
    (".register a p nil\nmain:\n    put a p\n    ret\n    put a p\n    halt\n", None, None),
])
def test_a_watched_run_reports_the_faults_tick_and_register(program_text, ticks, register) -> None:
    """NVM.run(watch=True) used to report the tick its run stopped (one to 64 ticks past the
    fault, or where the network ended itself) and no message; now the tick the first bad
    write was made, as the RVM and a recorded run report it, and that run's message."""
    from neurovm.runner import run_program

    program = assemble(program_text, "watched.nasm")
    ref = run_program(program, "rvm")
    nvm = NVM(compile_program(program))
    recorded = nvm.run(1, record=True, max_ticks=500).result(0)
    watched = nvm.run(1, watch=True, max_ticks=500).result(0)
    assert ref.outcome == recorded.outcome == watched.outcome == "fault"
    assert watched.ticks == recorded.ticks == ref.ticks
    assert watched.message == recorded.message
    if ticks is not None:
        assert ref.ticks == ticks and watched.message == f"tick {ticks}: register {register!r} undecodable"
    # valid15 B4: with more instances the watch was dropped without a word
    for kwargs in ({"watch": True}, {"check_every": 4}):
        with pytest.raises(ValueError, match="checks one instance's writes: run batch=1, not 2"):
            nvm.run(2, **kwargs)


def _nested_loops(n: int) -> str:
    """Two nested counting loops of n x n, then a pop on an empty stack."""
    regs = "".join(f".register {r} " + " ".join(f"{r}{i}" for i in range(n + 1)) + " nil\n"
                   for r in "cd")
    mems = "".join(f".memory {r}n {r}{i} {r}{i + 1}\n" for i in range(n) for r in "cd")
    return (regs + ".register a p nil\n.connection cn c c default nil\n"
            ".connection dn d d default nil\n" + mems +
            f"main:\n    put c c0 | put a p\nouter:\n    put d d0\ninner:\n    recall dn\n"
            f"    cmp d d{n}\n    jne inner\n    recall cn\n    cmp c c{n}\n    jne outer\n"
            "    pop a\n    halt\n")


def test_a_fault_after_many_ticks_is_reported_as_the_rvm_reports_it() -> None:
    """run_program (`neurovm run --machine nvm`) re-ran a fault recorded only up to 16,384
    ticks; past that (16,607 here) it gave the watch's stopping tick, no message and the
    network's later registers. The re-run is now unrecorded and has no such bound."""
    from neurovm.runner import run_program

    program = assemble(_nested_loops(45), "late.nasm")
    ref = run_program(program, "rvm", max_ticks=20_000)
    got = run_program(program, "nvm", max_ticks=20_000)
    assert ref.outcome == "fault" and ref.ticks > 16_384
    assert (got.outcome, got.ticks, got.final) == (ref.outcome, ref.ticks, ref.final)
    assert got.message == f"tick {ref.ticks}: register 'spt' undecodable"


def test_a_recorded_fault_reports_the_memories_of_the_faults_tick() -> None:
    """A recorded run that faults (input run dry at tick 1) went on past the fault and wrote
    its undecodable r0 into heap cells: run_program reported those cells as `?`, where the
    RVM has them as they were at the fault (never written: nil)."""
    from neurovm.runner import run_program

    program = assemble(".heap 4\n.register r0 a eof nil\n.mov hv r0\nmain:\nread:\n"
                       "    in r0\n    cmp r0 eof\n    jeq done\n    alloc\n    mov hv r0\n"
                       "    mem\n    jmp read\ndone:\n    halt\n", "dry.nasm")
    ref = run_program(program, "rvm")
    for record in (False, True):
        got = run_program(program, "nvm", record=record)
        assert (got.outcome, got.ticks, got.final) == (ref.outcome, ref.ticks, ref.final)
        assert got.memories == ref.memories
        assert set(ref.memories["__heap"].values()) == {"nil"}


def test_put_jmp_eq_runs_equal() -> None:
    """valid16 B1: `put jmp eq` was refused (eq 'not a symbol of any register') although
    `cmp jmp ne` takes the same literal and jmp holds eq and ne."""
    program = assemble(".register a p q\nmain:\n    put a p\n    cmp a q\n    jeq bad\n"
                       "    put jmp eq\n    jeq ok\nbad:\n    put a q\nok:\n    halt\n", "j.nasm")
    refs, run = run_both(program, torch.float32)
    assert refs[0].final["a"] == "p" and refs[0].outcome == "halt"
    assert_same_runs(program, refs, run)


REAL_KEYS = (".register k a b c nil\n.real vec 3\n.connection emb k vec\n"
             ".memory emb a [1, 0, 0]\n.memory emb b [0, 2.5, 0]\n.memory emb c [0, 0, -3]\n"
             ".memory emb nil [0, 0, 0]\n{codec}main:\n    put k a\n    recall emb\n"
             "    put k c\n    recall emb\n    halt\n")


def test_a_real_register_recalled_through_random_keys_is_refused() -> None:
    """valid16 A3: no sigma cleans a real value, so the crosstalk of random keys came back
    in it ([1, 0, 0] as [0.989, 0.097, -0.287] at 128 neurons per symbol), exit 0 and no
    word. Refused now (CapacityError); Hadamard keys run equal, to the last digit."""
    from neurovm.nvm.capacity import CapacityError

    for factor in ("x4", "x128"):
        with pytest.raises(CapacityError, match="recalls the real register 'vec' from random"):
            compile_program(assemble(REAL_KEYS.format(codec=f".codec k random {factor}\n"), "r"))
    program = assemble(REAL_KEYS.format(codec=""), "r.nasm")
    refs, run = run_both(program, torch.float32)
    assert refs[0].final["vec"] == (0.0, 0.0, -3.0)
    assert_same_runs(program, refs, run)


WIDE_TABLE = (".register k a b c nil\n.real v 1\n.connection emb k v\n.memory emb a [{big}]\n"
              ".memory emb b [0.1]\n.memory emb c [0]\n.memory emb nil [0]\n"
              "main:\n    put k b\n    recall emb\n    halt\n")


def test_a_real_table_float32_cannot_hold_is_refused_and_float64_runs_it() -> None:
    """valid17 A2: Hadamard keys, float32: W = sum v k^T / N keeps 24 bits for a table's
    1e4 and its 0.1 together, so b's 0.1 came back 0.0996 (1e6: 0.125), exit 0. Refused
    for float32 now, naming --dtype float64, in which the run equals the RVM's; 1e3 (off by
    2.4e-5, within the traces' 1e-4) still runs in float32."""
    from neurovm.nvm import NVM
    from neurovm.nvm.capacity import CapacityError

    for big in ("1e4", "1e6"):
        program = assemble(WIDE_TABLE.format(big=big), "w.nasm")
        with pytest.raises(CapacityError, match=r"'emb' recalls the real register 'v' in "
                           r"float32 with key 'b' off its vector by .*--dtype float64"):
            NVM(compile_program(program), dtype=torch.float32)
        refs, run = run_both(program, torch.float64)
        assert refs[0].final["v"] == (0.1,)
        assert_same_runs(program, refs, run)
    program = assemble(WIDE_TABLE.format(big="1e3"), "w.nasm")
    refs, run = run_both(program, torch.float32)
    assert_same_runs(program, refs, run)


def _mov_jmp_program(codec: str) -> str:
    """valid17 A3's program: `in f` (eq/ne), `mov jmp f`, `jeq`, two counters."""
    ks = " ".join(f"k{i}" for i in range(13))
    ups = "".join(f".memory {c} k{i} k{i + 1}\n" for c in ("up", "um") for i in range(12))
    return (f".register f eq ne a b c d e g h i j nil\n.register n {ks} nil\n.register m {ks} nil\n"
            f".connection up n n default nil\n.connection um m m default nil\n{ups}.mov jmp f\n"
            f"{codec}main:\n    put n k0 | put m k0\nlp:\n    in f\n    cmp f nil\n    jeq done\n"
            "    mov jmp f\n    jeq yes\n    recall um\n    jmp lp\nyes:\n    recall up\n"
            "    jmp lp\ndone:\n    halt\n")


def test_a_mov_into_jmp_from_thin_random_codes_warns_and_a_dead_network_says_so() -> None:
    """valid17 A3: `mov jmp f` from f at 6 random neurons per symbol, then `jeq`: seed 10
    parted from the RVM (no gate open at tick 14) with no warning; it warns now, and not at
    16 per symbol, where it runs equal. valid17 B2: the unrecorded run said only "fault"
    where a recorded one says "tick 14: no gate open"; both say it now."""
    from neurovm.nvm import NVM
    from neurovm.nvm.capacity import CapacityWarning

    feed = ["eq", "ne", "eq", "eq", "ne", "ne", "eq", "ne", "eq", "eq", "ne", "eq", "nil"]
    thin = assemble(_mov_jmp_program(".codec f random x6\n"), "movjmp.nasm")
    with pytest.warns(CapacityWarning, match="'mov_f_jmp' writes jmp from random codes of 'f' at 6"):
        net = NVM(compile_program(thin, seed=10))
    plain, recorded = net.run(1, inputs=feed).result(0), net.run(1, inputs=feed, record=True).result(0)
    assert (recorded.outcome, recorded.ticks, recorded.message) == ("fault", 14, "tick 14: no gate open")
    assert (plain.outcome, plain.ticks, plain.message) == ("fault", 14, "tick 14: no gate open")
    program = assemble(_mov_jmp_program(".codec f random x16\n"), "movjmp.nasm")
    with warnings.catch_warnings():
        warnings.simplefilter("error", CapacityWarning)
        refs, run = run_both(program, torch.float32, seed=10, inputs=[feed])
    assert refs[0].final["n"] == "k7" and refs[0].final["m"] == "k5"  # 7 eq, 5 ne
    assert_same_runs(program, refs, run)


COUNT_SMALL = (".register h d0 d1 d2 eof\n.register y d0 d1 d2 eof\n.register end eof\n"
               ".register cnt k0 k1 k2 k3 k4 nil\n.mov h y\n.connection small y jmp default ne\n"
               ".memory small d0 eq\n.connection up cnt cnt default nil\n.memory up k0 k1\n"
               ".memory up k1 k2\n.memory up k2 k3\n.memory up k3 k4\n.codec y random {x}\n"
               "main:\n    put cnt k0\nloop:\n    in h\n    cmp h end\n    jeq done\n"
               "    mov y h\n    recall small\n    jne loop\n    recall up\n    jmp loop\n"
               "done:\n    halt\n")


def _refused_below_equal_at(text: str, reg: str, low: str, high: str, final: tuple[str, str],
                            match: str) -> None:
    """``text`` (a ``{codec}`` slot) with ``reg`` random at ``low`` per symbol is refused
    (``match``); at ``high`` it runs equal to the RVM on 3 seeds, ending with ``final``."""
    with pytest.raises(NeurovmError, match=match):
        assemble(text.format(codec=f".codec {reg} random {low}\n"), "f.nasm")
    program = assemble(text.format(codec=f".codec {reg} random {high}\n"), "f.nasm")
    for seed in range(3):
        refs, run = run_both(program, torch.float32, seed=seed)
        assert refs[0].final[final[0]] == final[1]
        assert_same_runs(program, refs, run)


def test_a_register_one_connection_upstream_of_the_jumps_needs_16_per_symbol_too() -> None:
    """valid17 A4: y -> x (recall cyx) -> jmp (recall isq), y random: at x4-x12 the noisy x
    recalled a noisy jmp (seed 8 at x12: jmp undecodable at tick 69) with no word, where
    the docs say a register feeding such a register needs 16 per symbol: refused now."""
    text = (".register y a b nil\n.register x a b nil\n.connection cyx y x default nil\n"
            ".memory cyx a a\n.memory cyx b b\n.connection isq x jmp default ne\n.memory isq a eq\n"
            "{codec}main:\n    put y a\n    recall cyx\n    recall isq\n    jeq yes\n    halt\n"
            "yes:\n    put y b\n    halt\n")
    _refused_below_equal_at(text, "y", "x8", "x16", ("y", "b"),
                            r"'y': 24 random neurons for 3 symbols, and connection "
                            r"'cyx' writes 'x', from which 'isq' recalls jmp.*x16")
    # valid18 A2/A3: y reaching x by a .mov, and z two connections up, parted the same way
    by_mov = text.replace(".connection cyx y x default nil\n.memory cyx a a\n.memory cyx b b\n",
                          ".mov x y\n").replace("recall cyx", "mov x y")
    with pytest.raises(NeurovmError, match=r"'y': 24 random neurons .* `mov x y` writes 'x', "
                       r"from which 'isq' recalls jmp"):
        assemble(by_mov.format(codec=".codec y random x8\n"), "m.nasm")
    two_up = (text.replace(".register y", ".register z a b nil\n.register y")
              .replace(".connection isq", ".connection czy z y default nil\n.memory czy a a\n"
                       ".memory czy b b\n.connection isq")
              .replace("    put y a\n", "    put z a\n    recall czy\n"))
    with pytest.raises(NeurovmError, match=r"'z': 24 random neurons .* connection 'czy', then "
                       r"connection 'cyx' writes 'x'"):
        assemble(two_up.format(codec=".codec z random x8\n"), "z.nasm")
    for prog in (by_mov, two_up):
        program = assemble(prog.format(codec=""), "h.nasm")  # Hadamard: no word, equal
        refs, run = run_both(program, torch.float32)
        assert refs[0].final["y"] == "b"
        assert_same_runs(program, refs, run)


def test_a_register_on_a_cycle_that_writes_jmp_warns_under_64_per_symbol() -> None:
    """valid19 A5: examples/linked_list.nasm with cur, nxt and prv random: cur's patterns go
    round cur -> nxt -> cur (`recall next`, `mov cur nxt`) and `mov jmp cur` feeds `rin`; at
    x16 and x32 some seeds parted with no word (one a wrong result, exit 0), at x64 none. It
    warns under 64 now, naming the cycle; at 64 it does not, and the runs equal the RVM's."""
    from neurovm.nvm.capacity import CapacityWarning

    text = (EXAMPLES / "linked_list.nasm").read_text()
    with pytest.warns(CapacityWarning, match=r"'mov_cur_jmp' writes jmp from random codes of "
                      r"'cur', whose patterns go round cur -> nxt -> cur, at 32 neurons.*x64"):
        compile_program(assemble(text + "".join(f".codec {r} random x32\n" for r in
                                                ("cur", "nxt", "prv")), "ll.nasm"), seed=14)
    program = assemble(text + "".join(f".codec {r} random x64\n" for r in ("cur", "nxt", "prv")),
                       "ll.nasm")
    for seed in (4, 14):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            refs, run = run_both(program, torch.float32, seed=seed)
        assert_same_runs(program, refs, run)


def test_a_fault_is_one_message_recorded_or_not(monkeypatch) -> None:
    """valid19 B3: `.codec jmp random x4` (refused now; built here with the rule lowered)
    faults at tick 63 on seed 0, where a bad `ipt` write leaves no gate open at tick 64. The
    unrecorded run said "tick 63: register 'ipt' undecodable", the recorded one (its
    recording ends before that write shows) "tick 64: no gate open". One message now."""
    import neurovm.asm.assembler as asm
    from neurovm.runner import run_program

    monkeypatch.setattr(asm, "JUMP_KEY_NEURONS", 1)
    text = (".register n " + " ".join(f"k{i}" for i in range(10)) + " nil\n"
            ".register m " + " ".join(f"k{i}" for i in range(10)) + " nil\n"
            ".connection dec n n default nil\n"
            + "".join(f".memory dec k{i + 1} k{i}\n" for i in range(9))
            + ".connection up m m default nil\n"
            + "".join(f".memory up k{i} k{i + 1}\n" for i in range(9))
            + ".codec jmp random x4\nmain:\n    put n k9 | put m k0\nloop:\n    cmp n k0\n"
            "    jeq done\n    recall dec\n    cmp n k5\n    jne loop\n    recall up\n"
            "    jmp loop\ndone:\n    halt\n")
    program = assemble(text, "j.nasm")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = [run_program(program, "nvm", record=r, seed=0) for r in (False, True)]
    assert run_program(program, "rvm").outcome == "halt"
    assert {(r.outcome, r.ticks, r.message) for r in runs} == {
        ("fault", 63, "tick 63: register 'ipt' undecodable")}


def test_the_cycle_and_chain_warnings_keep_off_programs_that_run_equal() -> None:
    """valid20 B2: heap_list with hv random at x16 asked for 64 per symbol (a cycle through
    the heap) but ran equal on 30 of 30 seeds: the cycle rule now needs a table the run
    rewrites (linked_list's `next`). valid20 C2: x random -> `recall f` -> y Hadamard ->
    `recall g` warned at x8 and ran equal on 20 of 20: a Hadamard middle register warns only
    where it keys a `cmp`. (Since prog33 a cycle through Hadamard registers warns under 64
    per symbol again, heap_list's among them: a random register swapped thirty times with a
    Hadamard one parted on 5 of 24 seeds at x32; at x64 heap_list has no word.)"""
    from neurovm.nvm.capacity import CapacityWarning

    heap = assemble((EXAMPLES / "heap_list.nasm").read_text() + ".codec hv random x64\n", "h.nasm")
    syms = " ".join(f"d{i}" for i in range(10)) + " nil"
    chain = assemble(f".register x {syms}\n.register y {syms}\n.register z {syms}\n"
                     ".connection f x y default nil\n.connection g y z default nil\n"
                     + "".join(f".memory f d{i} d{(i + 3) % 10}\n.memory g d{i} d{(i + 1) % 10}\n"
                               for i in range(10))
                     + ".codec x random x8\nmain:\n    put x d2\n    recall f\n    recall g\n"
                     "    halt\n", "c.nasm")
    for program in (heap, chain):
        for seed in range(2):
            with warnings.catch_warnings():
                warnings.simplefilter("error", CapacityWarning)
                refs, run = run_both(program, torch.float32, seed=seed)
            assert_same_runs(program, refs, run)
    assert refs[0].final["z"] == "d6"


HEAP_LABELS = """.heap 8
.register cnt c0 c1 c2 c3 c4 c5 c6 c7 c8
.connection up cnt cnt
""" + "".join(f".memory up c{i} c{(i + 1) % 9}\n" for i in range(9)) + """{codec}
main:
    put cnt c0
""" + "".join(f"    alloc\n    put hv {label}\n    mem\n" for label in ("la", "lb", "la", "lc", "lc")) + """go:
    rem
    jmp hv
la:
    recall up
    jmp next
lb:
    recall up
    recall up
    jmp next
lc:
    recall up
    recall up
    recall up
next:
    prv
    cmp hp nil
    jne go
    halt
"""


def test_recalls_from_random_codes_into_what_the_jumps_read_or_compare_warn() -> None:
    """valid20 A4: return labels on the heap, `rem` keyed by a random hp into hv, then `jmp
    hv`: at x16 one seed of 40 dropped its gates (a fault, no word); x24 and x32 ran equal on
    24 of 24. valid20 A3: `mov hp res` from a random res, `rem` into a random hv, `mov res hv`,
    `cmp res nil`: one seed of 32 faulted at x16 with no word; heap_list with hp, hv, val, head
    and seen random at x16 (`cmp hv r0`, hv filled by `mov hv head` from such patterns) parted
    silently on seed 9 of 24 and ran equal on 24 of 24 at x32. Both warn under 32 per symbol.
    (heap_list's head -> hp -> r0 -> head, through the Hadamard r0, also warns under 64 since
    prog33: that caution is let through at x32, every other warning is an error.)"""
    from neurovm.nvm.capacity import CapacityWarning

    heap = (EXAMPLES / "heap_list.nasm").read_text()
    five = "".join(f".codec {r} random x{{f}}\n" for r in ("hp", "hv", "val", "head", "seen"))
    jumps = "`rem` writes hv from random codes of 'hp' at 16 neurons per symbol"
    compares = "`cmp hv r0` compares 'hv', which a `mov` fills from patterns recalled from"
    cases = [(HEAP_LABELS.format(codec=".codec hp random x{f}"), jumps, "cnt", "c1"),
             (heap + five, compares, "seen", "z")]
    for text, says, register, final in cases:
        with pytest.warns(CapacityWarning, match=re.escape(says) + ".*give .* 32 or more"):
            compile_program(assemble(text.format(f=16), "p.nasm"), seed=0)
        program = assemble(text.format(f=32), "p.nasm")
        for seed in range(2):
            with warnings.catch_warnings():
                warnings.simplefilter("error", CapacityWarning)
                warnings.filterwarnings("ignore", r".* go round .*through the Hadamard",
                                        CapacityWarning)
                refs, run = run_both(program, torch.float32, seed=seed)
            assert_same_runs(program, refs, run)
            assert refs[0].final[register] == final


FREQ = """.register w apple pear fig plum eof nil
.register cnt k0 k1 k2 k3 k4 k5 k6 nil
.register end eof
.connection freq w cnt plastic default k0
.connection up cnt cnt default nil
""" + "".join(f".memory up k{i} k{i + 1}\n" for i in range(6)) + """.codec w random x{f}
main:
    in w
    cmp w end
    jeq done
    recall freq
    recall up
    store freq
    jmp main
done:
    put w pear
    recall freq
    halt
"""


def test_a_table_keyed_by_random_codes_that_stores_back_what_it_recalled_warns() -> None:
    """valid21 A1: a word counter (`recall freq`, `recall up`, `store freq`, keyed by a random
    w) gave wrong counts or faults with no word at x16 on 4 of 40 seeds (exit 0 on some), and
    with 10 words on 1 of 16 at x24; valid22 A4: 350 words, 2 of 32 at x32, none at x48-x64;
    A1: a `call` between the recall and the store; A2: counters in the heap's cells. Warned
    under 64 per symbol. A table whose stored values are `put` (counter.nasm's `stop`, 16 of
    16 equal at x16) does not warn."""
    from neurovm.nvm.capacity import CapacityWarning

    said = "is keyed by random codes of '{}' at {} neurons per symbol, and the run stores back"
    called = FREQ.replace("    recall up\n", "    call bump\n").replace(
        "done:", "bump:\n    recall up\n    ret\ndone:")  # (valid22 A1)
    heap = (".register w apple pear fig plum eof nil\n.register end eof\n.heap 6\n"  # (A2)
            ".connection slot w hp default nil\n" + "".join(
                f".memory slot {w} h{i}\n" for i, w in enumerate(("apple", "pear", "fig")))
            + ".connection up hv hv default nil\n.memory up nil k1\n.memory up k1 k2\n"
            ".memory up k2 k3\n.codec hp random x{f}\nmain:\n    in w\n    cmp w end\n"
            "    jeq done\n    recall slot\n    rem\n    recall up\n    mem\n    jmp main\n"
            "done:\n    halt\n")
    fed = FREQ.replace(".connection freq w cnt", ".register c fruit veg nil\n.connection cat w c"
                       " default nil\n.memory cat apple fruit\n.memory cat fig veg\n"
                       ".connection freq c cnt").replace("    recall freq\n    recall up",
                                                         "    recall cat\n    recall freq\n"
                                                         "    recall up")  # (valid22 A3)
    moved = fed.replace(".connection freq c cnt", ".register c2 fruit veg nil\n.mov c2 c\n"
                        ".connection freq c2 cnt").replace("    recall cat\n",
                                                           "    recall cat\n    mov c2 c\n")
    for text, key in ((fed, "c"), (moved, "c2")):  # (valid23 A2: a mov between)
        with pytest.warns(CapacityWarning, match=re.escape(
                f"the plastic table 'freq' is keyed by patterns recalled into '{key}' from "
                "random codes of 'w' at 16 neurons per symbol")):
            compile_program(assemble(text.format(f=16), "f.nasm"), seed=0)
    for text, f, table, key in ((FREQ, 16, "the plastic table 'freq'", "w"),
                                (FREQ, 32, "the plastic table 'freq'", "w"),
                                (called, 16, "the plastic table 'freq'", "w"),
                                (heap, 16, "the heap", "hp")):
        with pytest.warns(CapacityWarning, match=re.escape(f"{table} " + said.format(
                key, 16 if key == "hp" else f))):
            compile_program(assemble(text.format(f=f), "f.nasm"), seed=0)
    words = "apple pear apple fig pear apple plum apple fig pear pear eof".split()  # noqa: SIM905
    program = assemble(FREQ.format(f=64), "f.nasm")
    for seed in range(2):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            refs, run = run_both(program, torch.float32, seed=seed, inputs=[words])
        assert_same_runs(program, refs, run)
        assert refs[0].final["cnt"] == "k4"
    counter = (EXAMPLES / "counter.nasm").read_text() + ".codec num random x16\n"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compile_program(assemble(counter, "c.nasm"), seed=0)
    assert not [w for w in caught if "plastic table" in str(w.message)]


def test_a_branch_on_random_codes_in_a_program_with_a_real_table_warns() -> None:
    """valid22 A6: `cmp w yes` (w random), `jeq one`, `put loc p0`, `recall where` into a
    real register: the vector came back 1e-4 to 7e-4 off at x16 to x256 (no word, exit 0);
    the put is keyed by the branch's ipt. valid23 A1/A3: the same with nine `nop`s between,
    a `jmp` to the put, or a put into another register moved on. Warned at any size; not
    where the branch's own comparison is Hadamard (valid23 B1), and those run equal."""
    from neurovm.nvm.capacity import CapacityWarning

    text = (".register w yes no nil\n.register loc p0 p1 nil\n.register tmp p0 p1 nil\n"
            ".real pos 2\n.connection where loc pos default [0, 0]\n.memory where p0 [0.1, 0.25]\n"
            ".memory where p1 [0.2, -0.5]\n.memory where nil [0, 0]\n.mov loc tmp\n{codec}main:\n"
            "    in w\n    cmp {side} yes\n    jeq one\n{nops}    put loc p0\n    recall where\n"
            "    halt\none:\n{nops}    {put}\n    recall where\n    halt\n")
    said = ("`jeq one` jumps on patterns from random codes of 'w' (through 'jmp'), and the code "
            "it runs on into writes 'loc', the key of 'where' into the real register 'pos'")
    for f, nops, put in ((16, "", "put loc p1"), (256, "", "put loc p1"),
                         (16, "    nop\n" * 9, "put loc p1"),
                         (16, "", "put tmp p1\n    mov loc tmp")):
        with pytest.warns(CapacityWarning, match=re.escape(said)):
            compile_program(assemble(text.format(codec=f".codec w random x{f}\n", nops=nops,
                                                 side="w", put=put), "b.nasm"), seed=0)
    for codec, side in (("", "w"), (".codec jmp random x16\n", "w"),
                        (".register v yes no nil\n.codec v random x16\n", "w")):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            program = assemble(text.format(codec=codec, nops="", side=side, put="put loc p1"),
                               "b.nasm")
            refs, run = run_both(program, torch.float32, inputs=[["yes"]])
        assert_same_runs(program, refs, run)
        assert tuple(refs[0].final["pos"]) == (0.2, -0.5)


REAL_TABLE = (".register w yes no nil\n.register loc p0 p1 nil\n.real pos 2\n"
              ".connection where loc pos default [0, 0]\n.memory where p0 [0.1, 0.25]\n"
              ".memory where p1 [0.2, -0.5]\n.memory where nil [0, 0]\n")


def test_the_branch_rule_follows_the_flow_both_ways() -> None:
    """valid24 A1: the rule looked for the `cmp` within six addresses of the branch: eight
    `nop`s or six recalls between, `jmp` stashed in a register and moved back, a random
    register moved straight into `jmp`, or a dispatch table keyed by random codes into the
    register of a `jmp REG` gave real vectors up to 0.014 off with no word, at x16 to x256.
    valid24 B1: it warned where no key is written after the branch (the put before it, the
    key read in or popped), and those ran equal on every seed."""
    from neurovm.nvm.capacity import CapacityWarning

    tail = "    put loc p0\n    recall where\n    halt\none:\n    put loc p1\n    recall where\n    halt\n"
    warned = {
        "gap": "main:\n    in w\n    cmp w yes\n" + "    nop\n" * 8 + "    jeq one\n" + tail,
        "work": ".register n k0 k1 nil\n.connection up n n default k0\nmain:\n    in w\n"
                "    cmp w yes\n" + "    recall up\n" * 6 + "    jeq one\n" + tail,
        "stash": ".register r0\n.mov r0 jmp\nmain:\n    in w\n    cmp w yes\n    mov r0 jmp\n"
                 + "    nop\n" * 6 + "    mov jmp r0\n    jeq one\n" + tail,
        "movjmp": ".register v eq ne nil\n.mov jmp v\n.mov v w\nmain:\n    in w\n    mov v w\n"
                  "    mov jmp v\n    jeq one\n" + tail,
        "disp": ".register h\n.connection disp w h\n.memory disp yes one\n.memory disp no zero\n"
                ".memory disp nil zero\nmain:\n    in w\n    recall disp\n    jmp h\nzero:\n"
                + tail,
    }
    # valid25 A1-A3: the cmp in a called routine, jmp pushed and popped or kept in the heap,
    # the cmp 70 addresses up
    warned["routine"] = ("main:\n    in w\n    call test\n    jeq one\n" + tail
                         + "test:\n    cmp w yes\n    ret\n")
    warned["pushed"] = (".stack 4\nmain:\n    in w\n    cmp w yes\n    push jmp\n    nop\n"
                        "    pop jmp\n    jeq one\n" + tail)
    warned["heap"] = (".heap 2\n.mov hv jmp\nmain:\n    in w\n    alloc\n    cmp w yes\n"
                      "    mov hv jmp\n    mem\n    rem\n    mov jmp hv\n    jeq one\n" + tail)
    warned["far"] = "main:\n    in w\n    cmp w yes\n" + "    nop\n" * 70 + "    jeq one\n" + tail
    for name, body in warned.items():
        for f in (32, 64) if name == "disp" else (16, 64):  # (under 32 the jump rule's too)
            with pytest.warns(CapacityWarning, match="jumps on patterns from random codes of 'w'"):
                compile_program(assemble(REAL_TABLE + f".codec w random x{f}\n" + body,
                                         f"{name}.nasm"), seed=0)
    clean = {
        "before": ".register v yes no nil\nmain:\n    put loc p1\n    in w\n    cmp w yes\n"
                  "    jeq one\n    put v no\n    recall where\n    halt\none:\n    put v yes\n"
                  "    recall where\n    halt\n",
        "read": "main:\n    in w\n    cmp w yes\n    jeq one\n    in loc\n    recall where\n"
                "    halt\none:\n    in loc\n    recall where\n    halt\n",
        "popped": ".stack 4\n.program main main loc=p1\nmain:\n    push loc\n    in w\n"
                  "    cmp w yes\n    jeq one\n    pop loc\n    recall where\n    halt\none:\n"
                  "    pop loc\n    recall where\n    halt\n",
        # valid25 B1-B3: a `rin` on random codes, a key moved from a register put before the
        # branch, a key put after it but never recalled; b_subjeq: the branch in a routine,
        # the key put by the caller after the `ret`
        "rin": ".stack 4\n.mov jmp w\nmain:\n    in w\n    call sub\n    put loc p1\n"
               "    recall where\n    halt\nsub:\n    mov jmp w\n    rin\n    ret\n",
        "moved": ".register tmp p0 p1 nil\n.mov loc tmp\nmain:\n    put tmp p1\n    in w\n"
                 "    cmp w yes\n    jeq one\n    mov loc tmp\n    recall where\n    halt\n"
                 "one:\n    mov loc tmp\n    recall where\n    halt\n",
        "unread": "main:\n    put loc p1\n    recall where\n    in w\n    cmp w yes\n"
                  "    jeq one\n    put loc p0\n    halt\none:\n    put loc nil\n    halt\n",
        "returned": ".stack 4\nmain:\n    in w\n    call test\n    put loc p1\n"
                    "    recall where\n    halt\ntest:\n    cmp w yes\n    jeq out\nout:\n"
                    "    ret\n",
        # valid26 B1: the put after the jump overwritten clean before the recall
        "overread": "main:\n    in w\n    cmp w yes\n    jeq one\none:\n    put loc p0\n"
                    "    in loc\n    recall where\n    halt\n",
    }
    for name, body in clean.items():  # (the `rin` at x32: under it the rin rule warns)
        size = 32 if name == "rin" else 16
        program = assemble(REAL_TABLE + f".codec w random x{size}\n" + body, f"{name}.nasm")
        inputs = [["yes", "p0"]] if name == "read" else [["yes", "p1"]] if name == "overread" else [["yes"]]
        for seed in range(2):
            with warnings.catch_warnings():
                warnings.simplefilter("error", CapacityWarning)
                refs, run = run_both(program, torch.float32, seed=seed, inputs=inputs)
            assert_same_runs(program, refs, run)
            assert tuple(refs[0].final["pos"]) == ((0.1, 0.25) if name == "read" else (0.2, -0.5))
    with pytest.warns(CapacityWarning, match="'pos', with what ipt keys there"):  # (controls:
        compile_program(assemble(REAL_TABLE + ".codec w random x16\n" + clean["unread"].replace(
            "    put loc p0\n    halt\n", "    put loc p0\n    recall where\n    halt\n"),
            "u.nasm"), seed=0)  # recalled after all, or the key put, not moved, after it)


def test_the_rewritten_table_rule_follows_a_loop_back_edge() -> None:
    """valid24 A2: an in-place linked-list reversal on the heap (`rem`, `mov nx hv`, `mov cur
    nx`, `mov prev cur`, then `mov hv prev` and `mem` in the next iteration) faulted on one
    seed of 40 at x16 with only hp random and no word: the rule's scan ran up the code past
    the loop's top, not round its back edge. Warned under 64 per symbol now."""
    from neurovm.nvm.capacity import CapacityWarning

    text = (".heap 6\n.register cur h0 h1 h2 h3 h4 h5 nil\n.register prev h0 h1 h2 h3 h4 h5 nil\n"
            ".register nx h0 h1 h2 h3 h4 h5 nil\n.mov hp hv cur prev nx\n.codec hp random x{f}\n"
            "main:\n    put prev nil\nloop:\n    cmp cur nil\n    jeq done\n    mov hp cur\n"
            "    nxt\n    rem\n    mov nx hv\n    mov hv prev\n    mem\n    mov prev cur\n"
            "    mov cur nx\n    jmp loop\ndone:\n    halt\n")
    for f in (16, 32):
        with pytest.warns(CapacityWarning, match=re.escape(
                f"the heap is keyed by random codes of 'hp' at {f} neurons per symbol, and the "
                "run stores back")):
            compile_program(assemble(text.format(f=f), "rev.nasm"), seed=0)
    # valid25 A4: the recall in a called routine, 70 nops before the store, two tables
    # storing into each other, the count pushed and popped: faults at x16 with no word
    said = "the plastic table 'freq' is keyed by random codes of 'w' at 16 neurons per symbol"
    for old, new in (("    recall freq\n", "    call get\n"),
                     ("    store freq\n", "    nop\n" * 70 + "    store freq\n"),
                     ("    store freq\n", "    push cnt\n    pop cnt\n    store freq\n")):
        text = FREQ.replace(old, new).replace("done:", "get:\n    recall freq\n    ret\ndone:")
        with pytest.warns(CapacityWarning, match=re.escape(said)):
            compile_program(assemble(".stack 4\n" + text.format(f=16), "f.nasm"), seed=0)
    alternate = FREQ.replace(".connection up", ".connection fb w cnt plastic default k0\n"
                             ".connection up").replace(
        "    recall freq\n    recall up\n    store freq\n",
        "    recall freq\n    recall up\n    store fb\n    recall fb\n    store freq\n")
    with pytest.warns(CapacityWarning, match="is keyed by random codes of 'w' at 16"):
        compile_program(assemble(alternate.format(f=16), "f.nasm"), seed=0)
    # valid26 A1: the key two recalls away from the random codes (faults at x16, no word)
    two = FREQ.replace(".connection freq w cnt", ".register a fa fb nil\n.register c ca cb nil\n"
                       ".connection m1 w a default nil\n.memory m1 apple fa\n"
                       ".connection m2 a c default nil\n.memory m2 fa ca\n"
                       ".connection freq c cnt").replace(
        "    recall freq\n    recall up", "    recall m1\n    recall m2\n    recall freq\n    recall up")
    with pytest.warns(CapacityWarning, match="keyed by patterns recalled into 'c' from random "
                      "codes of 'w' at 16"):
        compile_program(assemble(two.format(f=16), "f.nasm"), seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CapacityWarning)
        compile_program(assemble(text.format(f=64), "rev.nasm"), seed=0)


def test_a_literal_a_register_holds_only_through_a_table_is_taken() -> None:
    """valid21 B1: `cmp r0 odd` / `put r0 even` / `cmp jmp yes`, where r0 (or jmp) holds odd,
    even or yes only as the values of a `.memory`, were refused as "not a symbol of any
    register" (a preset r0=odd was taken); they run, equal on both machines."""
    head = (".register num n0 n1 n2 nil\n.register r0\n.connection kind num r0 default other\n"
            ".memory kind n1 odd\n.memory kind n2 even\n.connection isit num jmp default no\n"
            ".memory isit n1 yes\n")
    branch = "    cmp r0 odd\n    jeq y\n    halt\ny:  put r0 even\n    halt\n"
    for code, register, final in (("put num n1\n    recall kind\n" + branch, "r0", "even"),
                                  ("put num n2\n    recall kind\n" + branch, "r0", "even"),
                                  ("put num n1\n    recall isit\n    cmp jmp yes\n    jeq y\n"
                                   + "    put num n0\n    halt\ny:  halt\n", "num", "n1")):
        program = assemble(head + "main:\n    " + code, "d.nasm")
        refs, run = run_both(program, torch.float32)
        assert_same_runs(program, refs, run)
        assert refs[0].final[register] == final
    with pytest.raises(NeurovmError, match="'odd' is neither a register nor a symbol"):
        assemble(".register r0\nmain:\n    cmp r0 odd\n    halt\n", "n.nasm")


def test_the_jump_rule_counts_only_what_the_program_runs_and_jmp_s_own_codes() -> None:
    """valid19 B2: a connection into jmp the program never recalls, or a `.mov` it never
    executes, in a program that never reads jmp, refused random codes at x8 ("the jumps read
    ipt from there"): accepted now, and equal. valid19 A4: `.codec jmp random x4` in a program
    that branches (jeq/jne recall ipt from jmp's codes) parted on one seed of 16 with no word:
    refused under 16 per symbol now; at 16 it runs equal, and with no branch x4 is taken."""
    unused = (".register x a b c nil\n.register out a b c nil\n.register y a b c nil\n"
              ".codec x random x8\n{decl}.connection cp x out default nil\n.memory cp a a\n"
              ".memory cp b b\nmain:\n    in x\n    recall cp\n    halt\n")
    for decl in (".connection isq x jmp default nil\n.memory isq a eq\n",
                 ".mov y x\n.connection isq y jmp default nil\n.memory isq a eq\n"):
        program = assemble(unused.format(decl=decl), "u.nasm")
        refs, run = run_both(program, torch.float32, seed=0, inputs=[["b"]])
        assert refs[0].final["out"] == "b"
        assert_same_runs(program, refs, run)
    read = unused.format(decl=".connection isq x jmp default ne\n.memory isq a eq\n").replace(
        "    halt\n", "    recall isq\n    jeq yes\n    halt\nyes:\n    put out c\n    halt\n")
    with pytest.raises(NeurovmError, match=r"'x': 32 random neurons for 4 symbols, and connection "
                       r"'isq' recalls jmp from it"):
        assemble(read, "r.nasm")
    count = (".register n k0 k1 k2 k3 k4 k5 nil\n.connection dec n n default nil\n"
             + "".join(f".memory dec k{i + 1} k{i}\n" for i in range(5)) + "{codec}"
             "main:\n    put n k5\nloop:\n    cmp n k0\n    jeq done\n    recall dec\n"
             "    jmp loop\ndone:\n    halt\n")
    _refused_below_equal_at(count, "jmp", "x4", "x16", ("n", "k0"),
                            r"'jmp': 12 random neurons for 3 symbols, and jeq, jne "
                            r"and rin recall ipt from its own codes.*x16")
    no_branch = ".register n k0 k1 nil\n.codec jmp random x4\nmain:\n    put n k1\n    cmp n k0\n    halt\n"
    program = assemble(no_branch, "nb.nasm")
    refs, run = run_both(program, torch.float32, seed=0)
    assert refs[0].final["jmp"] == "ne"
    assert_same_runs(program, refs, run)


def test_random_codes_upstream_of_a_real_table_s_keys_are_refused() -> None:
    """valid19 A2: x random -> `recall f` (or `mov y x`) -> y Hadamard -> `recall emb` into a
    real register: y decodes right, but its pattern is a recall of noisy keys, and the vectors
    came back 0.02-1.1 off at x8-x256 (float64 alike), exit 0. Refused now; all Hadamard, the
    same program runs equal."""
    text = (".register x s0 s1 s2 nil\n.register y s0 s1 s2 nil\n.real v 2\n{codec}{link}"
            ".connection emb y v\n.memory emb s0 [1,0]\n.memory emb s1 [2,-1]\n"
            ".memory emb s2 [0.5,3]\n.memory emb nil [0,0]\nmain:\n    put x s0\n    {op}\n"
            "    recall emb\n    halt\n")
    recall = {"link": ".connection f x y default nil\n.memory f s0 s1\n.memory f s1 s2\n"
                  ".memory f s2 s0\n", "op": "recall f"}
    by_mov = {"link": ".mov x y\n", "op": "mov y x"}
    for how, parts in (("connection 'f'", recall), ("`mov y x`", by_mov)):
        for factor in ("x16", "x256"):
            with pytest.raises(NeurovmError, match=rf"'x': random codes, and {how} writes 'y', the "
                               r"keys of 'emb' into the real register 'v'.*Hadamard"):
                assemble(text.format(codec=f".codec x random {factor}\n", **parts), "r.nasm")
        program = assemble(text.format(codec="", **parts), "r.nasm")
        refs, run = run_both(program, torch.float32)
        assert refs[0].final["v"] == ((2.0, -1.0) if parts is recall else (1.0, 0.0))
        assert_same_runs(program, refs, run)


REAL_HEAP = (".heap 8\n.register w s0 s1 s2 s3 s4 s5 nil\n.real v 2\n{codec}"
             ".connection emb hv v default [7, 7]\n"
             + "".join(f".memory emb s{i} [{i}, {-i / 2}]\n" for i in range(6))
             + ".memory emb nil [9, 9]\n.mov hv w\nmain:\n    in w\n    cmp w nil\n"
             "    jeq back\n    alloc\n    mov hv w\n    mem\n    jmp main\nback:\n    rem\n"
             "    recall emb\n    prv\n    cmp hp nil\n    jne back\n    halt\n")
REAL_CMP = (".register x s0 s1 s2 s3 s4 s5 nil\n.register r eq ne nil\n.real v 2\n{codec}"
            ".connection emb r v\n.memory emb eq [1, 0.5]\n.memory emb ne [-1, 0.25]\n"
            ".memory emb nil [0, 0]\n.mov r jmp\nmain:\nnext:\n    in x\n    cmp x s2\n"
            "    mov r jmp\n    recall emb\n    cmp x nil\n    jne next\n    halt\n")


def test_the_firmware_s_ways_into_a_real_table_s_keys_count_too() -> None:
    """valid20 A1: random hp, `rem` into hv, `recall emb` (hv -> a real register): vectors
    off at x16-x256, exit 0; A2: random x, `cmp x s2` into jmp, `mov r jmp`, `recall emb`:
    the same. The heap's recalls and `cmp` are ways as recalls and movs are: refused; all
    Hadamard, both run equal."""
    feed = ["s0", "s1", "s2", "s3", "s4", "s5", "nil"]
    for text, reg, how in ((REAL_HEAP, "hp", "`rem` writes 'hv'"),
                           (REAL_CMP, "x", r"`cmp x`, then `mov r jmp` writes 'r'")):
        with pytest.raises(NeurovmError, match=rf"'{reg}': random codes, and {how}, the keys of "
                           r"'emb' into the real register 'v'"):
            assemble(text.format(codec=f".codec {reg} random x64\n"), "r.nasm")
        program = assemble(text.format(codec=""), "r.nasm")
        refs, run = run_both(program, torch.float32, inputs=[feed])
        assert refs[0].outcome == "halt"
        assert_same_runs(program, refs, run)


def test_random_keys_of_a_register_the_jumps_read_need_16_per_symbol() -> None:
    """valid16 A2: `recall small` from a random y into jmp, then `jne`: at x6-x12 the noisy
    jmp recalled a noisy ipt and the NVM parted from the RVM (or faulted), exit 0. Under 16
    neurons per symbol it is refused at the .codec; at x16 every seed runs equal."""
    with pytest.raises(NeurovmError, match=r"'y': 24 random neurons for 4 symbols, and "
                       r"connection 'small' recalls jmp from it.*16 or more"):
        assemble(COUNT_SMALL.format(x="x6"), "c.nasm")
    program = assemble(COUNT_SMALL.format(x="x16"), "c.nasm")
    feed = ["d0", "d1", "d0", "d2", "d0", "eof"]
    for seed in range(4):
        refs, run = run_both(program, torch.float32, seed=seed, inputs=[feed])
        assert refs[0].final["cnt"] == "k3"
        assert_same_runs(program, refs, run)


def test_a_chain_across_connections_with_thin_random_codes_warns() -> None:
    """valid16 A1: a pattern recalled from random keys that keys the next recall of another
    connection (t0 into st, then t1 keyed by st) lost symbols at 6 neurons per symbol with
    no warning; the self-recall check follows one table at a time. It warns now, not at 16."""
    from neurovm.nvm.capacity import CapacityWarning

    text = (".register st s0 s1 s2\n.connection t0 st st\n.memory t0 s0 s0\n.memory t0 s1 s2\n"
            ".memory t0 s2 s1\n.connection t1 st st\n.memory t1 s0 s1\n.memory t1 s1 s0\n"
            ".memory t1 s2 s2\n.codec st random {x}\nmain:\n    put st s0\n    recall t1\n"
            "    recall t0\n    halt\n")
    with pytest.warns(CapacityWarning, match="'st' takes patterns recalled from random codes"):
        compile_program(assemble(text.format(x="x6"), "f.nasm"), seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compile_program(assemble(text.format(x="x16"), "f.nasm"), seed=0)


def test_a_plastic_real_table_that_can_store_values_float32_cannot_hold_warns() -> None:
    """valid18 A1: [1e5] recalled from one table and stored beside [0.1] in a plastic one
    gave 0.0996 for the 0.1 in float32, exit 0 (no replay sees what a run stores). Such a
    table warns now outside float64, where the run equals the RVM's; one of one magnitude
    does not warn."""
    from neurovm.nvm import NVM
    from neurovm.nvm.capacity import CapacityWarning

    text = (".register k a b c nil\n.register s p q nil\n.real v 1\n.connection big s v\n"
            ".memory big p [{m}]\n.memory big q [{m}]\n.memory big nil [{m}]\n"
            ".connection tab k v plastic\n.memory tab a [0.1]\n.memory tab b [0.1]\n"
            ".memory tab c [0.1]\n.memory tab nil [0.1]\n"
            "main:\n    put s p\n    recall big\n    put k a\n    store tab\n    put k b\n"
            "    recall tab\n    halt\n")
    program = assemble(text.format(m="1e5"), "rstore.nasm")
    with pytest.warns(CapacityWarning, match=r"plastic connection 'tab' into the real register 'v' "
                      r"can store values from 0.1 to 1e\+05.*--dtype float64"):
        NVM(compile_program(program), dtype=torch.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CapacityWarning)
        refs, run = run_both(program, torch.float64)
        assert refs[0].final["v"] == (0.1,)
        assert_same_runs(program, refs, run)
        NVM(compile_program(assemble(text.format(m="0.5"), "r.nasm")), dtype=torch.float32)


SWAP = (".register r0 s0 s1\n.register r1 s0 s1\n.codec r0 random {f}\n.codec r1 random {f}\n"
        ".mov r0 r1\nmain:\n    put r0 s0 | put r1 s1\n" + "    mov r0 r1 | mov r1 r0\n" * 30
        + "    halt\n")
PLASTIC_REAL = (".register w w0 w1 w2 w3 w4 w5 nil\n{codec}.real vec 2\n.register sel a b nil\n"
                ".connection src sel vec default [0, 0]\n.memory src a [1, 2]\n"
                ".memory src b [-3, 0.5]\n.connection keep w vec plastic default [0, 0]\nmain:\n"
                "    put sel a | put w w0\n    recall src\n    store keep\n"
                "    put sel b | put w w1\n    recall src\n    store keep\n"
                "    put w w0\n    recall keep\n    put w w1\n    recall keep\n    halt\n")


def test_cycles_rins_and_plastic_real_tables_on_random_codes_warn() -> None:
    """valid27 B3: two random registers swapped by movs thirty times parted at x16 (seed 2:
    r1 took r0's value, a swap cannot duplicate one) with no word; B5: countdown's `rin` on
    a random jmp at x16 dropped its gates (seed 2); B2: a plastic table into a real register
    keyed by random codes gave vectors 0.25 off at x64 (0.1 at x256). Each warns now, and
    the program past the bound (x64, x32, Hadamard keys) runs equal with no word. B7: a
    chain warning named the heap's `__hnx`, which a program without `nxt` never recalls."""
    from neurovm.nvm.capacity import CapacityWarning

    countdown = (EXAMPLES / "countdown.nasm").read_text().replace(
        "main:", ".codec jmp random F\nmain:", 1)
    heap = (".heap 12\n.register v yes no maybe nil\n.mov hv v\n.codec hp random x8\nmain:\n"
            + "".join(f"    put hp h{i} | put hv {('yes', 'no', 'maybe')[i % 3]}\n    mem\n"
                      for i in range(12))
            + "".join(f"    put hp h{i}\n    rem\n" for i in range(12)) + "    halt\n")
    for thin, said, wide in (
            (SWAP.format(f="x16"), "the patterns of 'r0' go round r0 -> r1 -> r0",
             SWAP.format(f="x64")),
            (countdown.replace(" F\n", " x16\n"),
             "`rin` recalls ipt from jmp, and 'jmp' holds random",
             countdown.replace(" F\n", " x32\n")),
            (PLASTIC_REAL.format(codec=".codec w random x64\n"),
             "the plastic table 'keep' stores vectors of the real register 'vec' under random",
             PLASTIC_REAL.format(codec=""))):
        program = assemble(thin, "thin.nasm")
        with pytest.warns(CapacityWarning, match=re.escape(said)):
            refs, run = run_both(program, torch.float32, seed=2)
        assert first_divergence(refs[0].trace, run.trace(0)) is not None  # (it does part)
        program = assemble(wide, "wide.nasm")
        for seed in range(3):
            with warnings.catch_warnings():
                warnings.simplefilter("error", CapacityWarning)
                refs, run = run_both(program, torch.float32, seed=seed)
            assert_same_runs(program, refs, run)
    program = assemble(heap, "heap.nasm")
    for seed in range(3):  # (the traces: the heap's never-stored cell `nil` reads back '?'
        with warnings.catch_warnings(record=True) as caught:  # at the end: B1's stores
            warnings.simplefilter("always")  # into thin random keys, which warn)
            refs, run = run_both(program, torch.float32, seed=seed)
        said = [str(w.message) for w in caught if w.category is CapacityWarning]
        assert said and all("the code stores into the heap, keyed by random codes of 'hp'" in t
                            for t in said), said
        assert first_divergence(refs[0].trace, run.trace(0)) is None
        assert run.result(0).final == refs[0].final and refs[0].final["hv"] == "maybe"


INTERP = """.heap 16
.register pc p0 p1 p2 p3 p4 p5 p6 p7 p8 nil
.register tgt p0 p1 p2 p3 p4 p5 p6 p7 p8 nil
.register op i_load i_out i_dec i_jnz i_dbl i_halt nil
.register acc v0 v1 v2 v3 v4 v5 v6 v7 v8 v9 v10 nil
.connection code pc op default i_halt
.connection argv pc acc default nil
.memory argv p0 v5
.connection argp pc tgt default nil
.memory argp p3 p1
.connection nextpc pc pc default nil
.connection decv acc acc default nil
.connection dbl acc acc default nil
.mov pc tgt
.mov hv acc
""" + "".join(f".memory code p{i} {op}\n" for i, op in enumerate(
    ["i_load", "i_out", "i_dec", "i_jnz", "i_out", "i_dbl", "i_out", "i_halt"])) + "".join(
    f".memory nextpc p{i} p{i + 1}\n" for i in range(8)) + "".join(
    f".memory decv v{i} v{i - 1}\n" for i in range(1, 6)) + "".join(
    f".memory dbl v{i} v{2 * i}\n" for i in range(6)) + """PC_CODEC
main:
    put pc p0 | put acc nil
fetch:
    recall code
    call op
    jmp fetch
i_load:
    recall argv | recall nextpc
    ret
i_out:
    alloc | mov hv acc
    mem | recall nextpc
    ret
i_dec:
    recall decv | recall nextpc
    ret
i_dbl:
    recall dbl | recall nextpc
    ret
i_jnz:
    cmp acc v0
    jeq jnz_fall
    recall argp
    mov pc tgt
    ret
jnz_fall:
    recall nextpc
    ret
i_halt:
    halt
"""


def test_thin_stored_tables_and_walked_jump_keys_warn() -> None:
    """valid27 B1: twelve `put` values stored under random keys at x8 and read back parted
    on 3 of 16 seeds (seed 5: `no` read back as `none`) with no word; at x16 none of 16.
    valid27 B6: a bytecode interpreter whose pc, walked by `nextpc`, keys the label table
    that `call op` jumps through parted at x32 on 3 of 16 seeds (seed 5 halted early, exit
    0); at x64 16 of 16 ran equal. Each warns now; past the bound, equal and silent."""
    from neurovm.nvm.capacity import CapacityWarning

    def table(f: str) -> str:
        vals = "yes maybe yes no yes no no no maybe no yes yes".split()  # noqa: SIM905
        return (".register x " + " ".join(f"k{i}" for i in range(12)) + "\n"
                ".register y yes no maybe none\n" + f".codec x random {f}\n"
                ".connection t x y plastic default none\nmain:\n"
                + "".join(f"    put x k{i} | put y {v}\n    store t\n" for i, v in enumerate(vals))
                + "".join(f"    put x k{i}\n    recall t\n" for i in range(12)) + "    halt\n")

    for thin, said, wide in (
            (table("x8"), "the code stores into the plastic table 't', keyed by random codes",
             table("x16")),
            (INTERP.replace("PC_CODEC", ".codec pc random x32"),
             "'code' writes op from random codes of 'pc', whose patterns go round pc -> pc",
             INTERP.replace("PC_CODEC", ".codec pc random x64"))):
        program = assemble(thin, "thin.nasm")
        with pytest.warns(CapacityWarning, match=re.escape(said)):
            refs, run = run_both(program, torch.float32, seed=5)
        assert first_divergence(refs[0].trace, run.trace(0)) is not None  # (it does part)
        program = assemble(wide, "wide.nasm")
        for seed in (0, 5, 11):
            with warnings.catch_warnings():
                warnings.simplefilter("error", CapacityWarning)
                refs, run = run_both(program, torch.float32, seed=seed)
            assert_same_runs(program, refs, run)


def _movkey(f: str) -> str:
    """valid28 C6: a plastic table keyed by a Hadamard k that `mov k w` fills from a random w."""
    import random

    draw = random.Random(3)  # (the campaign's values)
    vals = [draw.choice(["yes", "no", "maybe"]) for _ in range(24)]
    return ("".join(f".register {r} " + " ".join(f"k{i}" for i in range(24)) + "\n"
                    for r in ("w", "k"))
            + f".register y yes no maybe none\n.codec w random {f}\n.mov w k\n"
            ".connection t k y plastic default none\nmain:\n"
            + "".join(f"    put w k{i} | put y {v}\n    mov k w\n    store t\n"
                      for i, v in enumerate(vals))
            + "".join(f"    put w k{i}\n    mov k w\n    recall t\n" for i in range(24))
            + "    halt\n")


def _walkstore(f: str, n: int = 31) -> str:
    """valid28 C7: a plastic table keyed by a random x that a self-recall table walks."""
    return (".register x " + " ".join(f"k{i}" for i in range(n)) + f"\n.codec x random {f}\n"
            ".register y yes no maybe none\n.connection nxt x x\n"
            + "".join(f".memory nxt k{i} k{(i + 1) % n}\n" for i in range(n))
            + ".register cnt " + " ".join(f"c{i}" for i in range(n)) + f"\n.register last c{n - 1}\n"
            ".connection up cnt cnt\n" + "".join(f".memory up c{i} c{i + 1}\n" for i in range(n - 1))
            + ".connection t x y plastic default none\nmain:\n"
            f"    put x k0 | put cnt c0 | put last c{n - 1}\nw:\n    in y\n    store t\n"
            "    recall nxt | recall up\n    cmp cnt last\n    jne w\n    put x k0 | put cnt c0\n"
            "r:\n    recall t\n    recall nxt | recall up\n    cmp cnt last\n    jne r\n    halt\n")


def test_valid28_keys_moved_or_walked_jumps_moved_and_both_sides_of_rin_warn() -> None:
    """valid28 C6: the stored-table rule looked only at tables keyed by a random register,
    not by one a mov fills from random codes (x8: 4 of 40 seeds parted silently; seed 12
    faulted); C7: keys a self-recall table walks parted far above its bound (31 keys at x16:
    8 of 16 silent; 2 of 40 at x32); C4: an interpreter's walked pc moved into pc2, which
    keys the label table (2 of 32 at x32); C5: `rin` with both num and jmp random, 60 levels
    deep (4 of 32 at x32); C2: a cycle through plastic tables the code never stores (7 of 16
    at x16). Each warns now; the moved key past its bound runs equal and silent."""
    import random

    from neurovm.nvm.capacity import CapacityWarning

    draw = random.Random(4)  # (the campaign's input)
    inputs = [[draw.choice(["yes", "no", "maybe"]) for _ in range(31)]]
    for thin, said, seed, feed in (
            (_movkey("x8"), ("the plastic table 't', keyed by random codes of 'w' (24 symbols, "
                             "through 'k') at 8"), 12, None),
            (_walkstore("x16"), ("keyed by random codes of 'x' (31 symbols, walked by x -> x "
                                 "('nxt')) at 16 neurons per symbol"), 0, inputs)):
        program = assemble(thin, "thin.nasm")
        with pytest.warns(CapacityWarning, match=re.escape(said)):
            refs, run = run_both(program, torch.float32, seed=seed, inputs=feed and inputs)
        assert first_divergence(refs[0].trace, run.trace(0)) is not None  # (it does part)
    program = assemble(_movkey("x16"), "wide.nasm")
    for seed in (0, 12):
        with warnings.catch_warnings():
            warnings.simplefilter("error", CapacityWarning)
            refs, run = run_both(program, torch.float32, seed=seed)
        assert_same_runs(program, refs, run)
    moved = (".register pc2 p0 p1 p2 p3 p4 p5 p6 p7 p8 nil\n" + INTERP).replace(
        "PC_CODEC", ".mov pc2 pc\n.codec pc random x32\n.codec pc2 random x32\n").replace(
        ".connection code pc op", ".connection code pc2 op").replace(
        "fetch:\n    recall code", "fetch:\n    mov pc2 pc\n    recall code")
    countdown = (EXAMPLES / "countdown.nasm").read_text().replace(
        "main:", ".codec jmp random x32\n.codec num random x32\nmain:", 1)
    syms = " ".join(f"s{i}" for i in range(20))
    plastic = (f".register a {syms}\n.register b {syms}\n.codec a random x16\n"
               ".codec b random x16\n.connection f a b plastic\n.connection g b a\n"
               + "".join(f".memory f s{i} s{(i * 7 + 3) % 20}\n.memory g s{i} s{(i * 3 + 1) % 20}\n"
                         for i in range(20))
               + "main:\n    put a s0\n" + "    recall f\n    recall g\n" * 10 + "    halt\n")
    for text, said in ((moved, ("'code' writes op from random codes of 'pc2', whose patterns "
                                "go round pc -> pc ('nextpc'), moved into 'pc2', at 32")),
                       (countdown, "give 'jmp' 64 or more per symbol"),
                       (plastic, "the patterns of 'a' go round a -> b -> a")):
        with pytest.warns(CapacityWarning, match=re.escape(said)):
            compile_program(assemble(text, "w.nasm"), seed=0)
