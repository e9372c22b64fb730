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


def test_a_batch_s_first_divergence_sees_a_nan_and_vectors_of_another_length() -> None:
    """X2: ``NVMRun.first_divergence`` (the vectorized check) compared real registers by
    ``|want - got| > atol``, False for a NaN: weights that recall NaN into a real register
    were no divergence there, where :func:`neurovm.trace.first_divergence` names the tick;
    and an expected trace whose vectors have another length was torch's RuntimeError."""
    import torch

    program = assemble(REAL_STORE)
    expected = run_rvm(program).trace
    nvm = NVM(compile_program(program))
    assert nvm.run(1, record=True).first_divergence(0, expected) is None
    for bad in (float("nan"), float("inf")):
        w = nvm.weights["pose"].clone()
        w[0, :] = bad
        run = nvm.run(1, weights={"pose": w}, record=True)
        full = first_divergence(expected, run.trace(0))
        assert full is not None and full["tick"] == 3 and full["register"] == "jnt"
        fast = run.first_divergence(0, expected)
        assert fast is not None  # (a NaN is equal to nothing, itself too: compare the rest)
        assert {k: fast[k] for k in ("tick", "register", "expected")} == {
            k: full[k] for k in ("tick", "register", "expected")}
    shorter = assemble(REAL_STORE.replace(".real jnt 3", ".real jnt 2")
                       .replace("[1,2.5,-0.3]", "[1,2.5]").replace("[0,0,4]", "[0,4]")
                       .replace("[0,0,0]", "[0,0]"))
    other = run_rvm(shorter).trace
    with torch.no_grad():
        got = nvm.run(1, record=True).first_divergence(0, other)
    assert got == first_divergence(other, nvm.run(1, record=True).trace(0))
    assert got is not None and got["register"] == "jnt" and got["tick"] == 0


FAIL = {"bases": 7,
        "start": [["b0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []],
        "goal": [["b0", "b4"], ["b1"], [], ["b2", "b3"], [], [], []]}


def test_compare_compares_the_final_memories_too(tmp_path, monkeypatch) -> None:
    """X4: `compare` checked the traces alone: an NVM whose final `obj_at` parted from the
    RVM's, every tick's registers equal, was "traces equal" with exit 0 (`run --machine
    both` has said "final memories differ", exit 1, since valid29 F2)."""
    import json

    from clihelp import invoke
    from neurovm import episode

    prob = tmp_path / "fail.json"
    prob.write_text(json.dumps(FAIL))
    code, out, _ = invoke("compare", str(prob), "--json")
    got = json.loads(out)
    assert code == 0 and got["traces_equal"] and got["memories_equal"]
    assert got["first_memory_divergence"] is None
    real = episode.run_machine

    def run_machine(problem, which="rvm", *args, **kwargs):
        res = real(problem, which, *args, **kwargs)
        if which == "nvm":
            res.memories["obj_at"] = {**res.memories["obj_at"], "l0_3": "b9"}
        return res

    monkeypatch.setattr(episode, "run_machine", run_machine)
    code, out, _ = invoke("compare", str(prob), "--json")
    got = json.loads(out)
    assert code == 1 and got["traces_equal"] and not got["memories_equal"]
    assert got["first_memory_divergence"]["connection"] == "obj_at"
    assert got["first_memory_divergence"]["got"] == "b9"
    code, _, err = invoke("compare", str(prob))
    assert code == 1 and "traces equal at every tick" in err
    assert "final memories differ: obj_at[l0_3] holds" in err and "b9 on the NVM" in err


def test_a_written_trace_reads_back_equal(tmp_path) -> None:
    """X5: ``Trace.to_json`` (and `run --trace --json`) wrote traces nothing read back; a
    saved run could not be compared with ``first_divergence`` (a hand-made reader's lists
    for real values were never equal to the tuples). ``Trace.from_json`` reads them."""
    import json

    import pytest

    from clihelp import ROOT, invoke
    from neurovm.asm import assemble_file
    from neurovm.trace import Trace

    echo = assemble_file(ROOT / "examples" / "echo.nasm")
    real = assemble(REAL_STORE)
    traces = [(echo, run_rvm(echo, inputs=["a", "b", "eof"]).trace),
              (echo, run_program(echo, "nvm", inputs=["a"], record=True).trace),  # a fault
              (echo, run_rvm(echo, inputs=["a", "b", "eof"], max_ticks=5).trace),  # limit
              (real, run_program(real, "nvm", record=True).trace)]  # float32 vectors
    for program, tr in traces:
        for written in (tr.to_json(program), tr.to_json()):
            back = Trace.from_json(json.loads(json.dumps(written)))
            assert back == tr and first_divergence(tr, back) is None
    src = tmp_path / "real.nasm"
    src.write_text(REAL_STORE)
    code, out, _ = invoke("run", str(src), "--machine", "both", "--trace", "--json")
    got = json.loads(out)
    assert code == 0
    assert Trace.from_json(got["rvm"]["trace"]) == run_rvm(real).trace
    assert Trace.from_json(got["nvm"]["trace"]) == traces[-1][1]
    assert Trace.from_json(got["nvm"]["trace"]).value(3, "jnt") == traces[-1][1].value(3, "jnt")
    window = {**traces[0][1].to_json(), "start": 0}  # as `neurovm trace --json` writes one
    bad = [window, {"registers": ["a"], "rows": [{"values": [1], "gates": []}]},
           {"registers": ["a"], "rows": [{"tick": 1, "values": ["x"], "gates": []}]},
           {"registers": ["a"], "rows": [], "outcome": "boom"}]
    for data in bad:
        with pytest.raises(ValueError, match="not a trace as Trace.to_json writes it"):
            Trace.from_json(data)
    with pytest.raises(TypeError, match="registers and rows"):
        Trace.from_json([])


def test_a_run_stopped_by_check_every_does_not_say_no_gate_was_open() -> None:
    """X6: ``NVM.run(check_every=N)`` stopping where a register holds no symbol said
    "no gate open at tick 3, register 'v' undecodable", though every tick had its gates
    (the RVM: an unbound key at tick 2); it names the check now."""
    program = assemble(".register k p q\n.register v u w nil\n.connection t k v\n"
                       ".memory t p u\nmain:\n    put k q\n    recall t\n"
                       + "    nop\n" * 6 + "    halt\n")
    assert run_rvm(program).message.startswith("tick 2: recall of unbound key 'q' in t")
    nvm = NVM(compile_program(program))
    for every, tick in ((1, 3), (2, 4)):
        res = nvm.run(1, check_every=every).result(0)
        assert (res.ticks, res.outcome) == (tick, "fault")
        assert "no gate open" not in res.message
        assert res.message == (f"register 'v' undecodable at tick {tick} (check_every); a "
                               "recorded run (--trace) finds the tick of the fault")


def test_memories_given_to_the_rvm_are_checked_as_the_vectors_they_must_be() -> None:
    """X8: ``run_rvm(program, memories=...)`` took a vector of strings, bools or NaN for a
    real register (its trace then held ('a', 'b', 'c') in ``jnt``; ints stayed ints beside
    the NVM's floats), said "must be 3 numbers" of [1, 2, 3], and a table given as a list,
    or a connection named by a number, was an AttributeError or a KeyError."""
    import math

    import pytest

    from neurovm.errors import NeurovmError

    program = assemble(REAL_STORE)
    res = run_rvm(program, memories={"pose": {"p0": (1, 2, 3)}})
    assert res.trace.value(3, "jnt") == (1.0, 2.0, 3.0)
    assert all(isinstance(x, float) for x in res.trace.value(3, "jnt"))
    assert res.memories == {"keep": {"p0": (1.0, 2.0, 3.0)}}
    for vector in [("a", "b", "c"), (True, 2, 3), (math.nan, 2, 3), (1, 2), [1, 2, 3]]:
        with pytest.raises(NeurovmError, match=r"must be a tuple of 3 finite numbers, got"):
            run_rvm(program, memories={"pose": {"p0": vector}})
        with pytest.raises(NeurovmError, match=r"must be a tuple of 3 finite numbers"):
            compile_program(program, memories={"pose": {"p0": vector}})
    with pytest.raises(TypeError, match=r"memories\['pose'\] must be a dict"):
        run_rvm(program, memories={"pose": [("p0", (1.0, 2.0, 3.0))]})
    with pytest.raises(NeurovmError, match="unknown connection 5"):
        run_rvm(program, memories={5: {}})


def test_an_rvm_stopped_by_an_error_does_not_run_on_from_there() -> None:
    """X9: ``RVM.run(on_tick=5)`` failed at the first tick with Python's "'int' object is
    not callable"; and an RVM whose run an error stopped (``on_tick`` raising, an input no
    register can hold) ran again from the tick it stopped at, its trace's row 0 that tick's
    state (an RVM runs once, B30-A8)."""
    import pytest

    from clihelp import ROOT
    from neurovm.asm import assemble_file
    from neurovm.errors import NeurovmError
    from neurovm.rvm import RVM

    program = assemble_file(ROOT / "examples" / "countdown.nasm")
    with pytest.raises(TypeError, match="on_tick must be a function"):
        RVM(program).run(on_tick=5)
    rvm = RVM(program)

    def stop(tick: int, state: dict) -> None:
        if tick == 3:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        rvm.run(on_tick=stop)
    with pytest.raises(ValueError, match="an RVM runs once"):
        rvm.run()
    echo = assemble_file(ROOT / "examples" / "echo.nasm")
    rvm = RVM(echo, inputs=["a", "zz"])
    with pytest.raises(NeurovmError, match="input 'zz' for register 'r0'"):
        rvm.run()
    with pytest.raises(ValueError, match="an RVM runs once"):
        rvm.run()
    assert RVM(program).run(on_tick=lambda tick, state: None).ticks == 68


def test_a_recorded_episode_that_faults_keeps_only_the_poses_before_its_fault() -> None:
    """X10: ``machine_commands(..., trace=True).result(i)`` put every pose write of the run
    back into ``outputs["tar"]``, past the fault: with the ``to`` table zeroed the NVM's
    result on docs/example.json faults at tick 71 with no joint command, and still listed
    25 poses up to tick 579. Its outputs now end where the result's do, as
    ``NVMRun.result`` filters them."""
    import torch

    from neurovm.blocks.problem import Problem
    from neurovm.episode import machine_commands
    from neurovm.episode.machine import restack_nvm

    problem = Problem.from_json(FAIL)
    nvm = restack_nvm(problem.bases, problem.max_height, "none")
    weights = {"to": torch.zeros_like(nvm.weights["to"])}
    res = machine_commands([problem], "nvm", weights=weights, trace=True).result(0)
    assert res.outcome == "fault" and res.trace.ticks == res.ticks
    assert all(t < res.ticks for t, _ in res.outputs["jnt"])
    assert res.outputs["tar"] and all(t < res.ticks for t, _ in res.outputs["tar"])
    assert all(isinstance(pose, str) for _, pose in res.outputs["tar"])
    plain = machine_commands([problem], "nvm").result(0)  # compiled weights: every pose
    assert plain.outcome == "halt" and len(plain.outputs["tar"]) == len(plain.outputs["jnt"])


def test_memories_read_back_from_run_json_compare_as_the_runs_did(tmp_path) -> None:
    """X11: the memories `run --json` prints hold real vectors as lists, and
    ``first_memory_divergence`` compared lists exactly and as symbols: the two machines'
    memories read back from one `run --machine both --json` (memories_equal: true) parted
    at keep[p0] (-0.3 against float32's -0.30000007) and at keys only the NVM lists."""
    import json

    import pytest

    from clihelp import invoke
    from neurovm.trace import first_memory_divergence

    src = tmp_path / "real.nasm"
    src.write_text(REAL_STORE)
    code, out, _ = invoke("run", str(src), "--machine", "both", "--json")
    got = json.loads(out)
    assert code == 0 and got["memories_equal"]
    rvm, nvm = got["rvm"]["memories"], got["nvm"]["memories"]
    assert nvm["keep"]["p0"] != rvm["keep"]["p0"]  # float32's -0.3 is not float64's
    assert first_memory_divergence(rvm, nvm) is None
    assert first_memory_divergence(rvm, run_program(assemble(REAL_STORE), "nvm").memories) is None
    nvm["keep"]["p1"] = [0.0, 0.5, 0.0]
    assert first_memory_divergence(rvm, nvm) == {"connection": "keep", "key": "p1",
                                                 "expected": None, "got": [0.0, 0.5, 0.0]}
    with pytest.raises(ValueError, match="neither a symbol nor a vector"):
        first_memory_divergence({"keep": {"p0": 5}}, {})
