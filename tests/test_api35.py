"""api35: the Python library as a notebook or script uses it. Bad arguments are refused by
name (ValueError, TypeError or NeurovmError, one line), not failed on inside numpy, torch or
Python, and never taken into a silently wrong result; valid ones of other array kinds give
the answer the plain kind gives (checked against the RVM or a hand computation)."""

from __future__ import annotations

import math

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


# ------------------------------------------------------------------ X2: devices and seeds
# NVM(device="mps") on a machine without one was torch's RuntimeError "PyTorch is not linked
# with support for mps devices" (and so machine_commands and run_program); cuda:7 of one GPU
# and cpu:3 were taken where --device refuses them. run_program(machine="rvm") took seed="x",
# device=[] and record="y" unread, which machine_commands refuses for either machine.


def test_a_device_this_machine_lacks_is_one_value_error_as_for_device(monkeypatch) -> None:
    import torch

    from clihelp import assert_one_line_error, invoke
    from neurovm.asm import assemble_file
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands
    from neurovm.nvm import NVM, compile_program
    from neurovm.nvm.network import device_missing
    from neurovm.runner import run_program

    program = assemble_file(str(ROOT / "examples" / "countdown.nasm"))
    compiled = compile_program(program)
    problem = sample_problem(np.random.default_rng(0), 3, 5)
    mps = getattr(torch.backends, "mps", None)
    if mps is None or not mps.is_available():
        for call in (lambda: NVM(compiled, device="mps"),
                     lambda: run_program(program, "nvm", device="mps"),
                     lambda: machine_commands([problem], "nvm", sim="none", device="mps")):
            with pytest.raises(ValueError, match=r"^device 'mps': this machine has no MPS "
                                                 r"device; use cpu$"):
                call()
        assert_one_line_error(*invoke("run", str(ROOT / "examples" / "countdown.nasm"),
                                      "--device", "mps")[::2], "'mps': this machine has no MPS "
                                                               "device; use --device cpu")
    with pytest.raises(ValueError, match=r"device 'cpu:3': the CPU device is cpu \(or cpu:0\)"):
        NVM(compiled, device="cpu:3")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    assert device_missing(torch.device("cuda:7")) == (
        "this machine has 1 CUDA device(s), cuda:0..cuda:0")
    assert device_missing(torch.device("cuda:0")) is None
    assert device_missing(torch.device("cpu")) is None


def test_run_program_checks_what_the_rvm_does_not_read() -> None:
    from neurovm.asm import assemble_file
    from neurovm.runner import run_program
    from neurovm.rvm import run_rvm

    program = assemble_file(str(ROOT / "examples" / "countdown.nasm"))
    for machine in ("rvm", "nvm"):
        for kw, kind, words in (({"seed": "x"}, TypeError, "seed must be an integer"),
                                ({"seed": -1}, ValueError, "seed must be an integer"),
                                ({"device": []}, TypeError, "device must be a torch device"),
                                ({"record": "y"}, TypeError, "record must be True or False")):
            with pytest.raises(kind, match=words):
                run_program(program, machine, **kw)
    ref = run_rvm(program)
    got = run_program(program, "rvm", seed=np.int64(3), device="cuda")  # (the RVM: no torch)
    assert (got.final, got.ticks) == (ref.final, ref.ticks) == (ref.final, 68)


# ------------------------------------------------------------------ X3: Trace.from_json
# A written trace read back took rows of no trace any run writes: registers named twice
# (first_divergence then compared a column under another's name), no rows at all (a trace
# of ticks == -1) and a row's tick true or 1.0 for 1.


def test_trace_from_json_refuses_what_no_run_writes() -> None:
    import copy
    import json

    from neurovm.asm import assemble_file
    from neurovm.rvm import run_rvm
    from neurovm.trace import Trace, first_divergence

    program = assemble_file(str(ROOT / "examples" / "countdown.nasm"))
    trace = run_rvm(program).trace
    data = json.loads(json.dumps(trace.to_json(program)))
    back = Trace.from_json(data)
    assert back == trace and first_divergence(trace, back) is None and back.ticks == 68

    def changed(edit):
        d = copy.deepcopy(data)
        edit(d)
        return d

    regs = data["registers"]
    cases = [
        (changed(lambda d: d.__setitem__("registers", [regs[0], regs[0], *regs[2:]])),
         "register 'ipt' twice"),
        (changed(lambda d: d.__setitem__("rows", [])), "no rows"),
        (changed(lambda d: d["rows"][1].__setitem__("tick", True)), "row 1 "),
        (changed(lambda d: d["rows"][1].__setitem__("tick", 1.0)), "row 1 "),
    ]
    for bad, words in cases:
        with pytest.raises(ValueError, match=r"^not a trace as Trace.to_json writes it: .*"
                                             + words):
            Trace.from_json(bad)
    no_ticks = changed(lambda d: [row.pop("tick") for row in d["rows"]])
    assert Trace.from_json(no_ticks) == trace  # (tick is optional; its place is its number)


# ------------------------------------------------------------------ X4: MachineRun.result
# machine_commands(...).result(i) of the RVM took -1 as the last problem and True as 1, and
# "0" or 2 of 2 failed inside its list ("list indices must be integers"); the NVM's refused
# them. Now both refuse them by name, and a numpy integer is taken.


def test_machine_run_result_takes_a_problem_index_of_the_batch() -> None:
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands

    problems = [sample_problem(np.random.default_rng(s), 3, 5) for s in range(2)]
    runs = [machine_commands(problems, m, sim="none") for m in ("rvm", "nvm")]
    for run in runs:
        for bad, kind, words in ((-1, IndexError, "problem -1 of a run of 2"),
                                 (2, IndexError, "problem 2 of a run of 2"),
                                 (True, TypeError, "problem index must be an int, got bool"),
                                 ("0", TypeError, "problem index must be an int, got str"),
                                 (0.0, TypeError, "got float")):
            with pytest.raises(kind, match=words):
                run.result(bad)
    rvm, nvm = runs
    for i in range(2):
        a, b = rvm.result(np.int64(i)), nvm.result(i)
        assert np.allclose(a.final.pop("jnt"), b.final.pop("jnt"), atol=1e-6)  # (float32)
        assert a.final == b.final and a.ticks == b.ticks and a.outcome == b.outcome == "halt"
        assert a.memories["obj_at"] == b.memories["obj_at"]
    assert rvm.result(1) is rvm.result(np.int64(1))  # (decoded once)


# ------------------------------------------------------------------ X5: arrays of angles
# rollout(world, problem, joints, noise=...) took bool joints as 1 rad, complex ones with a
# ComplexWarning (the imaginary part dropped), and a torch tensor that requires grad (the
# NVM's Commands.means) failed in torch: "Can't call numpy() on Tensor that requires grad";
# env.step() failed the same way on such an action. One rule (sim.motion.angle_array) now
# serves the world's move_to, the rollout and the env.


def test_the_rollout_and_the_env_take_real_angles_only() -> None:
    import gymnasium
    import torch

    import neurovm.sim  # noqa: F401 - registers the env
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, rollout, rollouts
    from neurovm.sim.world import World

    problem = sample_problem(np.random.default_rng(1), 3, 5)
    cmd = machine_commands([problem], "rvm", sim="pybullet").commands[0]
    grad = torch.from_numpy(cmd.joints).requires_grad_()
    with World(5) as world:
        ref = rollout(world, problem, cmd.joints)
        assert ref.symbolic_distance(problem.goal) == 0
        for joints, noise in ((cmd.joints.astype(complex), None),
                              (np.ones((2, 6), dtype=bool), None),
                              (cmd.joints, np.zeros((len(cmd), 6), dtype=bool))):
            with pytest.raises(ValueError, match=r"joints must be \[T, 6\] angles .* real "
                                                 r"numbers \(no bools, complex or text\)"):
                rollout(world, problem, joints, noise=noise)
        for joints, noise, name in ((grad, None, "joints"), (cmd.joints, grad * 0, "noise")):
            with pytest.raises(TypeError, match=f"^{name} is a torch tensor that requires "
                                                "grad: the physics carries no gradient"):
                rollout(world, problem, joints, noise=noise)
        with pytest.raises(TypeError, match="^joints is a torch tensor that requires grad"):
            rollouts(problem, grad, np.zeros((1, len(cmd), 6)), world=world)
        with pytest.raises(ValueError, match=r"joints must be \[T, 6\] angles, real numbers"):
            rollouts(problem, np.ones((2, 6), dtype=bool), np.zeros((0, 2, 6)), world=world)
        again = rollout(world, problem, grad.detach())  # (the world is fine after a refusal)
        assert again.physics_steps == ref.physics_steps
        np.testing.assert_array_equal(again.penalties, ref.penalties)
    env = gymnasium.make("neurovm/PoppyBlocks-v0", num_blocks=3)
    try:
        env.reset(seed=0)
        with pytest.raises(TypeError, match="^action is a torch tensor that requires grad"):
            env.step(torch.zeros(6, requires_grad=True))
        with pytest.raises(TypeError, match="action must be 6 joint angles"):
            env.step(np.ones(6, dtype=bool))
        assert env.step(torch.zeros(6))[4]["physics_steps"] >= 1
    finally:
        env.close()


# ------------------------------------------------------------------ X6: the RL pieces
# neurovm.experiments.rl's pieces of eqs. 13-18 took what they could not use: sample_noise
# and antithetic_noise with rng=5 were "no attribute 'standard_normal'", episodes -1 or 2.5
# numpy's errors (antithetic_noise: -1 an empty draw); baseline of a list was "no attribute
# 'mean'" and of a [T] vector a number; surrogate_loss took a NaN scale (a NaN loss) and
# clipped_surrogate_loss a clip of -1 or NaN; gaussian_log_prob with epsilon 0 said "math
# domain error"; rewards of a torch tensor that requires grad failed in torch, and
# split_half_cosine of numpy arrays was "no attribute 'double'".


def test_the_rl_pieces_refuse_what_they_cannot_use_and_take_array_kinds() -> None:
    import torch

    from neurovm.experiments import rl

    rng = np.random.default_rng(0)
    for draw in (rl.sample_noise, rl.antithetic_noise):
        for args, kind, words in (((5, 2, 3, 0.1), TypeError, "rng must be a numpy.random"),
                                  ((rng, -1, 3, 0.1), ValueError, "episodes must be at least 0"),
                                  ((rng, 2.5, 3, 0.1), TypeError, "episodes must be an integer"),
                                  ((rng, 2, True, 0.1), TypeError, "motions must be an integer"),
                                  ((rng, 2, 3, 0.1, 0), ValueError, "joints must be at least 1")):
            with pytest.raises(kind, match=words):
                draw(*args)
        assert draw(np.random.default_rng(1), 4, 3, 0.5).shape == (4, 3, 6)
    pen, dist = np.array([[1.0, 2.0], [3.0, 4.0]]), np.array([10.0, 20.0])
    r = rl.rewards(pen, dist)
    np.testing.assert_array_equal(r, [[-1.0, -12.0], [-3.0, -24.0]])  # by hand: eq. 14
    np.testing.assert_array_equal(rl.rewards(torch.tensor(pen, requires_grad=True),
                                             torch.tensor(dist)), r)
    np.testing.assert_array_equal(rl.baseline([[1.0, 2.0], [3.0, 6.0]]), [2.0, 4.0])
    for bad in (np.ones(3), np.ones((0, 3))):
        with pytest.raises(ValueError, match=r"R must be \[K, T\]"):
            rl.baseline(bad)
    with pytest.raises(TypeError, match="penalties must be an array of real numbers"):
        rl.rewards(np.array([["a", "b"]]), np.ones(1))
    means = torch.zeros(2, 6, requires_grad=True)
    noise, adv = np.full((3, 2, 6), 0.1), np.ones((3, 2))
    for scale in (math.nan, "x", 0, -1.0, True):
        with pytest.raises(ValueError, match="scale must be a finite number above 0"):
            rl.surrogate_loss(means, noise, adv, 0.1, scale)
    theta = means.detach().double() + torch.as_tensor(noise)
    old = rl.gaussian_log_prob(theta, means.detach().double(), 0.1)
    for clip in (-1, 0, 1.0, math.nan, True):
        with pytest.raises(ValueError, match="clip must be a number above 0 and below 1"):
            rl.clipped_surrogate_loss(means, theta, old, adv, 0.1, clip, 1.0)
    with pytest.raises(ValueError, match="epsilon must be a finite number above 0"):
        rl.gaussian_log_prob(theta, means, 0)
    # the VPG loss against a hand computation: d/dv of -(R - b) log phi = -(R - b) z / eps
    loss = rl.surrogate_loss(means, torch.as_tensor(noise), adv, 0.1, 0.5)
    loss.backward()
    np.testing.assert_allclose(means.grad.numpy(), np.full((2, 6), -0.5 * 3 * 0.1 / 0.01))
    assert rl.split_half_cosine(np.array([1.0, 0.0]), np.array([1.0, 1.0])) == pytest.approx(
        math.sqrt(0.5))


# ------------------------------------------------------------------ X7: public helpers
# Public helpers a script calls directly failed inside Python or took nonsense: paths of
# None, 5 or True were pathlib's or open's "expected str, bytes or os.PathLike" (and a bytes
# path to assemble_file pathlib's "argument should be a str"); SymbolicWorld(5) was
# "'int' object has no attribute 'start'"; pose_symbol(0, 0, "no") gave the closed pose;
# on_top_pairs("b0b1") was set() and on_top_pairs(["b0b1"]) pairs of letters;
# Codec.encode("zz") a bare KeyError; a Problem of numpy str_ names kept them so.


def test_public_helpers_name_a_bad_argument(tmp_path) -> None:
    from neurovm.asm import assemble_file
    from neurovm.blocks import (
        Problem,
        SymbolicWorld,
        load_problem,
        load_problems,
        on_top_pairs,
        pose_symbol,
        sample_problem,
        save_problems,
    )
    from neurovm.nvm import Codec

    problem = sample_problem(np.random.default_rng(0), 3, 5)
    for bad in (None, 5, True, 3.5):
        for call in (assemble_file, load_problem, load_problems,
                     lambda p: save_problems(p, [problem])):
            with pytest.raises(TypeError, match="^path must be a file name \\(a str or "
                                                f"os.PathLike\\), got {type(bad).__name__}$"):
                call(bad)
    countdown = str(ROOT / "examples" / "countdown.nasm")
    assert assemble_file(countdown.encode()).code == assemble_file(countdown).code
    with pytest.raises(TypeError, match="problem must be a Problem, got int"):
        SymbolicWorld(5)
    assert SymbolicWorld(problem).symbolic_distance() > 0
    with pytest.raises(TypeError, match="closed must be True or False, got 'no'"):
        pose_symbol(0, 0, "no")
    assert [pose_symbol(1, 2, c) for c in (False, np.bool_(True))] == ["to1_2", "tc1_2"]
    for bad in ("b0b1", ["b0b1"], None):
        with pytest.raises(TypeError, match="towers"):
            on_top_pairs(bad)
    assert on_top_pairs([["b0", "b1", "b2"], ()]) == {("b0", "b1"), ("b1", "b2")}
    codec = Codec(("a", "b"), name="r")
    with pytest.raises(ValueError, match="^'zz' is not a symbol of the codec 'r'$"):
        codec.encode("zz")
    assert codec.decode(codec.encode("b"))[0] == "b"
    p = Problem(bases=2, start=[[np.str_("b0")], []], goal=[[], ["b0"]])
    assert type(p.start[0][0]) is str and p == Problem(bases=2, start=[["b0"], []],
                                                       goal=[[], ["b0"]])
    assert repr(p) == "Problem(bases=2, max_height=3, start=(('b0',), ()), goal=((), ('b0',)))"


# ------------------------------------------------------------------ X8: a program's parts
# Program.register("zz") and .connection("zz") were bare KeyErrors ('zz'), and so were
# CompiledNVM.encode_value, compile_memory and decode_memory of an unknown name; the store
# and recall of a problem's weights (paper §3.2) failed in torch on a base or w of another
# shape ("mat1 and mat2 shapes cannot be multiplied") or a numpy array ("no attribute
# 'double'"), and compile_memory took sequential="yes"; NVM.encode_input of a program with
# no `in` was KeyError '__in', gate_vector(None) an AttributeError.


def test_a_program_s_parts_are_looked_up_by_name_and_weights_checked() -> None:
    import torch

    from neurovm.asm import assemble_file
    from neurovm.nvm import NVM, compile_program

    program = assemble_file(str(ROOT / "examples" / "countdown.nasm"))
    compiled = compile_program(program)
    src = program.source_file
    for call, what in ((lambda: program.register("zz"), "register"),
                       (lambda: program.connection("zz"), "connection"),
                       (lambda: compiled.encode_value("zz", "n0"), "register"),
                       (lambda: compiled.compile_memory("zz", {}), "connection"),
                       (lambda: compiled.decode_memory("zz", compiled.weights["dec"]),
                        "connection")):
        with pytest.raises(ValueError, match=f"^'zz' is not a {what} of {src} \\({what}s: "):
            call()
    w0 = compiled.weights["dec"]
    for kw, kind, words in (({"base": torch.zeros(3, 3)}, ValueError,
                             r"base: connection 'dec' has weights of shape \(8, 8\), got \(3, 3\)"),
                            ({"base": [[0.0]]}, TypeError, "base must be a real floating-point"),
                            ({"sequential": "yes"}, TypeError, "sequential must be True or False")):
        with pytest.raises(kind, match=words):
            compiled.compile_memory("dec", {"n1": "n0"}, **kw)
    with pytest.raises(ValueError, match=r"^w: connection 'dec' has weights of shape"):
        compiled.decode_memory("dec", torch.zeros(3, 3))
    # numpy weights are the tensor they hold; the oracle: the program's own memory
    stored = compiled.compile_memory("dec", {"n3": "n1"}, base=w0.numpy())
    assert torch.equal(stored, compiled.compile_memory("dec", {"n3": "n1"}, base=w0))
    # by hand from countdown.nasm: dec[n_k] = n_{k-1}, default nil
    table = {"n0": "nil", "n1": "n0", "n2": "n1", "n3": "n2", "nil": "nil"}
    assert compiled.decode_memory("dec", w0) == table
    assert compiled.decode_memory("dec", stored.numpy()) == {**table, "n3": "n1"}
    with pytest.raises(ValueError, match="the program has no `in` instruction"):
        NVM(compiled).encode_input("num", "n0")
    with pytest.raises(TypeError, match="ins must be an Instruction"):
        compiled.gate_vector(None)
    assert compiled.gate_vector(program.code[0]).sum() >= 1


# ------------------------------------------------------------------ X9: a problem as weights
# problem_weights (paper §3.2: a problem's memories as per-instance weights) of None was
# "no attribute 'compile_memory'", of [] torch's "stack expects a non-empty TensorList", of
# a memory without loc_of a bare KeyError; check_solvable(None) "no attribute 'num_blocks'";
# Codec.similarities and decode_batch of a list "no attribute 'dtype'", of activities of
# another size numpy's or torch's matmul message; MotionRecorder.save(None) pathlib's.


def test_a_problem_s_weights_and_a_codec_s_decoding_check_their_arguments() -> None:
    import torch

    from neurovm.blocks.encode import problem_weights
    from neurovm.blocks.machine import check_solvable, problem_memories
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import compiled_restack
    from neurovm.nvm import Codec

    problem = sample_problem(np.random.default_rng(0), 3, 5)
    compiled = compiled_restack(5, 3, "none")
    mem = problem_memories(problem)
    for call, kind, words in (
            (lambda: problem_weights(None, [mem]), TypeError, "compiled must be a CompiledNVM"),
            (lambda: problem_weights(compiled, []), TypeError, "memories must be a list of"),
            (lambda: problem_weights(compiled, mem), TypeError, "memories must be a list of"),
            (lambda: problem_weights(compiled, [{"obj_at": {}}]), ValueError,
             r"memories\[0\] must be problem_memories\(problem\), with loc_of, obj_at, goal"),
            (lambda: check_solvable(None), TypeError, "problem must be a Problem, got None")):
        with pytest.raises(kind, match=words):
            call()
    w = problem_weights(compiled, [mem, mem])
    one = compiled.compile_memory("obj_at", mem["obj_at"])
    assert w["obj_at"].shape == (2, *one.shape) and torch.equal(w["obj_at"][1], one)
    assert compiled.decode_memory("obj_at", w["obj_at"][0])["l4_0"] == mem["obj_at"]["l4_0"]
    codec = Codec(("a", "b", "c"), name="r")
    for v, kind in (("ab", TypeError), (np.zeros((2, 5)), ValueError), (torch.zeros(3), ValueError)):
        with pytest.raises(kind, match="activities must be"):
            codec.decode_batch(v)
    assert codec.decode_batch([list(codec.encode("c")), list(codec.encode("a"))])[0].tolist() == [
        2, 0]
    assert codec.similarities(torch.from_numpy(codec.encode("b")))[1] == 1


def test_a_recording_is_saved_to_a_path_only(tmp_path) -> None:
    from neurovm.sim.render import MotionRecorder
    from neurovm.sim.world import World

    with World(3) as world, pytest.raises(TypeError, match="^path must be a file name"):
        MotionRecorder(world).save(None)


# ------------------------------------------------------------------ X10: grad=True's graph
# machine_commands(..., grad=True) inside torch.no_grad() (a notebook's evaluation cell)
# gave Commands.means with no graph: the per-motion vectors were stacked after autograd was
# switched back off, so backward() said "element 0 of tensors does not require grad"; with
# no weight that requires grad, grad=True gave graphless means the same way, silently.


def test_grad_true_gives_means_with_a_graph_or_says_why_it_cannot() -> None:
    import torch

    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, restack_nvm

    problem = sample_problem(np.random.default_rng(0), 3, 5)
    w0 = restack_nvm(5, 3, "none").weights["ik"]
    for weights in (None, {"ik": w0}):
        with pytest.raises(ValueError, match="grad=True differentiates Commands.means back to "
                                             "weights that require grad, and none of weights"):
            machine_commands([problem], "nvm", sim="none", grad=True, weights=weights)
    ik = w0.clone().requires_grad_()
    free = machine_commands([problem], "nvm", sim="none", grad=True, weights={"ik": ik})
    free.commands[0].means.sum().backward()
    want, ik.grad = ik.grad.clone(), None
    with torch.no_grad():
        held = machine_commands([problem], "nvm", sim="none", grad=True, weights={"ik": ik})
    means = held.commands[0].means
    assert means.requires_grad and torch.equal(means, free.commands[0].means)
    means.sum().backward()
    assert torch.equal(ik.grad, want) and float(want.abs().sum()) > 0
    np.testing.assert_array_equal(held.commands[0].joints, free.commands[0].joints)


# ------------------------------------------------------------------ X11: inference mode
# An NVM built inside torch.inference_mode() (a notebook's evaluation cell; restack_nvm
# caches the network it builds there) held inference tensors: every later run under
# autograd failed with torch's "Inference tensors cannot be saved for backward".


def test_a_network_built_in_inference_mode_trains_later() -> None:
    import torch

    from neurovm.asm import assemble_file
    from neurovm.nvm import NVM, compile_program

    program = assemble_file(str(ROOT / "examples" / "countdown.nasm"))
    with torch.inference_mode():
        held = NVM(compile_program(program))
        assert held.run(1).outcome == ["halt"]
    plain = NVM(compile_program(program))
    grads = []
    for nvm in (held, plain):
        w = nvm.weights["dec"].clone().requires_grad_()
        run = nvm.run(1, weights={"dec": w}, record=True)
        run.acts["num"].sum().backward()
        grads.append(w.grad)
        assert run.trace(0).outcome == "halt" and run.ticks == [68]
    assert torch.equal(*grads) and float(grads[0].abs().sum()) > 0


def test_run_rollouts_checks_every_problem_s_arrays_before_its_workers() -> None:
    """X5, run_rollouts: joints that require grad were torch's RuntimeError (in the sort by
    expected length), and noise that does a JobFailed from a worker ("job 0: TypeError")."""
    import torch

    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, run_rollouts

    problem = sample_problem(np.random.default_rng(1), 3, 5)
    cmd = machine_commands([problem], "rvm", sim="pybullet").commands[0]
    T = len(cmd)
    grad = torch.from_numpy(cmd.joints).requires_grad_()
    for joints, noise, name in ((grad, np.zeros((1, T, 6)), "joints"),
                                (cmd.joints, torch.zeros(1, T, 6, requires_grad=True), "noise")):
        with pytest.raises(TypeError, match=rf"^{name}\[0\] is a torch tensor that requires"):
            run_rollouts([problem], [joints], [noise], workers=1)
    with pytest.raises(ValueError, match=r"^noise\[0\] must be \[K, T, 6\]"):
        run_rollouts([problem], [cmd.joints], [np.zeros((T, 6))], workers=1)
    (res,) = run_rollouts([problem], [grad.detach()], [torch.zeros(1, T, 6)], workers=1)
    assert res.distance.tolist() == [0.0, 0.0] and res.penalties.shape == (2, T)


# ------------------------------------------------------------------ X12: no world given
# final_pairs(None) was "'NoneType' object has no attribute 'on_top'" and PayEndDistance(None)
# "no attribute 'unwrapped'"; rollout, solve and the recorder already named such a world.


def test_the_world_side_helpers_name_a_world_that_is_not_one() -> None:
    import gymnasium

    import neurovm.sim  # noqa: F401 - registers the env
    from neurovm.episode import final_pairs
    from neurovm.sim import PayEndDistance
    from neurovm.sim.world import World

    with pytest.raises(TypeError, match="^world must be a World, got NoneType$"):
        final_pairs(None)
    for bad in (None, gymnasium.make("CartPole-v1")):
        with pytest.raises(TypeError, match="^PayEndDistance wraps a PoppyBlocksEnv, got "):
            PayEndDistance(bad)
    with World(3) as world:
        world.reset([["b0", "b1"], ["b2"], []])
        assert final_pairs(world) == frozenset({("b0", "b1")})


# ------------------------------------------------------------------ X13: MachineBuilder
# Declaring a machine in Python (MachineBuilder, "every method validates"): plastic="no"
# made a plastic connection (its Connection.plastic the string 'no'), kind="bogus" was
# taken, a name 5 failed in the regular expression; stack(2.5) failed in range() when the
# program was assembled and stack(True) made a depth of True; MachineBuilder(spec=5) was
# "'int' object has no attribute 'copy'".


def test_machine_builder_checks_what_it_is_given() -> None:
    from neurovm.asm import assemble
    from neurovm.machine import MachineBuilder
    from neurovm.rvm import run_rvm

    def two():
        return MachineBuilder().register("r", ["a", "b"]).register("s", ["x", "y"])

    for call, kind, words in (
            (lambda: two().connection("t", "r", "s", plastic="no"), TypeError,
             "plastic must be True or False, got 'no'"),
            (lambda: two().connection("t", "r", "s", kind="bogus"), ValueError,
             "kind must be one of user, core, heap, input, mov, put, stash, got 'bogus'"),
            (lambda: two().connection(5, "r", "s"), TypeError, "connection name, src and dst"),
            (lambda: two().stack(2.5), TypeError, "stack depth must be an integer, got 2.5"),
            (lambda: two().stack(True), TypeError, "stack depth must be an integer, got True"),
            (lambda: MachineBuilder(spec=5), TypeError, "spec must be a MachineSpec or None")):
        with pytest.raises(kind, match=words):
            call()
    spec = two().connection("t", "r", "s", plastic=np.bool_(True)).memory("t", {"a": "y"}) \
        .stack(np.int64(4)).build()
    program = assemble("main:\n put r a\n recall t\n halt\n", "m.nasm", spec)
    (t,) = [c for c in program.connections if c.name == "t"]
    assert t.plastic is True and program.machine.stack_depth == 4
    assert run_rvm(program).final["s"] == "y"
