"""Regression tests, one family of bad input each (issue 10): every user error is one line
and exit status 2, found by a rule (validation) before any work starts; nothing wrong is
accepted; a genuine bug still shows its traceback.
"""

from __future__ import annotations

import copy
import json
import math
import os
import pickle
import re
import stat
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from clihelp import (
    ROOT,
    assert_one_line_error,
    countdown_program,
    error_lines,
    invoke,
    run_subprocess,
)
from neurovm import limits
from neurovm.errors import NeurovmError, one_line, show_path

PAPER_CASE = {
    "bases": 7,
    "start": [["b0", "b2", "b4"], [], ["b3"], [], ["b1"], [], []],
    "goal": [["b0", "b4"], ["b1"], [], ["b2", "b3"], [], [], []],
}
PROGRAM = """\
.register cnt c0 c1 c2
.register many
main:
    put cnt c0
    halt
"""
HUGE = "1" * 5000  # past Python's 4,300-digit int conversion limit
TINY_TRAIN = ["--problems", "1", "--episodes", "3", "--blocks", "3", "--bases", "3",
              "--seed", "7", "--workers", "1", "--heldout-problems", "0"]


@pytest.fixture
def problem(tmp_path: Path) -> Path:
    f = tmp_path / "p.json"
    f.write_text(json.dumps(PAPER_CASE))
    return f


@pytest.fixture
def program(tmp_path: Path) -> Path:
    f = tmp_path / "p.nasm"
    f.write_text(PROGRAM)
    return f


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A real one-iteration training run on 3 bases: its checkpoint is the base of the
    mutated ones."""
    out = tmp_path_factory.mktemp("trained")
    code, _, err = invoke("train", "--iterations", "1", *TINY_TRAIN, "--out", str(out))
    assert code == 0, err
    return out


def write_problem(tmp_path: Path, text: str, name: str = "bad.json") -> Path:
    f = tmp_path / name
    f.write_text(text)
    return f


# --------------------------------------------------------------------------- tracebacks


@pytest.mark.parametrize("text", [
    '{"bases": ' + HUGE + ', "start": [], "goal": []}',
    '{"max_height": -' + HUGE + ', "start": [], "goal": []}',
    json.dumps(PAPER_CASE).replace('"b4"', '"b' + HUGE + '"'),
    json.dumps(PAPER_CASE).replace('[]]', '[' + HUGE + ']]', 1),
])
def test_integers_beyond_the_conversion_limit(tmp_path, text):
    f = write_problem(tmp_path, text)
    for cmd in ("solve", "compare"):
        assert_one_line_error(*_ce(invoke(cmd, str(f))))


@pytest.mark.parametrize("args", [
    ["compare", "{p}", "--seed", HUGE], ["trace", "{p}", "--ticks", HUGE],
    ["run", "{n}", "--max-ticks", HUGE], ["validate", "--trials", HUGE, "--out", "{o}"],
    ["trace", "{p}", "--start", "-" + HUGE],
])
def test_huge_integer_flags(problem, program, tmp_path, args):
    args = [a.format(p=problem, n=program, o=tmp_path / "o") for a in args]
    line = assert_one_line_error(*_ce(invoke(*args)))
    assert "5,0" in line  # says how long, never echoes the digits


@pytest.mark.parametrize("value", ["+-5", "++5", "-+1", "--1", "+", "5-"])
def test_an_integer_flag_with_two_signs_is_one_line(program, tmp_path, value):
    """fuzz21 A1: `--max-ticks +-5` passed the digit check (any run of signs stripped) and
    int() raised a ValueError traceback on every bounded integer flag."""
    for args in (["run", str(program), "--machine", "rvm", f"--max-ticks={value}"],
                 ["asm", str(program), f"--seed={value}"],
                 ["validate", "--blocks", "3", f"--trials={value}", "--out", str(tmp_path / "v")]):
        assert_one_line_error(*_ce(invoke(*args)), f"{value!r} is not an integer")
    assert not (tmp_path / "v").exists()
    countdown = Path(__file__).parents[1] / "examples" / "countdown.nasm"
    code, _, err = invoke("run", str(countdown), "--machine", "rvm", "--max-ticks=+5000")
    assert code == 0 and "halt after" in err, err  # one sign is a number


def _ce(result):
    code, _, err = result
    return code, err


@pytest.mark.parametrize("cmd", ["solve", "compare", "trace", "run", "demo", "validate",
                                 "asm", "render", "bench", "train", "evaluate", "explain",
                                 "survey"])
def test_negative_seed_is_rejected_and_help_says_so(problem, program, tmp_path, cmd):
    target = {"run": [str(program)], "asm": [str(program)], "render": [str(problem), "--out",
              str(tmp_path / "x.png")], "validate": ["--out", str(tmp_path / "v")],
              "survey": ["--out", str(tmp_path / "s")], "train": ["--out", str(tmp_path / "t")], "evaluate": [str(tmp_path / "c.pt")],
              "explain": [str(tmp_path / "c.pt")], "demo": [], "bench": []}.get(cmd,
                                                                                 [str(problem)])
    assert_one_line_error(*_ce(invoke(cmd, *target, "--seed", "-1")), "--seed", "0..")
    code, out, _ = invoke(cmd, "--help")
    assert code == 0 and "negative" in " ".join(out.split())


@pytest.mark.parametrize("device", ["foo", "", "meta", "cuda:99", "cpu:3", "xla"]
                         + ([] if torch.cuda.is_available() else ["cuda", "cuda:0"])
                         + ([] if torch.backends.mps.is_available() else ["mps"]))
@pytest.mark.parametrize("cmd", ["solve", "compare", "trace", "run"])
def test_device_is_validated(problem, program, cmd, device):
    target = program if cmd == "run" else problem
    assert_one_line_error(*_ce(invoke(cmd, str(target), "--device", device)), "--device")


# --------------------------------------------------------------------------- run --program/--input

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("machine", ["rvm", "nvm"])
@pytest.mark.parametrize(("example", "args", "needles"), [
    ("two_programs.nasm", ["--program", "nope"], ["no program named 'nope'", "(programs: swap, twice)"]),
    ("two_programs.nasm", ["--program", "k" * 10_000], ["no program named", "..."]),
    ("two_programs.nasm", ["--program", ""], ["no program named ''"]),
    ("echo.nasm", ["--input", "a zz eof"], ["input 'zz' is not a symbol of r0"]),
    ("echo.nasm", ["--input", "a b\x01"], ["--input", "is not a symbol"]),
    ("echo.nasm", ["--input", "a|b"], ["--input", "'a|b' is not a symbol"]),
    ("countdown.nasm", ["--input", "n0"], ["no `in` instruction"]),
])
def test_run_program_and_input_are_checked(machine, example, args, needles):
    code, _, err = invoke("run", str(EXAMPLES / example), "--machine", machine, *args)
    assert_one_line_error(code, err, *needles)


@pytest.mark.parametrize("machine", ["rvm", "nvm"])
def test_run_program_and_input_still_run(machine):
    code, out, err = invoke("run", str(EXAMPLES / "two_programs.nasm"), "--machine", machine,
                            "--program", "twice", "--json")
    assert code == 0, err
    assert json.loads(out)["final"]["a"] == "r"  # the file's own comment: twice p = r
    code, out, err = invoke("run", str(EXAMPLES / "echo.nasm"), "--machine", machine,
                            "--input", " a  b c eof ", "--json")
    assert code == 0, err
    final = json.loads(out)["final"]
    assert (final["out"], final["n"]) == ("c", "k3")


def test_run_program_refuses_before_building(monkeypatch):
    """An unknown name or input is refused before the NVM is compiled (no build cost)."""
    import neurovm.nvm
    from neurovm.asm import assemble_file
    from neurovm.runner import run_program

    def no_build(*a, **k):
        raise AssertionError("compiled before the inputs were checked")

    monkeypatch.setattr(neurovm.nvm, "compile_program", no_build)
    with pytest.raises(NeurovmError, match="no program named 'zz'"):
        run_program(assemble_file(EXAMPLES / "two_programs.nasm"), "nvm", start="zz")
    with pytest.raises(NeurovmError, match="input 'q' is not"):
        run_program(assemble_file(EXAMPLES / "echo.nasm"), "nvm", inputs=["a", "q"])


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "4 GiB", "1" * 400])
def test_build_limit_from_the_environment_is_checked(monkeypatch, value):
    monkeypatch.setenv("NEUROVM_MAX_BUILD_BYTES", value)
    code, _, err = invoke("run", str(EXAMPLES / "loop.nasm"), "--machine", "nvm")
    assert_one_line_error(code, err, "NEUROVM_MAX_BUILD_BYTES=", "is not a number of bytes")


def test_out_folder_that_cannot_be_created(tmp_path, problem):
    blocked = problem / "sub"  # a file is in the way
    for cmd in (["validate", "--trials", "1"], ["train", "--iterations", "1", *TINY_TRAIN]):
        assert_one_line_error(*_ce(invoke(*cmd, "--out", str(blocked))), "--out")
        assert_one_line_error(*_ce(invoke(*cmd, "--out", str(problem))), "--out", "not a folder")
    long_name = tmp_path / ("x" * 300)
    assert_one_line_error(*_ce(invoke("validate", "--out", str(long_name))), "--out")


def test_validate_generates_its_jobs_lazily(tmp_path, monkeypatch):
    """10**12 trials: the first jobs arrive at once and memory stays small."""
    import tracemalloc

    from neurovm import parallel
    from neurovm.experiments.validate import run_validation

    class Enough(Exception):
        pass

    def three_jobs(fn, jobs, **kw):
        it = iter(jobs)
        for j in range(3):
            next(it)
            yield j, parallel.JobFailed("not run")
        raise Enough

    monkeypatch.setattr(parallel, "run_jobs", three_jobs)
    tracemalloc.start()
    t0 = time.perf_counter()
    with pytest.raises(Enough):
        run_validation(tmp_path, [3, 4], 10**12, 0, 1, False, progress=lambda n, total: None)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert time.perf_counter() - t0 < 10 and peak < 50 * 2**20
    assert len((tmp_path / "trials.jsonl").read_text().splitlines()) == 3


def test_run_jobs_takes_jobs_as_it_goes():
    """Two workers never hold more than IN_FLIGHT jobs each ahead of their results."""
    import operator

    from neurovm.parallel import IN_FLIGHT, run_jobs

    taken = []

    def jobs():
        for i in range(40):
            taken.append(i)
            yield (i, 1)

    seen = 0
    for _, res in run_jobs(operator.add, jobs(), workers=2):
        assert not isinstance(res, Exception)
        seen += 1
        assert len(taken) - seen <= IN_FLIGHT * 2
    assert seen == 40


@pytest.mark.parametrize("flag,value", [
    ("--epsilon", "nan"), ("--epsilon", "inf"), ("--epsilon", "-inf"), ("--epsilon", "0"),
    ("--epsilon", "-0.1"), ("--epsilon", "5"), ("--lr", "inf"), ("--lr", "nan"), ("--lr", "0"),
    ("--lr", "-1e-3"), ("--lr", "1e308"), ("--lr", "x"),
])
def test_float_flags_reject_nan_infinities_and_out_of_range(tmp_path, flag, value):
    out = tmp_path / "t"
    line = assert_one_line_error(*_ce(invoke("train", "--iterations", "1", *TINY_TRAIN,
                                             flag, value, "--out", str(out))), flag)
    assert "(" in line or "finite" in line or "number" in line
    assert not (out / "checkpoint.pt").exists()


WORLD_BAD = [("friction_scale=abc", "number"), ("bogus=1", "unknown key"),
             ("servo_bias=nan", "number"), ("base_jitter=-0.001", "finite"),
             ("base_jitter=0.5", "[0, 0.004]"), ("nope", "unknown preset"), ("hard,,", "expected"),
             ("hard,servo_bias=0.01,servo_bias=0.02", "given twice")]


@pytest.mark.parametrize("cmd", ["validate", "train", "evaluate"])
@pytest.mark.parametrize("value,needle", WORLD_BAD)
def test_world_settings_are_checked_by_every_command(tmp_path, cmd, value, needle):
    out = tmp_path / "o"
    args = {"validate": ["validate", "--trials", "1", "--out", str(out)],
            "train": ["train", "--iterations", "1", *TINY_TRAIN, "--out", str(out)],
            "evaluate": ["evaluate", str(tmp_path / "none.pt")]}[cmd]
    assert_one_line_error(*_ce(invoke(*args, "--world", value)), "--world", needle)
    assert not out.exists()


def test_train_config_checks_the_world_for_library_callers():
    from neurovm.experiments.train import TrainConfig

    with pytest.raises(NeurovmError, match="world"):
        TrainConfig(blocks=(2,), world="servo_bias=nan")
    cfg = TrainConfig(blocks=(2,), world="hard")
    assert cfg.world != "hard" and "servo_bias=" in cfg.world  # recorded as what it means


def test_resume_under_another_world_is_refused(trained, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    assert_one_line_error(*_ce(invoke("train", "--iterations", "2", *TINY_TRAIN, "--out",
                                      str(run), "--resume", "--world", "hard")), "world")


def test_validate_resume_under_another_world_is_refused(tmp_path):
    from neurovm.experiments.validate import trial_problem

    out = tmp_path / "v"
    out.mkdir()
    rec = {"blocks": 3, "index": 0, "seed": 0, "problem": trial_problem(0, 3, 0).to_json(),
           "error": "x", "world": "servo_bias=0.01"}  # a failed trial's line, as written
    (out / "trials.jsonl").write_text(json.dumps(rec) + "\n")
    assert_one_line_error(*_ce(invoke("validate", "--blocks", "3", "--trials", "1", "--out",
                                      str(out), "--resume")), "--world")


def test_train_config_checks_floats_for_library_callers():
    from neurovm.experiments.train import TrainConfig

    for bad in ({"lr": float("inf")}, {"epsilon": float("nan")}, {"bases": 2000},
                {"seed": -1}, {"problems": 10**9}):
        with pytest.raises(NeurovmError):
            TrainConfig(blocks=(2,), **bad)


def test_ray_backend_without_ray_says_how_to_install(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    for cmd in (["train", "--iterations", "1", *TINY_TRAIN, "--out", str(tmp_path / "t")],
                ["evaluate", str(tmp_path / "c.pt")],
                ["validate", "--blocks", "3", "--trials", "1", "--out", str(tmp_path / "v")]):
        assert_one_line_error(*_ce(invoke(*cmd, "--backend", "ray")), "pip install")


def test_ray_backend_with_a_bad_address_is_one_line(tmp_path):
    for cmd in (["train", "--iterations", "1", *TINY_TRAIN, "--out", str(tmp_path / "t")],
                ["validate", "--blocks", "3", "--trials", "1", "--out", str(tmp_path / "v")]):
        assert_one_line_error(*_ce(invoke(*cmd, "--backend", "ray", "--address", "nowhere")),
                              "cannot start or reach the cluster at", "nowhere")
    assert not (tmp_path / "t").exists() and not (tmp_path / "v").exists()  # no files left


@pytest.mark.parametrize("key,value,needle", [
    ("bases", 2000, "at most 10"), ("bases", 11, "at most 10"), ("max_height", 100, "at most 6"),
    ("max_height", 10**18, "at most 6"),
])
def test_problem_sizes_are_bounded(tmp_path, key, value, needle):
    f = write_problem(tmp_path, json.dumps({**PAPER_CASE, key: value}))
    for cmd in ("solve", "compare", "trace", "render"):
        extra = ["--out", str(tmp_path / "x.png")] if cmd == "render" else []
        t0 = time.perf_counter()
        assert_one_line_error(*_ce(invoke(cmd, str(f), *extra)), needle)
        assert time.perf_counter() - t0 < 5


def test_the_limits_fit_the_program():
    """At MAX_BASES and MAX_HEIGHT the restacking program's stack never overflows: the
    deepest cases (a tall tower at the far end, free spots far away) all halt solved."""
    from neurovm.blocks.problem import Problem, sample_problem
    from neurovm.episode import solve

    K, H = limits.MAX_BASES, limits.MAX_HEIGHT
    cases = []
    for tall in range(2, H + 1):
        for singles in range(0, K - tall + 1, 2):
            n = tall + singles
            names = [f"b{i}" for i in range(n)]
            start = [[] for _ in range(K)]
            for j in range(singles):
                start[j] = [names[j]]
            start[K - 1] = names[singles:]
            goal = [[] for _ in range(K)]
            goal[K - 1] = names[::-1][:min(H, n)]
            for b, k in zip(names[::-1][min(H, n):], range(K - 2, -1, -1)):
                goal[k] = [b]
            cases.append(Problem(bases=K, max_height=H, start=start, goal=goal))
    rng = np.random.default_rng(0)
    cases += [sample_problem(rng, int(rng.integers(2, K + 1)), K, H) for _ in range(100)]
    for p in cases:
        ep, res = solve(p, "rvm", "none")
        assert res.outcome == "halt" and ep.symbolic_distance == 0, (p, res.message)


def test_blocks_flag_is_bounded(tmp_path):
    for text in ("2-1000000000", "2-" + HUGE, "99", "1", "-3", "3-2", "a", ""):
        t0 = time.perf_counter()
        assert_one_line_error(*_ce(invoke("validate", "--blocks", text, "--out",
                                          str(tmp_path / "v"))), "--blocks")
        assert time.perf_counter() - t0 < 5
    assert_one_line_error(*_ce(invoke("validate", "--blocks", "2--2", "--out", str(tmp_path / "v"))),
                          "expected a count or a range like 3-7")  # fuzz16 C8: not ">= 2"


# --------------------------------------------------------------------------- checkpoints


def _mutations(src: dict) -> dict[str, object]:
    def m(f):
        c = copy.deepcopy(src)
        f(c)
        return c

    relabel = lambda c: c["config"].update(bases=2, blocks=[2])
    return {
        "foo": {"foo": 1},
        "state_dict": torch.nn.Linear(2, 2).state_dict(),
        "bare_tensor": torch.zeros(3),
        "no_adam": m(lambda c: c.pop("adam")),
        "extra_weight": m(lambda c: c["weights"].__setitem__("inc", torch.zeros(8, 8))),
        "misshapen_weight": m(lambda c: c["weights"].__setitem__("ik", torch.zeros(2, 2))),
        "nan_weight": m(lambda c: c["weights"]["ik"].fill_(float("nan"))),
        "iteration_x": m(lambda c: c.__setitem__("iteration", "x")),
        "format_else": m(lambda c: c.__setitem__("format", "something-else-9")),
        "relabelled_bases": m(relabel),
        "relabelled_bases_v1": m(lambda c: (relabel(c), c.pop("machine"),
                                            c.__setitem__("format", "neurovm-train-1"))),
        "adam_shape": m(lambda c: c["adam"]["state"][0].__setitem__("exp_avg", torch.zeros(1))),
        "rng": m(lambda c: c["rng"].__setitem__("numpy_noise", {"x": 1})),
        "config_lr_nan": m(lambda c: c["config"].__setitem__("lr", float("nan"))),
        "config_missing": m(lambda c: c["config"].pop("seed")),
        "config_world_bad": m(lambda c: c["config"].__setitem__("world", "servo_bias=nan")),
        "huge_key": m(lambda c: c.__setitem__("k" * 10**6, 1)),
        "requires_grad": m(lambda c: c["weights"].__setitem__(
            "ik", c["weights"]["ik"].clone().requires_grad_(True))),
        "float16_weight": m(lambda c: c["weights"].__setitem__("ik", c["weights"]["ik"].half())),
        "adam_nan": m(lambda c: c["adam"]["state"][0]["exp_avg"].fill_(float("nan"))),
        "adam_negative_sq": m(lambda c: c["adam"]["state"][0]["exp_avg_sq"].fill_(-1.0)),
        "freeze_keys_unmatched": m(lambda c: c["config"].__setitem__("freeze_keys", "ik=[")),
        # Adam's settings and state as a resumed run would take them (fuzz12 A2/B2)
        **{f"adam_{k}": m(lambda c, k=k, v=v: [g.__setitem__(k, v)
                                                for g in c["adam"]["param_groups"]])
           for k, v in (("maximize", True), ("amsgrad", True), ("capturable", True),
                        ("lr", 1e6), ("weight_decay", 1e30), ("eps", 1e300),
                        ("momentum", 0.9))},
        "adam_state_dropped": m(lambda c: c["adam"].__setitem__("state", {})),
        "adam_step_bool": m(lambda c: [s.__setitem__("step", True)
                                       for s in c["adam"]["state"].values()]),
        "adam_step_huge": m(lambda c: [s.__setitem__("step", torch.tensor(1e30))
                                       for s in c["adam"]["state"].values()]),
        "adam_moment_f16": m(lambda c: [s.__setitem__("exp_avg", s["exp_avg"].half())
                                        for s in c["adam"]["state"].values()]),
        "sparse_weight": m(lambda c: c["weights"].__setitem__("next",
                                                              c["weights"]["next"].to_sparse())),
        # fuzz14 B1/B2: more iterations than the run was set to; a bad setting of its config
        "iteration_past_config": m(lambda c: c.__setitem__("iteration", 50)),
        "config_lr_per_connection": m(lambda c: c["config"].__setitem__("lr_per_connection",
                                                                        "zz=1")),
        # fuzz15 F4: states numpy or torch would take, but no run writes
        "rng_inc_even": m(lambda c: c["rng"]["numpy_noise"]["state"].__setitem__("inc", 2)),
        "rng_has_uint32_2": m(lambda c: c["rng"]["numpy_noise"].__setitem__("has_uint32", 2)),
        "adam_step_shape": m(lambda c: [s.__setitem__("step", s["step"].reshape(1))
                                        for s in c["adam"]["state"].values()]),
        # fuzz19 A2: a run trained free, its config saying the closed poses were held
        "freeze_claimed": m(lambda c: c["config"].__setitem__("freeze_keys", "ik=tc*")),
        # fuzz19 A1: a state no step made (its moments kept): the resume's numbers differed
        "adam_step_zero": m(lambda c: [s.__setitem__("step", torch.tensor(0.0))
                                       for s in c["adam"]["state"].values()]),
        "config_address_local": m(lambda c: c["config"].update(address="1.2.3.4:5",
                                                               backend="local")),
        # fuzz16 A3: the rewards of the rows it saved, one finite number per iteration
        "rewards_short": m(lambda c: c.__setitem__("rewards", [])),
        "rewards_nan": m(lambda c: c.__setitem__("rewards", [math.nan] * c["iteration"])),
        # check14: a connection named twice read as "must be a list of connection names"
        "config_trainable_twice": m(lambda c: c["config"].__setitem__(
            "trainable", list(c["config"]["trainable"]) + [c["config"]["trainable"][0]])),
    }


@pytest.fixture(scope="module")
def mutated(trained, tmp_path_factory) -> dict[str, Path]:
    src = torch.load(trained / "checkpoint.pt", weights_only=True)
    d = tmp_path_factory.mktemp("mutated")
    out = {}
    for name, obj in _mutations(src).items():
        torch.save(obj, d / f"{name}.pt")
        out[name] = d / f"{name}.pt"
    return out


MUTATIONS = [
    "foo", "state_dict", "bare_tensor", "no_adam", "extra_weight", "misshapen_weight",
    "nan_weight", "iteration_x", "format_else", "relabelled_bases", "relabelled_bases_v1",
    "adam_shape", "rng", "config_lr_nan", "config_missing", "config_world_bad", "huge_key",
    "requires_grad", "float16_weight", "adam_nan", "adam_negative_sq", "freeze_keys_unmatched",
    "adam_maximize", "adam_amsgrad", "adam_capturable", "adam_lr", "adam_weight_decay",
    "adam_eps", "adam_momentum", "adam_state_dropped", "adam_step_bool", "adam_step_huge",
    "adam_moment_f16", "sparse_weight", "iteration_past_config", "config_lr_per_connection",
    "config_trainable_twice", "rng_inc_even", "rng_has_uint32_2", "adam_step_shape",
    "adam_step_zero", "freeze_claimed",
    "config_address_local", "rewards_short", "rewards_nan"]


@pytest.mark.parametrize("name, needle", [
    ("iteration_past_config", "iteration 50 exceeds its config's iterations 1"),
    ("config_lr_per_connection", "config: lr_per_connection: zz not among the trained"),
    ("config_trainable_twice", "config trainable names 'next' twice"),
    ("rng_inc_even", "rng numpy_noise is not a PCG64 state"),
    ("adam_step_shape", "adam's step of"),
    ("adam_step_zero", "adam's step of next is 0.0, not a count from 1 to the 1 Adam steps"),
    ("freeze_claimed", "config freeze_keys holds ik=tc*, but weights.ik moved those keys' recalls by"),
    ("config_address_local", "config address = '1.2.3.4:5' is for backend ray, not 'local'"),
    ("rewards_short", "rewards must be one finite mean reward per iteration done"),
    ("rewards_nan", "rewards must be one finite mean reward per iteration done"),
])
def test_a_checkpoint_names_its_own_bad_settings(mutated, name, needle):
    """Not a flag the user gave: the file is named, and the config's field."""
    for cmd in ("evaluate", "explain"):
        line = assert_one_line_error(*_ce(invoke(cmd, str(mutated[name]))), needle)
        assert f"{name}.pt: not a valid neurovm checkpoint" in line and "--" not in line


@pytest.mark.parametrize("name", MUTATIONS)
def test_foreign_checkpoints_are_refused_by_evaluate_and_explain(mutated, name):
    for cmd in ("evaluate", "explain"):
        assert_one_line_error(*_ce(invoke(cmd, str(mutated[name]))), "checkpoint")


@pytest.mark.parametrize("name", ["foo", "no_adam", "relabelled_bases", "format_else",
                                  "adam_shape", "iteration_x", "adam_maximize", "adam_amsgrad",
                                  "adam_lr", "sparse_weight"])
def test_foreign_checkpoints_are_refused_by_resume(mutated, tmp_path, name):
    out = tmp_path / "r"
    out.mkdir()
    (out / "checkpoint.pt").write_bytes(mutated[name].read_bytes())
    assert_one_line_error(*_ce(invoke("train", "--iterations", "2", *TINY_TRAIN, "--out",
                                      str(out), "--resume")), "checkpoint")


def test_relabelled_checkpoint_is_not_accepted(mutated):
    """Wrong acceptance: 2-base tensors under a 3-base config have the same shapes."""
    for name in ("relabelled_bases", "relabelled_bases_v1"):
        line = assert_one_line_error(*_ce(invoke("evaluate", str(mutated[name]))))
        assert "machine" in line


def test_other_format_is_not_accepted(mutated):
    assert_one_line_error(*_ce(invoke("explain", str(mutated["format_else"]))),
                          "something-else-9")


def test_a_real_checkpoint_still_evaluates_explains_and_resumes(trained, tmp_path):
    import shutil

    from neurovm.experiments.checkpoint import FORMAT, fingerprint_for

    ckpt = torch.load(trained / "checkpoint.pt", weights_only=True)
    assert ckpt["format"] == FORMAT and ckpt["machine"] == fingerprint_for(3)
    code, out, err = invoke("explain", str(trained / "checkpoint.pt"), "--json")
    assert code == 0, err
    assert json.loads(out)["iterations"] == 1
    v1 = copy.deepcopy(ckpt)
    v1.pop("machine")
    v1["format"] = "neurovm-train-1"
    torch.save(v1, tmp_path / "v1.pt")
    assert invoke("explain", str(tmp_path / "v1.pt"))[0] == 0  # the old format still reads
    # keys that came later (world, penalty_discount, freeze_keys): an older run's checkpoint
    # lacks them, and it was trained at their defaults
    older = copy.deepcopy(ckpt)
    for key in ("world", "penalty_discount", "freeze_keys"):
        older["config"].pop(key)
    torch.save(older, tmp_path / "older.pt")
    code, out, err = invoke("explain", str(tmp_path / "older.pt"), "--json")
    assert code == 0, err
    assert json.loads(out)["iterations"] == 1
    for key, value in (("freeze_keys", 5), ("lr_per_connection", ["ik"])):
        odd = copy.deepcopy(ckpt)
        odd["config"][key] = value
        torch.save(odd, tmp_path / "odd.pt")
        assert_one_line_error(*_ce(invoke("explain", str(tmp_path / "odd.pt"))), key)
    odd = copy.deepcopy(ckpt)
    odd["config"]["freeze_keys"] = "ik"
    torch.save(odd, tmp_path / "odd.pt")
    assert_one_line_error(*_ce(invoke("evaluate", str(tmp_path / "odd.pt"))), "freeze-keys")
    run = tmp_path / "run"
    shutil.copytree(trained, run)
    code, _, err = invoke("train", "--iterations", "2", *TINY_TRAIN, "--out", str(run),
                          "--resume")
    assert code == 0, err


# --------------------------------------------------------------------------- wrong acceptance


def test_validate_out_empty_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(*_ce(invoke("validate", "--trials", "1", "--out", "")), "--out")
    assert_one_line_error(*_ce(invoke("train", "--iterations", "1", *TINY_TRAIN, "--out", "")))
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- file modes


@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_results_get_the_mode_of_a_plain_write(tmp_path, umask):
    from neurovm.atomic import write_text

    old = os.umask(umask)
    try:
        write_text(tmp_path / "new.json", "{}")
        with open(tmp_path / "plain.json", "w") as f:
            f.write("{}")
        mode = lambda p: stat.S_IMODE(p.stat().st_mode)
        assert mode(tmp_path / "new.json") == mode(tmp_path / "plain.json") == 0o666 & ~umask
        os.chmod(tmp_path / "new.json", 0o640)
        write_text(tmp_path / "new.json", "{}")  # an existing file keeps its mode
        assert mode(tmp_path / "new.json") == 0o640
    finally:
        os.umask(old)


def test_checkpoint_and_figures_are_readable_by_others(trained):
    umask = os.umask(0)
    os.umask(umask)
    for f in ("checkpoint.pt", "metrics.csv", "figures/fig10a_reward_distance.png"):
        assert stat.S_IMODE((trained / f).stat().st_mode) == 0o666 & ~umask, f


# --------------------------------------------------------------------------- one line


class _Plants:
    """Pickled, it would create a folder when loaded: proof that nothing ran."""

    def __init__(self, where: str) -> None:
        self.where = where

    def __reduce__(self):
        return (os.mkdir, (self.where,))


@pytest.mark.parametrize("kind", ["empty", "truncated", "junk", "json", "code", "code_zip",
                                  "empty_zip", "other_zip"])
def test_refused_checkpoint_files_are_one_line(trained, tmp_path, kind):
    f = tmp_path / "c.pt"
    marker = tmp_path / "EXECUTED"
    data = (trained / "checkpoint.pt").read_bytes()
    if kind == "empty":
        f.write_bytes(b"")
    elif kind == "truncated":
        f.write_bytes(data[: len(data) // 2])
    elif kind == "junk":
        f.write_bytes(os.urandom(4096))
    elif kind == "json":
        f.write_text(json.dumps({"format": "neurovm-train-2"}))
    elif kind == "code":
        f.write_bytes(pickle.dumps(_Plants(str(marker))))
    elif kind in ("empty_zip", "other_zip"):
        import zipfile

        with zipfile.ZipFile(f, "w") as z:
            if kind == "other_zip":
                z.writestr("notes.txt", "a zip of something else")
    else:
        torch.save({"format": "neurovm-train-2", "x": _Plants(str(marker))}, f)
    for cmd in ("evaluate", "explain"):
        line = assert_one_line_error(*_ce(invoke(cmd, str(f))), "not a neurovm checkpoint")
        assert "nothing in it was executed" in line or kind == "empty"
        if kind in ("empty_zip", "other_zip"):
            assert "a zip archive without a torch file's data.pkl" in line
    assert not marker.exists()


def test_paths_with_newlines_are_quoted(tmp_path):
    odd = tmp_path / "a\nb.json"
    line = assert_one_line_error(*_ce(invoke("solve", str(odd))), "\\n")
    assert repr(str(odd)) in line
    assert show_path("plain/path.json") == "plain/path.json"


def test_long_values_are_cut(tmp_path):
    f = write_problem(tmp_path, json.dumps({**PAPER_CASE, "k" * (50 * 2**20): 1}))
    line = assert_one_line_error(*_ce(invoke("solve", str(f))), "unknown key")
    assert len(line) < 300
    assert len(one_line("x" * 10**7)) <= limits.MESSAGE_LIMIT


def test_top_level_handler_is_a_last_line_of_defence(problem, monkeypatch):
    import neurovm.blocks.problem as bp

    def bad(path):
        raise NeurovmError("first line\nsecond line " + "y" * 10**5)

    monkeypatch.setattr(bp, "load_problem", bad)
    line = assert_one_line_error(*_ce(invoke("solve", str(problem))), "first line\\nsecond")
    assert len(line) <= limits.MESSAGE_LIMIT + 20


def test_a_genuine_bug_still_shows_its_traceback(problem, monkeypatch):
    from neurovm import episode

    def bug(*a, **k):
        raise ZeroDivisionError("a bug, not a user error")

    monkeypatch.setattr(episode, "solve", bug)
    with pytest.raises(ZeroDivisionError):
        invoke("solve", str(problem))


# --------------------------------------------------------------------------- true processes


def test_subprocess_exit_codes_and_no_hang(tmp_path, problem):
    f = write_problem(tmp_path, json.dumps({**PAPER_CASE, "max_height": 100}))
    for args in (["solve", str(f)], ["compare", str(f)], ["solve", str(problem), "--seed", "-5"],
                 ["solve", str(problem), "--device", "meta"]):
        t0 = time.perf_counter()
        p = run_subprocess(*args, timeout=60)
        assert time.perf_counter() - t0 < 60
        assert_one_line_error(p.returncode, p.stderr)


def test_subprocess_internal_bug_is_a_traceback(problem):
    import subprocess
    import sys

    code = ("import neurovm.episode as e\n"
            "def bug(*a, **k): raise ZeroDivisionError('bug')\n"
            "e.solve = bug\n"
            "from neurovm.cli import main\n"
            f"main(['solve', {str(problem)!r}])\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       check=False)
    assert p.returncode == 1 and "Traceback" in p.stderr and "ZeroDivisionError" in p.stderr
    assert len(error_lines(p.stderr)) > 1


# --------------------------------------------------------------------------- survey


@pytest.mark.parametrize("args,needles", [
    (["--problems", "0"], ["--problems"]),
    (["--problems", HUGE], ["--problems"]),
    (["--blocks", "8"], ["--blocks 8 does not fit 7 bases: ", "give --blocks 7 or fewer"]),
    (["--blocks", "1"], ["--blocks"]),
    (["--blocks", "3-x"], ["--blocks"]),
    (["--noise", "nan"], ["--noise"]),
    (["--noise", "inf"], ["--noise"]),
    (["--noise", "-0.1"], ["--noise"]),
    (["--gallery", "-1"], ["--gallery"]),
    (["--seed", "-1"], ["--seed"]),
    (["--workers", "0"], ["--workers"]),
    (["--checkpoint", "/nonexistent/c.pt"], ["c.pt"]),
])
def test_survey_flags_are_checked_before_any_work(tmp_path, args, needles):
    out = tmp_path / "s"
    assert_one_line_error(*_ce(invoke("survey", "--problems", "1", *args, "--out", str(out))),
                          *needles)
    assert not out.exists()


def test_survey_noise_minus_zero_is_the_noiseless_setting(tmp_path):
    """fuzz20 C6: `--noise -0.0` was kept as -0.0, and a rerun with `--noise 0` refused."""
    out = tmp_path / "s"
    tiny = ("survey", "--problems", "1", "--blocks", "3", "--gallery", "0", "--workers", "1",
            "--out", str(out))
    for noise in ("-0.0", "0"):
        code, _, err = invoke(*tiny, "--noise", noise)
        assert code == 0, err
    assert "-0.0" not in (out / "survey_config.json").read_text()


def test_survey_refuses_a_checkpoint_too_small_and_other_settings(trained, tmp_path, problem):
    # the tiny checkpoint has 3 bases: the default 5-7 blocks do not fit (fuzz19 C3: the
    # message named "--blocks 7", which the user never gave)
    assert_one_line_error(*_ce(invoke("survey", "--checkpoint", str(trained / "checkpoint.pt"),
                                      "--out", str(tmp_path / "c"))),
                          "--blocks 5,6,7 (the default) does not fit 3 bases (the checkpoint's)",
                          "give --blocks 3 or fewer")
    assert_one_line_error(*_ce(invoke("survey", "--out", str(problem))), "--out", "not a folder")
    out = tmp_path / "s"
    code, _, err = invoke("survey", "--problems", "1", "--blocks", "2", "--gallery", "0",
                          "--workers", "1", "--out", str(out))
    assert code == 0, err[-2000:]
    assert_one_line_error(*_ce(invoke("survey", "--problems", "2", "--blocks", "2",
                                      "--workers", "1", "--out", str(out))),
                          "a survey of 1 problem, not 2", "--problems")  # (prob34 X4)


def test_survey_rerun_refuses_records_it_cannot_count_and_appends_nothing(tmp_path):
    """problems.jsonl edited by hand: a record outside --problems, an index that is no
    integer, a key missing: one line, exit 2, before anything is appended; the file as it
    was continues (nothing to run) to the same survey."""
    out = tmp_path / "s"
    args = ("survey", "--problems", "2", "--blocks", "2", "--gallery", "0", "--workers", "1",
            "--out", str(out))
    code, _, err = invoke(*args)
    assert code == 0, err[-2000:]
    records, first = out / "problems.jsonl", (out / "survey.json").read_bytes()
    good = records.read_text()
    recs = [json.loads(x) for x in good.splitlines()]
    assert [r["index"] for r in recs] == [0, 1]

    def edit(j, **change):
        rec = {k: v for k, v in {**recs[j], **change}.items() if v is not None}
        return "".join(json.dumps(rec if i == j else r) + "\n" for i, r in enumerate(recs))

    for text, needle in (
            (good + json.dumps({**recs[0], "index": 7}) + "\n",
             ":3: not a survey record (index 7 is not one of problems 0..1)"),
            (edit(1, index="1"), ':2: not a survey record (index "1" is not an integer)'),
            (edit(1, index=True), "(index true is not an integer)"),
            (edit(0, index=0.0), "(index 0.0 is not an integer)"),
            (edit(0, index=-1), "(index -1 is not one of problems 0..1)"),
            (edit(1, compiled=None), ":2: not a survey record (no 'compiled')"),
            (edit(0, index=None), ":1: not a survey record (no 'index')"),
            (edit(0, compiled={"distance": 0}), "('compiled': is not an episode's record)"),
            (edit(0, compiled={**recs[0]["compiled"], "movement_penalty": float("nan")}),
             "('compiled': movement_penalty nan is not a finite number >= 0)"),
            (edit(0, compiled={**recs[0]["compiled"], "distance": 5}),
             "('compiled': distance 5 is more than the goal's"),
            (edit(0, compiled={**recs[0]["compiled"], "distance": 1, "failures": []}),
             "('compiled': failures: not one per missing goal pair"),
            (edit(0, compiled={**recs[0]["compiled"], "events": 1.5}),
             "('compiled': events 1.5 is not a whole number)"),
            (edit(0, compiled={**recs[0]["compiled"], "phase_penalties": {"fly": 1.0}}),
             "('compiled': phase_penalties is not a table"),
            # check14 F6: the penalties by phase add up to the episode's; a step per motion
            (edit(0, compiled={**recs[0]["compiled"],
                               "movement_penalty": recs[0]["compiled"]["movement_penalty"] + 5}),
             "('compiled': phase_penalties do not add up to movement_penalty)"),
            (edit(0, compiled={**recs[0]["compiled"], "physics_steps": 0}),
             "('compiled': physics_steps are fewer than its motions"),
            (edit(0, compiled={**recs[0]["compiled"], "joints": [[0.0] * 6]}),
             "('compiled': joints and poses: one without the other)"),
            ("[1, 2]\n" + good, ":1: not a survey record"),
            (edit(1, problem=recs[0]["problem"]), "(problem 1 is not the one seed 0 draws)"),
            (edit(0, world_seed=recs[0]["world_seed"] + 1), "(problem 0 is not the one seed"),
            # fuzz15 F14: == took 2.0 for 2 and false for 0, and survey.json echoed them
            (edit(0, blocks=float(recs[0]["blocks"])), "(problem 0 is not the one seed"),
            (edit(0, seed=[bool(x) if i != 1 else x for i, x in enumerate(recs[0]["seed"])]),
             "(problem 0 is not the one seed"),
            (good + json.dumps({**recs[1], "compiled": {**recs[1]["compiled"],
                                                        "events": recs[1]["compiled"]["events"] + 1}})
             + "\n", ":3: not a survey record (problem 1 is recorded differently on an earlier")):
        records.write_text(text)
        assert_one_line_error(*_ce(invoke(*args)), needle)
        assert records.read_text() == text  # nothing appended
    # an exact repeat (a line written twice) is counted once
    records.write_text(good + good.splitlines(keepends=True)[1])
    code, _, err = invoke(*args)
    assert code == 0, err[-2000:]
    assert (out / "survey.json").read_bytes() == first
    records.write_text(good)
    code, _, err = invoke(*args)
    assert code == 0, err[-2000:]
    assert records.read_text() == good and (out / "survey.json").read_bytes() == first
    config = out / "survey_config.json"
    settings = json.loads(config.read_text())
    for key, value in (("problems", 2.0), ("gallery", False), ("seed", 0.0)):
        config.write_text(json.dumps({**settings, key: value}))  # fuzz15 F14
        assert_one_line_error(*_ce(invoke(*args)), f"holds a survey with other settings ({key})")
    config.write_text(json.dumps(settings))
    # records without the configuration they were made under: their settings are unknown, so
    # no flags can be checked against them (a --noise 0.05 rerun kept the noiseless records)
    (out / "survey_config.json").unlink()
    assert_one_line_error(*_ce(invoke(*args[:-2], "--noise", "0.05", "--out", str(out))),
                          "holds survey records but no survey_config.json")
    assert records.read_text() == good and not (out / "survey_config.json").exists()


def test_a_codec_too_small_for_its_recalls_is_refused_in_one_line(tmp_path):
    """Random codes of 4 neurons for 10 symbols: the compiled network recalls a wrong symbol
    from a clean key (the NVM would end with r0 != j where the RVM holds j), so `run` refuses
    the program in one line, exit status 2, before running it; the RVM, which has no codes,
    runs it."""
    prog = tmp_path / "tiny_codec.nasm"
    prog.write_text(".register r0 a b c d e f g h i j\n.codec r0 random 4\n"
                    "main:\n    put r0 a\n    put r0 j\n    halt\n")
    for machine in ("nvm", "both"):
        p = run_subprocess("run", str(prog), "--machine", machine, "--json", timeout=120)
        assert_one_line_error(p.returncode, p.stderr,
                              "layer 'r0' (4 random neurons, 10 symbols) is too small",
                              "a wrong symbol or none")
        assert p.stdout == ""
    rvm = run_subprocess("run", str(prog), "--machine", "rvm", "--json", timeout=120)
    assert rvm.stderr.strip() == "" and json.loads(rvm.stdout)["final"]["r0"] == "j"


def test_a_codec_with_thin_margins_warns_in_one_line(tmp_path):
    """Random codes whose clean recalls still name the right symbol, with margins under 0.5:
    a one-line warning, and the run goes on (here the NVM matches the RVM)."""
    prog = tmp_path / "thin_codec.nasm"
    prog.write_text(THIN_CODEC)
    p = run_subprocess("run", str(prog), "--machine", "both", "--json", timeout=120)
    assert p.returncode == 0, p.stderr
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert lines and all(x.startswith("neurovm: warning: ") for x in lines)
    assert "decoding margin 0.41 (< 0.5)" in lines[0]
    out = json.loads(p.stdout)
    assert out["traces_equal"] and out["nvm"]["ticks"] == out["rvm"]["ticks"] == 109


THIN_CODEC = countdown_program(64)


# --------------------------------------------------------------------------- damaged result folders

def _damage(path: Path, how: str) -> None:
    """Put a folder, binary junk or text that is no record where a result file belongs."""
    if path.exists():
        path.unlink()
    if how == "folder":
        path.mkdir()
    elif how == "binary":
        path.write_bytes(b"\xff\xfe\x00junk\x81\n")
    elif how == "no_iteration":
        path.write_text("reward,mean_symbolic_distance\n-1.0,0.5\n")
    else:
        path.write_text("iteration,reward\nnot,a number\n")


RECORD_FILES = {  # command -> (its appended record file, what the message calls it, args)
    "validate": ("trials.jsonl", "a trials file",
                 ["validate", "--trials", "1", "--blocks", "3", "--workers", "1", "--resume"]),
    "survey": ("problems.jsonl", "a survey records file",
               ["survey", "--problems", "1", "--blocks", "3", "--gallery", "0", "--workers", "1"]),
}


@pytest.mark.parametrize("cmd", sorted(RECORD_FILES))
@pytest.mark.parametrize("how,needle", [("folder", "is a folder, not {}"),
                                        ("binary", "not {}: the file is not UTF-8 text")])
def test_a_rerun_over_a_damaged_record_file(tmp_path, cmd, how, needle):
    """validate --resume and a survey rerun read their appended records back first."""
    name, what, args = RECORD_FILES[cmd]
    out = tmp_path / "o"
    out.mkdir()
    _damage(out / name, how)
    assert_one_line_error(*_ce(invoke(*args, "--out", str(out))), needle.format(what))


@pytest.mark.parametrize("how,needle", [("folder", "is a folder, not a metrics file"),
                                        ("binary", "not a neurovm metrics file"),
                                        ("text", "not a neurovm metrics file"),
                                        ("no_iteration", "not a neurovm metrics file"),
                                        ("nan", "metrics.csv:2: mean_reward is nan, not a"),
                                        ("inf", "metrics.csv:2: mean_reward is -inf, not a")])
def test_train_resume_over_a_damaged_metrics_file(trained, tmp_path, how, needle):
    """A damaged metrics.csv is refused before the run resumes (a NaN or an infinity too:
    the curve would carry it; only a split-half cosine may be NaN, which the run writes)."""
    import shutil

    out = tmp_path / "t"
    shutil.copytree(trained, out)
    metrics = out / "metrics.csv"
    if how in ("nan", "inf"):
        head, row = metrics.read_text().splitlines()[:2]
        cells = row.split(",")
        assert head.split(",")[1] == "mean_reward"
        cells[1] = "nan" if how == "nan" else "-1e999"
        metrics.write_text(head + "\n" + ",".join(cells) + "\n")
        # the run's own NaN cosines (one problem: no halves to compare) resume elsewhere
        assert cells[head.split(",").index("grad_cosine_ik")] == "nan"
    else:
        _damage(metrics, how)
    args = ["train", "--iterations", "2", *TINY_TRAIN, "--resume", "--out", str(out)]
    assert_one_line_error(*_ce(invoke(*args)), needle)


def test_train_resume_refuses_a_metrics_file_that_lacks_columns(trained, tmp_path):
    """fuzz12 B1: a metrics.csv cut to its first 3 columns was a KeyError traceback; now one
    line naming the file and the missing columns, before anything is rewritten. The whole
    file still resumes."""
    import shutil

    out = tmp_path / "t"
    shutil.copytree(trained, out)
    metrics = out / "metrics.csv"
    whole = metrics.read_text()
    metrics.write_text("".join(",".join(ln.split(",")[:3]) + "\n" for ln in whole.splitlines()))
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    args = ["train", "--iterations", "1", *TINY_TRAIN, "--resume", "--out", str(out)]
    assert_one_line_error(*_ce(invoke(*args)), "metrics.csv: no column noiseless_symbolic_"
                          "distance, noiseless_reward, mean_movement_penalty and ", " more")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    metrics.write_text(whole)
    code, _, err = invoke(*args)
    assert code == 0, err
    assert metrics.read_text() == whole


def test_tune_table_over_a_summary_that_is_no_object_and_an_out_under_a_file(trained, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    (run / "summary.json").write_text("[1, 2]\n")
    assert_one_line_error(*_ce(invoke("tune-table", str(run))), "not a training summary")
    (tmp_path / "afile").write_text("x")
    assert_one_line_error(*_ce(invoke("tune-table", str(trained), "--out",
                                      str(tmp_path / "afile" / "sub"))), "is a file")
    assert not (tmp_path / "afile").is_dir()


def test_an_os_error_anywhere_is_one_line_naming_the_file(problem, monkeypatch):
    """The last line of defence for files: an OSError that no reader turned into a message
    (a disk full, a file vanishing) is still one line with its file, status 2."""
    import neurovm.blocks.problem as bp

    def full(path):
        raise OSError(28, "No space left on device", "/somewhere/out.json")

    monkeypatch.setattr(bp, "load_problem", full)
    assert_one_line_error(*_ce(invoke("solve", str(problem))),
                          "/somewhere/out.json: No space left on device")


def test_a_program_with_a_byte_order_mark_assembles(tmp_path):
    from clihelp import ROOT

    text = (ROOT / "examples" / "countdown.nasm").read_text()
    f = tmp_path / "bom.nasm"
    f.write_bytes(b"\xef\xbb\xbf" + text.encode())
    with_mark, plain = invoke("asm", str(f)), invoke("asm", str(ROOT / "examples" / "countdown.nasm"))
    assert with_mark[0] == plain[0] == 0, with_mark[2]
    assert with_mark[1] == plain[1]


def test_a_refusal_after_pybullet_is_loaded_is_still_one_line(tmp_path, problem):
    """PyBullet writes a banner on stderr when imported; neurovm imports it with the banner
    sent to the null device, so a refusal after the import is one line (a true process)."""
    p = run_subprocess("render", str(problem), "--out", str(tmp_path / "still.jpg"), timeout=120)
    assert_one_line_error(p.returncode, p.stderr, "write a .png file")
    assert p.stderr.count("\n") == 1, p.stderr


@pytest.mark.parametrize("damage,needle", [
    ("no_metrics", "does not match checkpoint.pt"),
    ("row_twice", "does not match checkpoint.pt"),
    ("no_checkpoint", "holds 1 iterations but there is no checkpoint.pt"),
    # fuzz15 F7/F9: a column twice (the last one's values were taken), values no run writes
    ("column_twice", "metrics.csv: column mean_reward given twice"),
    ("negative_motions", "metrics.csv:2: motions is -9.0, below 0"),
    ("positive_reward", "metrics.csv:2: mean_reward is 1e+300, above 0"),
    ("cosine_past_1", "metrics.csv:2: grad_cosine_ik is 1.5, not a cosine"),
])
def test_train_resume_refuses_metrics_that_are_not_the_checkpoints(trained, tmp_path, damage,
                                                                   needle):
    """A resumed run keeps one metrics row per checkpointed iteration; a folder whose
    metrics.csv lost rows, repeats one, or has no checkpoint behind it is refused, and its
    files are left as they were."""
    import shutil

    out = tmp_path / "t"
    shutil.copytree(trained, out)
    metrics = out / "metrics.csv"
    if damage == "no_metrics":
        metrics.unlink()
    elif damage == "row_twice":
        lines = metrics.read_text().splitlines()
        metrics.write_text("\n".join([*lines, lines[1]]) + "\n")
    elif damage == "column_twice":
        head, *rows = metrics.read_text().splitlines()
        metrics.write_text("\n".join([head + ",mean_reward", *(r + ",1" for r in rows)]) + "\n")
    elif damage != "no_checkpoint":
        column, value = {"negative_motions": ("motions", "-9"), "positive_reward": (
            "mean_reward", "1e300"), "cosine_past_1": ("grad_cosine_ik", "1.5")}[damage]
        head, row = metrics.read_text().splitlines()
        cells = row.split(",")
        cells[head.split(",").index(column)] = value
        metrics.write_text(f"{head}\n{','.join(cells)}\n")
    else:
        (out / "checkpoint.pt").unlink()
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    args = ["train", "--iterations", "2", *TINY_TRAIN, "--resume", "--out", str(out)]
    assert_one_line_error(*_ce(invoke(*args)), needle)
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


@pytest.mark.parametrize("cmd", ["solve", "demo", "render"])
@pytest.mark.parametrize("name,needle", [("x.txt", "write a"), ("no/such/x.gif", "no folder"),
                                          ("afile/y.gif", "is a file, not a folder"), ("adir.gif", "is a directory")])
def test_result_files_are_checked_before_the_episode(problem, tmp_path, monkeypatch, cmd,
                                                     name, needle):
    """--record (solve, demo) and render's --out are refused before any episode runs."""
    from neurovm import episode

    def never(*a, **k):
        raise AssertionError("the episode ran before the result file was checked")

    monkeypatch.setattr(episode, "solve", never)
    (tmp_path / "afile").write_text("a file where a folder would be")
    (tmp_path / ("adir.png" if cmd == "render" else "adir.gif")).mkdir()
    target = str(tmp_path / (name.replace(".gif", ".png") if cmd == "render" else name))
    args = {"solve": ["solve", str(problem), "--sim", "pybullet", "--record", target],
            "demo": ["demo", "--record", target],
            "render": ["render", str(problem), "--out", target]}[cmd]
    assert_one_line_error(*_ce(invoke(*args)), needle)


def test_gui_without_a_display_is_refused_not_hung(problem, monkeypatch):
    """PyBullet's GUI connect never returns without a display: --gui is refused first."""
    import sys

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    args = ["solve", str(problem), "--sim", "pybullet", "--gui"]
    assert_one_line_error(*_ce(invoke(*args)), "--gui needs an X display, and DISPLAY is not set")
    # Wayland alone: PyBullet's GUI needs X
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert_one_line_error(*_ce(invoke(*args)), "DISPLAY is not set")


def test_gui_with_a_display_no_server_answers_at_is_refused_not_hung(problem, monkeypatch):
    """A stale DISPLAY (closed ssh -X session, stopped Xvfb) hung PyBullet's GUI connect: the
    display is probed first. The oracle for a reachable one: a TCP listener at 6000 + N that
    answers X11's connection setup."""
    import os
    import socket
    import sys
    import threading

    from neurovm.sim.display import x_display_problem, x_display_reachable

    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("XAUTHORITY", os.devnull)
    # fuzz26 A1: a listener that accepts and closes (a stale ssh -X forward) hung PyBullet's
    # GUI connect for ever, deaf to SIGTERM: the probe now asks for X11's connection setup,
    # and only a server that answers it with success (first byte 1) counts
    for answer, expected in ((b"\1\0\x0b\0\0\0\0\0", None), (b"", "no X server answers"),
                             (b"HTTP/1.1 400", "no X server answers"),
                             (b"\0\x05\x0b\0\0\0\0\0", "refuses the connection")):
        with socket.socket() as server:
            server.bind(("127.0.0.1", 0))
            server.listen(2)
            port = server.getsockname()[1]
            assert port > 6000

            def serve(server=server, answer=answer):
                for _ in range(2):
                    conn, _ = server.accept()
                    with conn:
                        request = conn.recv(12)
                        assert request[:1] == b"l" and request[2:4] == b"\x0b\0"  # (11.0)
                        conn.sendall(answer)

            thread = threading.Thread(target=serve, daemon=True)
            thread.start()
            got = x_display_problem(f"127.0.0.1:{port - 6000}", timeout=2)
            assert got == expected or expected in (got or ""), (answer, got)
            assert x_display_reachable(f"127.0.0.1:{port - 6000}.0") is (expected is None)
            thread.join(5)
    assert not x_display_reachable(f"127.0.0.1:{port - 6000}", timeout=0.5)
    free = next(n for n in range(99, 200) if not os.path.exists(f"/tmp/.X11-unix/X{n}"))
    for display in (f":{free}", f"unix:{free}.0", "nonsense", ":x"):
        assert not x_display_reachable(display, timeout=0.5)
    monkeypatch.setenv("DISPLAY", f":{free}")
    args = ["solve", str(problem), "--sim", "pybullet", "--gui"]
    assert_one_line_error(*_ce(invoke(*args)), f"no X server answers at DISPLAY=':{free}'")


def test_validate_resume_refuses_a_record_of_another_problem(tmp_path):
    out = tmp_path / "v"
    args = ["validate", "--trials", "1", "--blocks", "3", "--workers", "1", "--out", str(out)]
    code, _, err = invoke(*args)
    assert code == 0, err
    trials = out / "trials.jsonl"
    rec = json.loads(trials.read_text())
    rec["problem"]["goal"] = list(reversed(rec["problem"]["goal"]))
    trials.write_text(json.dumps(rec) + "\n")
    assert_one_line_error(*_ce(invoke(*args, "--resume")), "holds another problem than --seed 0")


def test_an_address_without_the_ray_backend_is_refused(trained, tmp_path):
    for cmd in (["train", "--iterations", "1", *TINY_TRAIN, "--out", str(tmp_path / "t")],
                ["validate", "--blocks", "3", "--trials", "1", "--out", str(tmp_path / "v")],
                ["evaluate", str(trained / "checkpoint.pt"), "--problems", "1"]):
        assert_one_line_error(*_ce(invoke(*cmd, "--address", "127.0.0.1:6379")),
                              "--address names a Ray cluster: it needs --backend ray")
    assert not (tmp_path / "t").exists() and not (tmp_path / "v").exists()


def test_a_bad_connection_default_names_its_line_and_column(tmp_path):
    f = tmp_path / "d.nasm"
    f.write_text(".register num n0 n1\n.connection c num num default zz\nmain:\n    halt\n")
    assert_one_line_error(*_ce(invoke("asm", str(f))), "d.nasm:2:31: default 'zz' is not a symbol")


@pytest.mark.parametrize("lines,needle", [
    ([".connection c num num", ".memory c n0 n1", ".memory c n0 n0"],
     ":4:11: c already has another .memory value for key 'n0' (line 3)"),
    ([".stack 4", ".stack 8"], ":3:8: the stack depth is already set to another value (line 2)"),
])
def test_a_directive_repeated_with_another_value_is_refused(tmp_path, lines, needle):
    """The last of two .memory values for one key, or of two .stack depths, would win
    silently: refused, with both lines named. The same line twice is harmless: accepted."""
    f = tmp_path / "twice.nasm"
    f.write_text("\n".join([".register num n0 n1", *lines, "main:", "    halt"]) + "\n")
    assert_one_line_error(*_ce(invoke("asm", str(f))), needle)
    f.write_text("\n".join([".register num n0 n1", *lines[:-1], lines[-2], "main:", "    halt"])
                 + "\n")
    code, _, err = invoke("asm", str(f))
    assert code == 0, err


def test_machine_connection_names_are_refused_where_declared(tmp_path):
    f = tmp_path / "inc.nasm"
    for name in ("inc", "stash_r0", "mov_a_b"):
        f.write_text(f".register num n0 n1\n.connection {name} num num\nmain:\n    halt\n")
        assert_one_line_error(*_ce(invoke("asm", str(f))), "inc.nasm:2:13:",
                              f"connection name {name!r} is reserved for the machine")


# ---------------------------------------------------------------- fuzz campaign 10 (Dec 18)


def test_trace_registers_are_checked_first_and_shape_the_json(problem):
    t0 = time.perf_counter()
    assert_one_line_error(*_ce(invoke("trace", str(problem), "--registers", "ipt,nosuch")),
                          "--registers: unknown register 'nosuch'; have ipt, spt")
    assert time.perf_counter() - t0 < 3  # before the NVM run, not after it
    assert_one_line_error(*_ce(invoke("trace", str(problem), "--registers", "ipt,loc,ipt")),
                          "--registers: 'ipt' given twice")  # (fuzz21 C6: two columns)
    code, out, err = invoke("trace", str(problem), "--machine", "rvm", "--registers", "loc, ipt",
                            "--start", "1", "--ticks", "3", "--json")  # (C6: ' ipt' unknown)
    assert code == 0, err
    j = json.loads(out)
    code, out, _ = invoke("trace", str(problem), "--machine", "rvm", "--start", "1", "--ticks",
                          "3", "--json")
    full = json.loads(out)
    assert j["registers"] == ["loc", "ipt"] and len(j["rows"]) == 3
    li, ii = full["registers"].index("loc"), full["registers"].index("ipt")
    for row, whole in zip(j["rows"], full["rows"]):  # the oracle: the unfiltered rows
        assert row["values"] == [whole["values"][li], whole["values"][ii]]
        assert row["gates"] == whole["gates"]


@pytest.mark.parametrize("heldout", ["x", [1], {"paired": {"reward": {"compiled": 1}}}])
def test_tune_table_refuses_a_summary_of_another_shape(trained, tmp_path, heldout):
    run = tmp_path / "cfg"
    run.mkdir()
    summary = json.loads((trained / "summary.json").read_text())
    summary["heldout"] = heldout
    (run / "summary.json").write_text(json.dumps(summary))
    assert_one_line_error(*_ce(invoke("tune-table", str(run), "--out", str(tmp_path / "t"))),
                          "is not a training run's summary")
    assert not (tmp_path / "t").exists()


def _set(doc: dict, path: str, value) -> dict:
    *parents, last = path.split(".")
    for k in parents:
        doc = doc[k]
    doc[last] = value


@pytest.mark.parametrize("path, value, needle", [
    ("seed", 5, "seed 5 is not the run's configured 0"),
    ("algo", "ppo", "algo 'ppo' is not the run's configured 'vpg'"),
    ("iterations", 99, "iterations 99 is not the run's configured 64"),
    ("episodes", -3, "episodes -3 is not iterations x problems x episodes (16384)"),
    ("wall_seconds", -1.0, "wall_seconds -1.0 is not a duration"),
    ("heldout.problems", 50, "heldout.problems 50 is not the episodes' 64 problems"),
    ("heldout.seconds", -3.0, "heldout.seconds -3.0 is not a duration"),
    ("last_iteration.iteration", 70, "last_iteration.iteration 70 is not the run's last"),
    ("heldout.paired.reward.difference.mean", 5.0,
     "heldout.paired.reward.difference.mean is not what its episodes give"),
    ("heldout.paired.symbolic_distance.tuned", 0.01,
     "heldout.paired.symbolic_distance.tuned is not what its episodes give"),
    # fuzz15 F17/F18: counts of another type; held-out sizes the episodes or the run deny
    ("seed", False, "seed False is not a whole number"),
    ("iterations", 64.0, "iterations 64.0 is not a whole number"),
    ("heldout.noisy_episodes", 5, "heldout.noisy_episodes 5 is not the episodes' 15 noisy"),
    ("heldout.bases", 7, "heldout.bases 7 is not the run's bases 5"),
    ("config.heldout_problems", 32, "heldout.problems 64 is not the run's heldout_problems 32"),
    ("heldout.bases", 5.0, "heldout.bases 5.0 is not a whole number"),  # check15 K3
    ("heldout.iteration", True, "heldout.iteration True is not a whole number"),
    # fuzz22 B1: what `train --resume` would take for damaged, the table took
    ("heldout.iteration", 7, "heldout.iteration 7 is not the run's iterations 64"),
    ("heldout.seed", 99, "heldout.seed 99 is not the run's held-out check's seed 0"),
    ("heldout", None, "heldout is missing, though the run's heldout_problems is 64"),
    ("heldout.seconds", 1e300, "wall_seconds 2"),
    ("wall_seconds", 600000.0, "wall_seconds 600000.0 is not training_seconds + heldout.seconds"),
    # fuzz23 A1/B1: the new count (a list crashed train --resume's reading)
    ("heldout.machine_did_not_halt", [1], "heldout.machine_did_not_halt [1] is not a count"),
    ("heldout.machine_did_not_halt", {"compiled": 5, "tuned": -3},
     "heldout.machine_did_not_halt {'compiled': 5, 'tuned': -3} is not a count per weight"),
])
def test_tune_table_refuses_a_summary_that_contradicts_itself(tmp_path, path, value, needle):
    """fuzz14 A2: a summary whose settings, counts or held-out statistics (recomputed from
    the per-episode numbers it keeps) disagree is one line naming the file and field."""
    cfg = _tuning_copy(tmp_path / "vpg")
    f = cfg / "repeat-0" / "summary.json"
    summary = json.loads(f.read_text())
    _set(summary, path, value)
    f.write_text(json.dumps(summary))
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))), "summary.json: " + needle)


def test_tune_table_refuses_a_summary_config_that_is_not_the_runs(tmp_path):
    """fuzz15 F17: tune-table reported the settings of the summary's own config block (an
    edited lr 0.5, world hard) over the run's config.json, which a run writes alike."""
    from clihelp import ROOT

    cfg = _tuning_copy(tmp_path / "vpg")
    src = ROOT / "benchmarks/results/tuning/vpg/repeat-0/config.json"
    (cfg / "repeat-0" / "config.json").write_bytes(src.read_bytes())
    code, _, err = invoke("tune-table", str(cfg))
    assert code == 0, err
    f = cfg / "repeat-0" / "summary.json"
    summary = json.loads(f.read_text())
    summary["config"]["lr"] = 0.5
    f.write_text(json.dumps(summary))
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))),
                          "summary.json: config.lr 0.5 is not its run's config.json (0.0005)")


def test_tune_table_refuses_metrics_of_another_length_and_a_missing_folder(tmp_path):
    cfg = _tuning_copy(tmp_path / "vpg")
    assert invoke("tune-table", str(cfg), "--out", str(tmp_path / "ok"))[0] == 0  # as committed
    m = cfg / "repeat-0" / "metrics.csv"
    m.write_text("".join(m.read_text().splitlines(keepends=True)[:-1]))  # the last row gone
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg), "--out", str(tmp_path / "t"))),
                          "metrics.csv: 63 iterations, where its summary.json says 64")
    assert_one_line_error(*_ce(invoke("tune-table", str(tmp_path / "nowhere"))),
                          "nowhere: no such folder")


def test_tune_table_removes_its_own_temporaries_a_kill_left_and_writes_the_table_last(
        tmp_path, monkeypatch):
    """fuzz18 C4: a tune-table killed mid-write left `.fig14_vpg.png.<8 random>.png`, which
    every rerun kept, and the table files came before the figure. Now a rerun removes the
    temporaries of its own outputs (no other file) and tune_table.md, the last, marks it done."""
    from neurovm.experiments import train_records

    cfg, out = _tuning_copy(tmp_path / "vpg"), tmp_path / "t"
    out.mkdir()
    ours = [out / ".fig14_vpg.png.neurovm-4guoscv_.png", out / ".tune_table.md.neurovm-abcd1234.tmp"]
    theirs = [out / ".notes.txt.neurovm-abcd1234.tmp", out / ".fig14_vpg.png.keep",
              out / "mine.txt", out / ".tune_table.md.abcd1234.tmp"]
    for f in ours + theirs:
        f.write_text("x")
    written = []
    real = train_records.plot_repeats
    monkeypatch.setattr(train_records, "plot_repeats",
                        lambda runs, path, *labels: (written.append(path.name),
                                                     real(runs, path, *labels)))
    from neurovm import atomic
    real_write = atomic.write_text
    monkeypatch.setattr(atomic, "write_text",
                        lambda path, text: (written.append(Path(path).name), real_write(path, text)))
    code, _, err = invoke("tune-table", str(cfg), "--out", str(out))
    assert code == 0, err
    assert not any(f.exists() for f in ours) and all(f.exists() for f in theirs)
    assert written == ["fig14_vpg.png", "tune_table.json", "tune_table.md"]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "fig14_vpg.png", "mine.txt", "tune_table.json", "tune_table.md"]


def test_tune_table_names_a_summary_of_another_kind_and_a_field_it_lacks(tmp_path):
    """fuzz19 C2: a finished run whose summary.json is validate's was "no training run
    summary ...: is the run finished?", and one of the right format with nothing else ended
    in "(KeyError: 'seed')". Now the file is named with its format, and the missing field."""
    cfg = _tuning_copy(tmp_path / "vpg")
    run = cfg / "repeat-0"
    run.rename(tmp_path / "one")  # a single run's folder
    one = tmp_path / "one"
    (one / "summary.json").write_text('{"format": "neurovm-validate-summary-2", "trials": 5}')
    assert_one_line_error(*_ce(invoke("tune-table", str(one))),
                          "one/summary.json: not a training run's summary (format "
                          "'neurovm-validate-summary-2', expected neurovm-train-summary-1)")
    (one / "summary.json").write_text('{"format": "neurovm-train-summary-1"}')
    line = assert_one_line_error(*_ce(invoke("tune-table", str(one))),
                                 "a summary.json there is not a training run's summary (it lacks")
    assert "KeyError" not in line


def _tuning_copy(folder: Path, repeats=(0,), src: str = "vpg") -> Path:
    """A configuration folder of committed runs (summary.json and metrics.csv of each)."""
    from clihelp import ROOT

    for r in repeats:
        (folder / f"repeat-{r}").mkdir(parents=True)
        for name in ("summary.json", "metrics.csv"):
            (folder / f"repeat-{r}" / name).write_bytes(
                (ROOT / "benchmarks/results/tuning" / src / f"repeat-{r}" / name).read_bytes())
    return folder


def test_a_number_flag_that_rounds_to_zero_is_named_so(tmp_path):
    """fuzz22 C4: `--lr 1e-400` was refused as "0.0 is not a number in (0, 1]", and `survey
    --noise 1e-400` ran noiseless without a word."""
    for args in (("train", "--lr", "1e-400", "--out", str(tmp_path / "t")),
                 ("survey", "--noise", "1e-400", "--out", str(tmp_path / "s"))):
        assert_one_line_error(*_ce(invoke(*args)), "'1e-400' is too small: it rounds to 0")
    # fuzz23 C6: --world values the same way, and a typed value past a bound that its float
    # rounds onto (--lr 1.00000000000000001 ran as 1)
    for args, says in (
            (("--world", "friction_scale=1e-400"), "friction_scale=1e-400 is too small: it rounds"),
            (("--world", "size_spread=1e-400"), "size_spread=1e-400 is too small: it rounds to 0"),
            (("--world", "friction_scale=4.0000000000000000001"),
             "friction_scale must be a finite number in [0.05, 4], got 4.0000000000000000001"),
            (("--lr", "1.00000000000000001"), "1.00000000000000001 is not a number in (0, 1]")):
        assert_one_line_error(*_ce(invoke("train", *args, "--out", str(tmp_path / "t"))), says)
    assert not list(tmp_path.iterdir())
    from neurovm.limits import typed_misfit

    assert [typed_misfit(t, 0.05, 4) for t in ("0.05", "4", "4.0", "0.0499999999999999999",
                                               "1e-320", "2")] == [
        None, None, None, "out of range", None, None]


def test_tune_table_refuses_an_empty_folder_name(tmp_path, monkeypatch):
    """fuzz22 C5: `tune-table ""` read the working folder as a configuration."""
    monkeypatch.chdir(tmp_path)
    for args in (("",), ("nosuch", ""), (" ",)):
        assert_one_line_error(*_ce(invoke("tune-table", *args)), "a FOLDER is an empty name")


def test_tune_table_counts_each_repeat_digits_folder_once(tmp_path):
    """A copy like repeat-0-backup is no run; repeat-00 next to repeat-0 is refused."""
    import shutil

    cfg = _tuning_copy(tmp_path / "cfg", (0, 1))
    shutil.copytree(cfg / "repeat-0", cfg / "repeat-0-backup")
    code, out, err = invoke("tune-table", str(cfg), "--json")
    assert code == 0, err
    assert [r["seed"] for r in json.loads(out)["configurations"][0]["runs"]] == [0, 1]
    shutil.copytree(cfg / "repeat-1", cfg / "repeat-01")
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))),
                          "repeat-01 and repeat-1 are both repeat 1")
    shutil.rmtree(cfg / "repeat-01")  # fuzz16 B5: a folder and one of its own repeats
    (cfg / "table.md").write_text("x")  # fuzz16 C4: a repeat linked to its folder (whose
    (cfg / "summary.json").write_text('{"format": "neurovm-tune-table-1"}')  # aggregate)
    (cfg / "repeat-2").symlink_to(".")
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))),
                          "repeat-2 is a symbolic link: a repeat is its folder's own run")
    (cfg / "repeat-2").unlink()
    other = _tuning_copy(tmp_path / "other", (0,))  # fuzz23 B3: one run in two rows
    shutil.rmtree(other / "repeat-0")
    (other / "repeat-0").symlink_to(cfg / "repeat-0")
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg), str(other))),
                          "repeat-0 is a symbolic link")
    (cfg / "summary.json").unlink()
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg), str(cfg / "repeat-0"))),
                          "repeat-0 lies inside", "whose runs it is")


def test_tune_table_refuses_one_run_counted_twice_and_metrics_out_of_order(tmp_path):
    """fuzz15 F5: a copied repeat folder (repeat-2 holding repeat-1's run, seed 1) was a
    third independent run in every count; F8: with --out, metrics rows whose iterations are
    not 0..I-1 in order were drawn (train --resume refuses them)."""
    import shutil

    cfg = _tuning_copy(tmp_path / "cfg", (0, 1))
    shutil.copytree(cfg / "repeat-1", cfg / "repeat-2")
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))),
                          "repeat-1 and repeat-2 are both runs of seed 1")
    shutil.rmtree(cfg / "repeat-2")
    (cfg / "repeat-1").rename(cfg / "repeat-5")  # check15 K4: seed S + r, renamed
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))),
                          "repeat-0 is a run of seed 0 and repeat-5 of seed 1")
    (cfg / "repeat-5").rename(cfg / "repeat-1")
    metrics = cfg / "repeat-1" / "metrics.csv"
    head, first, second, *rest = metrics.read_text().splitlines()
    metrics.write_text("\n".join([head, second, first, *rest]) + "\n")  # iterations 1, 0, 2..
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg), "--out", str(tmp_path / "o"))),
                          "metrics.csv: iterations 0..63 expected once each, in order")
    assert not (tmp_path / "o").exists()
    # F26: without --out too (the table alone read no metrics.csv), and NaN where no run has it
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))), "iterations 0..63 expected")
    metrics.write_text("\n".join([head, first.replace(",", ",nan,", 1).rsplit(",", 1)[0],
                                  second, *rest]) + "\n")
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg))), "metrics.csv:2: mean_reward is nan")


def test_tune_table_refuses_a_folder_twice_and_names_that_collide(tmp_path):
    a, b = _tuning_copy(tmp_path / "a" / "cfg"), _tuning_copy(tmp_path / "b" / "cfg", (1,))
    out = tmp_path / "t"
    for args, needle in (((a, b), f"{a} and {b}: both labelled 'cfg' in the table"),
                         ((a, tmp_path / "a" / "." / "cfg"), "the same folder, given twice")):
        assert_one_line_error(*_ce(invoke("tune-table", *map(str, args), "--out", str(out))),
                              needle)
    c, d = _tuning_copy(tmp_path / "x y"), _tuning_copy(tmp_path / "x_y", (1,))
    assert_one_line_error(*_ce(invoke("tune-table", str(c), str(d))),
                          "both drawn in fig14_x_y.png")
    assert not out.exists()
    code, _, err = invoke("tune-table", str(a), str(d), "--out", str(out))
    assert code == 0, err
    assert sorted(f.name for f in out.glob("fig14_*")) == ["fig14_cfg.png", "fig14_x_y.png"]


@pytest.mark.parametrize("damage,needle", [
    ("metrics:iteration,x\n0,abc\n", "repeat-1/metrics.csv: not a neurovm metrics file"),
    ("metrics:iteration,x\n0,1\n", "metrics.csv: not a training run's metrics (no mean_reward"),
    ("metrics:iteration,mean_reward,mean_symbolic_distance\n", "metrics.csv: no iterations"),
    ("metrics:iteration,mean_reward,mean_symbolic_distance\n0,nan,0.1\n",
     "repeat-1/metrics.csv:2: mean_reward is nan, not a finite number"),
    ("metrics:iteration,mean_reward,mean_symbolic_distance\n0,-1.0,1e999\n",
     "metrics.csv:2: mean_symbolic_distance is inf, not a finite number"),
    ("no metrics", "repeat-1/metrics.csv: no such file (Figure 14 draws every run)"),
    ('"ci_low": NaN', "summary.json: heldout.paired.reward.difference.ci_low = NaN is not a"),
    ('"ci_low": -Infinity', "ci_low = -Infinity is not a finite number"),
    ('"ci_low": 1e400', "ci_low = Infinity is not a finite number"),
    ('"ci_low": 1' + "0" * 400, "ci_low = a huge integer is not a finite number"),
], ids=["metrics-junk", "metrics-columns", "metrics-empty", "metrics-nan", "metrics-inf",
        "metrics-missing", "nan", "-inf",
        "1e400", "huge-int"])
def test_tune_table_out_checks_every_input_before_it_writes(tmp_path, damage, needle):
    """A bad second configuration leaves no table, JSON or figure of the first behind."""
    import re as regex

    good, bad = _tuning_copy(tmp_path / "good"), _tuning_copy(tmp_path / "bad", (0, 1))
    metrics, summary = bad / "repeat-1" / "metrics.csv", bad / "repeat-1" / "summary.json"
    if damage == "no metrics":
        metrics.unlink()
    elif damage.startswith("metrics:"):
        metrics.write_text(damage.removeprefix("metrics:"))
    else:
        text = summary.read_text()
        assert '"ci_low": ' in text
        summary.write_text(regex.sub(r'"ci_low": [^,}\s]+', damage, text, count=1))
    out = tmp_path / "t"
    line = assert_one_line_error(*_ce(invoke("tune-table", str(good), str(bad), "--out",
                                             str(out))), needle)
    assert not out.exists(), line
    if damage.startswith('"'):  # the summaries are read without --out too
        assert_one_line_error(*_ce(invoke("tune-table", str(bad), "--json")), needle)


@pytest.mark.parametrize("value", ["abc", "1000"])
@pytest.mark.parametrize("cmd", [["validate", "--blocks", "3", "--trials", "1"],
                                 ["survey", "--problems", "1", "--blocks", "3", "--gallery", "0"]])
def test_a_build_limit_is_checked_before_a_result_folder(tmp_path, monkeypatch, cmd, value):
    monkeypatch.setenv("NEUROVM_MAX_BUILD_BYTES", value)
    out = tmp_path / "o"
    assert_one_line_error(*_ce(invoke(*cmd, "--out", str(out))), "NEUROVM_MAX_BUILD_BYTES"
                          if value == "abc" else "over the build limit of 1000 B")
    assert not out.exists()


def test_more_messages_name_the_real_cause(tmp_path):
    one = tmp_path / "one.json"
    one.write_text('{"bases": 1, "start": [["b0"]], "goal": [["b0"]]}')
    assert_one_line_error(*_ce(invoke("solve", str(one), "--sim", "pybullet")),
                          "the PyBullet world needs at least 2 bases: this problem has 1")
    assert_one_line_error(*_ce(invoke("asm", "")), "'': cannot read program: an empty file name")
    (tmp_path / "f").write_text("")
    for out in ("f/x.png", "f/y/x.png"):
        assert_one_line_error(*_ce(invoke("render", str(one), "--out", str(tmp_path / out))),
                              "f is a file, not a folder")


@pytest.mark.parametrize("what", ["summary.json", "figures"])
def test_validate_refuses_a_result_it_would_write_over_before_any_work(tmp_path, what):
    """summary.json as a folder (or figures/ as a file): refused before any trial runs and
    before the figures are drawn again, so nothing of the earlier run changes."""
    out = tmp_path / "v"
    args = ("validate", "--blocks", "3", "--trials", "1", "--workers", "1", "--out", str(out))
    code, _, err = invoke(*args)
    assert code == 0, err
    target = out / what
    if what == "figures":
        import shutil

        shutil.rmtree(target)
        target.write_text("not a folder")
    else:
        target.unlink()
        target.mkdir()
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    kind = "a folder" if what == "summary.json" else "a file"
    assert_one_line_error(*_ce(invoke(*args, "--resume")), f"{what} is {kind} where this run")
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def test_an_experiment_refuses_another_experiments_folder(trained, tmp_path):
    """validate, train and survey each refuse a folder holding another one's results (a
    validate run would have replaced a training run's summary.json), before writing."""
    v = tmp_path / "v"
    code, _, err = invoke("validate", "--blocks", "3", "--trials", "1", "--workers", "1",
                          "--out", str(v))
    assert code == 0, err
    cases = [(("validate", "--blocks", "3", "--trials", "1", "--out", str(trained)), "train"),
             (("train", "--iterations", "1", *TINY_TRAIN, "--out", str(v)), "validate"),
             (("survey", "--problems", "1", "--blocks", "3", "--gallery", "0", "--out", str(v)),
              "validate")]
    repeats = tmp_path / "repeats"  # the table and figures of `train --repeats` at the top
    (repeats / "repeat-0").mkdir(parents=True)
    (repeats / "summary.json").write_text("{}")
    cases.append((("validate", "--blocks", "3", "--trials", "1", "--out", str(repeats)),
                  "train --repeats"))
    # a single run and a --repeats folder are not each other's: the table of --repeats
    # would replace the run's summary.json, and the run's would replace the table
    cases.append((("train", "--iterations", "1", *TINY_TRAIN, "--out", str(repeats)),
                  "train --repeats"))
    cases.append((("train", "--iterations", "1", *TINY_TRAIN, "--repeats", "2",
                   "--out", str(trained)), "train"))
    for args, owner in cases:
        folder = Path(args[args.index("--out") + 1])
        before = {p: p.stat().st_mtime_ns for p in folder.rglob("*")}
        command = "train --repeats" if "--repeats" in args else args[0]
        assert_one_line_error(*_ce(invoke(*args)), f"a `neurovm {owner}` folder: give "
                              f"`{command}` a folder of its own")
        assert {p: p.stat().st_mtime_ns for p in folder.rglob("*")} == before
    # fuzz19 B2: nor a folder inside one (its figures/, tensorboard/; the run redrew its
    # figures beside the nested run's records); a --repeats run's repeat-<r> is its own
    inside = [(("validate", "--blocks", "3", "--trials", "1", "--out", str(v / "figures")),
               "validate", "trials.jsonl"),
              (("survey", "--problems", "1", "--blocks", "3", "--gallery", "0",
                "--out", str(trained / "tensorboard")), "train", "metrics.csv"),
              (("train", "--iterations", "1", *TINY_TRAIN, "--out", str(repeats / "figures")),
               "train --repeats", "repeat-0")]
    # fuzz20 B1: at any depth, and `train --out X/repeat-<r>` only in a --repeats folder
    inside += [(("validate", "--blocks", "3", "--trials", "1", "--out",
                 str(trained / "figures" / "sub" / "deeper")), "train", "metrics.csv"),
               (("train", "--iterations", "1", *TINY_TRAIN, "--out", str(v / "repeat-0")),
                "validate", "trials.jsonl"),
               (("train", "--iterations", "1", *TINY_TRAIN, "--out", str(trained / "repeat-3")),
                "train", "metrics.csv")]
    for args, owner, mark in inside:
        out = Path(args[args.index("--out") + 1])
        folder = next(p for p in out.parents if p.exists())
        before = {p: p.stat().st_mtime_ns for p in folder.rglob("*")}
        line = assert_one_line_error(*_ce(invoke(*args)), f"lies in a `neurovm {owner}` "
                                     "folder (", f" holds {mark}): give `{args[0]}` a folder")
        assert {p: p.stat().st_mtime_ns for p in folder.rglob("*")} == before, line
    project = tmp_path / "project"  # a project's own metrics.csv (no config.json) is no run
    (project / "runs").mkdir(parents=True)
    (project / "metrics.csv").write_text("epoch,loss\n")
    code, _, err = invoke("validate", "--blocks", "3", "--trials", "1", "--workers", "1",
                          "--out", str(project / "runs" / "v"))
    assert code == 0, err


@pytest.mark.parametrize("name", ["trials.jsonl", "metrics.csv", "checkpoint.pt", "summary.json",
                                  "config.json"])
def test_a_fifo_where_a_result_file_is_read_is_refused_not_waited_on(trained, tmp_path, name):
    """A FIFO in a result folder (or given as a checkpoint) is refused in one line: reading
    it would block until some writer opened it (config.json: fuzz17 A4, waited on for ever)."""
    import shutil

    run = tmp_path / "r"
    if name == "trials.jsonl":
        run.mkdir()
        args = ("validate", "--blocks", "3", "--trials", "1", "--out", str(run), "--resume")
    else:
        shutil.copytree(trained, run)
        (run / name).unlink()
        args = ("train", "--iterations", "2", *TINY_TRAIN, "--out", str(run), "--resume")
    os.mkfifo(run / name)
    assert_one_line_error(*_ce(invoke(*args)), "is not a regular file")
    assert stat.S_ISFIFO(os.stat(run / name).st_mode)
    if name == "checkpoint.pt":
        assert_one_line_error(*_ce(invoke("explain", str(run / name))), "is not a regular file")
    if name in ("summary.json", "config.json"):
        assert_one_line_error(*_ce(invoke("tune-table", str(run), "--out", str(tmp_path / "t"))),
                              f"{name}: is not a regular file")


def test_a_folder_in_use_by_another_run_is_refused(trained, tmp_path):
    """Two runs at once on one --out mixed their configs and records (two surveys counted
    every problem twice): while a run holds the folder, validate, train and survey refuse
    it in one line and change nothing; a finished run leaves no lock behind."""
    import shutil

    from neurovm.atomic import LOCK_FILE, folder_lock

    run = tmp_path / "r"
    shutil.copytree(trained, run)
    v = tmp_path / "v"
    v.mkdir()
    cases = [(run, ("train", "--iterations", "2", *TINY_TRAIN, "--out", str(run), "--resume")),
             (v, ("validate", "--blocks", "3", "--trials", "1", "--out", str(v))),
             (v, ("survey", "--problems", "1", "--blocks", "3", "--gallery", "0",
                  "--out", str(v)))]
    for folder, args in cases:
        with folder_lock(folder):  # as a run in another process would hold it
            before = {p: p.stat().st_mtime_ns for p in folder.rglob("*")}
            assert_one_line_error(*_ce(invoke(*args)), "is in use by another neurovm run")
            assert {p: p.stat().st_mtime_ns for p in folder.rglob("*")} == before
    code, _, err = invoke("validate", "--blocks", "3", "--trials", "1", "--out", str(v))
    assert code == 0, err
    assert not (v / LOCK_FILE).exists() and not (run / LOCK_FILE).exists()


def test_train_resume_to_fewer_iterations_than_done_is_refused(trained, tmp_path):
    """`--resume --iterations 1` on a run of 2 rewrote config.json and the summary to 1
    while metrics.csv and the checkpoint held 2; now refused, nothing changed."""
    import shutil

    run = tmp_path / "r"
    shutil.copytree(trained, run)
    code, _, err = invoke("train", "--iterations", "2", *TINY_TRAIN, "--out", str(run), "--resume")
    assert code == 0, err
    before = {p: p.stat().st_mtime_ns for p in run.rglob("*")}
    assert_one_line_error(*_ce(invoke("train", "--iterations", "1", *TINY_TRAIN, "--out",
                                      str(run), "--resume")), "has done 2 already")
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*")} == before


def test_train_resume_rewrites_a_damaged_summary(trained, tmp_path):
    """summary.json is the run's own output: junk there is rewritten on --resume, as a
    damaged config.json is, not a traceback."""
    import shutil

    run = tmp_path / "r"
    shutil.copytree(trained, run)
    (run / "summary.json").write_text("{junk")
    code, _, err = invoke("train", "--iterations", "2", *TINY_TRAIN, "--out", str(run), "--resume")
    assert code == 0, err
    assert json.loads((run / "summary.json").read_text())["iterations"] == 2


def test_a_run_killed_before_its_first_checkpoint_resumes(trained, tmp_path):
    """Killed in its first iteration after the metrics row and before checkpoint.pt (the
    files such a kill leaves: config and row 0, no checkpoint, no summary): --resume starts
    the run again and gets the same numbers (the runs are deterministic)."""
    import shutil

    from clihelp import metric_numbers
    from neurovm.experiments.train import read_metrics

    out = tmp_path / "t"
    shutil.copytree(trained, out)
    (out / "checkpoint.pt").unlink()
    (out / "summary.json").unlink()
    # without --resume it is refused, as validate refuses its killed folder (it started over)
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    assert_one_line_error(*_ce(invoke("train", "--iterations", "1", *TINY_TRAIN, "--out",
                                      str(out))), "already holds a training run")
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before
    code, _, err = invoke("train", "--iterations", "1", *TINY_TRAIN, "--resume", "--out", str(out))
    assert code == 0, err
    assert metric_numbers(read_metrics(out / "metrics.csv")) == \
        metric_numbers(read_metrics(trained / "metrics.csv"))
    assert (out / "checkpoint.pt").exists() and (out / "summary.json").exists()


def test_the_machines_python_calls_name_a_bad_argument():
    """Wrong arguments to NVM / run_rvm raised from deep inside (a NoneType comparison, a
    torch RuntimeError, an AssertionError for CUDA) or were taken silently (max_ticks=-1 or
    2.5); now a TypeError or ValueError that names the argument."""
    from neurovm.asm import assemble
    from neurovm.nvm import NVM, compile_program
    from neurovm.rvm import run_rvm

    program = assemble(".register cnt c0 c1\nmain:\n    put cnt c1\n    halt\n", "p.nasm")
    compiled = compile_program(program)
    nvm = NVM(compiled)
    shape = tuple(nvm.weights["inc"].shape)
    cases = [
        (lambda: nvm.run(batch=0), ValueError, "batch must be at least 1"),
        (lambda: nvm.run(batch=2.0), TypeError, "batch must be an integer"),
        (lambda: nvm.run(max_ticks=-1), ValueError, "max_ticks must be at least 0"),
        (lambda: run_rvm(program, max_ticks=2.5), TypeError, "max_ticks must be an integer"),
        (lambda: nvm.run(outputs="cnt"), TypeError, "outputs must be a sequence of register"),
        (lambda: nvm.run(outputs=("nope",)), ValueError, "'nope' is not a register"),  # fuzz22
        (lambda: nvm.run(check_every=-1), ValueError, "check_every must be at least 0"),  # C1
        (lambda: nvm.run(check_every=0.5), TypeError, "check_every must be an integer"),
        (lambda: nvm.run(starts=5), TypeError, "starts must be a program name"),  # fuzz23 C1
        (lambda: nvm.run(weights=[1]), TypeError, "weights must be a dict"),
        (lambda: NVM(compiled, threads=0), ValueError, "threads must be at least 1"),
        (lambda: nvm.run(weights={"inc": torch.zeros(1)}), ValueError,
         f"weights['inc']: a tensor of shape {shape}"),
        (lambda: NVM(compiled, dtype=torch.int32), TypeError, "dtype must be torch.float16"),
        (lambda: NVM(compiled, device="nosuch"), ValueError, "device 'nosuch': not a torch device"),
        (lambda: NVM(compiled, device="meta"), ValueError, "'meta' cannot run the NVM"),  # fuzz23
    ]
    if not torch.cuda.is_available():
        cases.append((lambda: NVM(compiled, device="cuda"), ValueError, "no CUDA device"))
    for call, kind, text in cases:
        with pytest.raises(kind, match=re.escape(text)):
            call()
    assert nvm.run(1, max_ticks=np.int64(3)).ticks == [min(3, run_rvm(program).ticks)]
    from neurovm.trace import format_table

    tr = run_rvm(program, trace=True).trace  # fuzz24 B1: start -5 printed the last rows
    for kw, kind, text in (({"start": -5}, ValueError, "start must be at least 0, got -5"),
                           ({"ticks": -1}, ValueError, "ticks must be at least 1"),
                           ({"ticks": 2.5}, TypeError, "ticks must be an integer"),
                           ({"registers": "ipt"}, TypeError, "registers must be a list"),
                           ({"registers": ["nope"]}, ValueError, "'nope' is not in the trace")):
        with pytest.raises(kind, match=re.escape(text)):
            format_table(tr, program, **kw)
    table = format_table(tr, program, 1, 2, ["cnt"]).splitlines()
    assert [r.split()[0] for r in table[2:]] == ["1", "2"] and table[0].split()[:2] == ["tick", "cnt"]


def test_diverged_weights_are_refused_at_the_first_motion_not_run_for_ever(trained, tmp_path):
    """Tuned ik weights x 1e5 are finite and pass the checkpoint's checks, but their joint
    commands are tens of thousands of radians (days of motion): the world refuses the first
    one and the command says so in one line (it ran for ever, or crashed at 3e38)."""
    for scale, says in ((1e5, "within +-6.28 rad"), (None, "finite angles")):
        ckpt = torch.load(trained / "checkpoint.pt", weights_only=True)
        if scale is None:
            ckpt["weights"]["ik"].fill_(3e38)
        else:
            ckpt["weights"]["ik"] *= scale
        f = tmp_path / f"ik-{scale}.pt"
        torch.save(ckpt, f)
        start = time.perf_counter()
        line = assert_one_line_error(*_ce(invoke("evaluate", str(f), "--problems", "1",
                                                 "--noisy", "0", "--workers", "1")),
                                     "physics of problem 0: a joint target", says)
        assert time.perf_counter() - start < 120
        assert "job 0" not in line and "NeurovmError" not in line and "\\n" not in line


def test_warnings_raised_as_errors_are_one_line(tmp_path):
    """PYTHONWARNINGS=error turns neurovm's capacity warning into an exception: one line."""
    import subprocess
    import sys

    f = tmp_path / "thin.nasm"
    f.write_text(".register a s0 s1 s2 s3 s4 s5 s6 s7 s8 s9 nil\n.connection up a a default nil\n"
                 ".memory up s0 s1\n.memory up s1 s2\n.codec a random 36\n"
                 "main:\n put a s0\n recall up\n recall up\n halt\n")
    plain = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", str(f)],
                           capture_output=True, text=True, timeout=120, check=False)
    # (seed 0's 36 random neurons: warned, and the run goes on; at 24 the NVM faulted on a
    # warning, and since cap32 X1, s1's recall naming no symbol, that network is refused)
    assert plain.returncode == 0 and "neurovm: warning:" in plain.stderr, plain.stderr
    strict = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", str(f)],
                            capture_output=True, text=True, timeout=120, check=False,
                            env={**os.environ, "PYTHONWARNINGS": "error"})
    assert_one_line_error(strict.returncode, strict.stderr, "thin.nasm")


def test_trace_with_no_register_named_is_refused(problem):
    assert_one_line_error(*_ce(invoke("trace", str(problem), "--registers", "")),
                          "unknown register ''")


def test_a_program_given_as_a_problem_points_to_run(program):
    for cmd in ("trace", "solve"):
        assert_one_line_error(*_ce(invoke(cmd, str(program))), "not JSON", "neurovm run FILE")


def test_a_lock_file_that_is_a_link_is_not_followed(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    target = tmp_path / "elsewhere"
    (out / ".neurovm.lock").symlink_to(target)
    args = ["validate", "--trials", "1", "--blocks", "3", "--workers", "1", "--out", str(out)]
    assert_one_line_error(*_ce(invoke(*args)), ".neurovm.lock is a symbolic link")
    assert not target.exists()


def test_a_fifo_given_as_a_program_or_problem_file_is_read_not_waited_on(tmp_path):
    """A named pipe with no writer as PROGRAM or PROBLEM: it reads as the empty file it is
    (an empty program halts at once; an empty problem file is not JSON, exit 2) instead of
    blocking in open() until some writer comes; a pipe that is being written, as the shell's
    ``<(cat prog.nasm)`` makes, is read whole."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    empty = run_subprocess("run", str(fifo), "--machine", "rvm", timeout=60)
    assert empty.returncode == 0 and "RVM: halt after 1 tick\n" in empty.stderr, empty.stderr
    for cmd in ("solve", "trace", "compare"):
        got = run_subprocess(cmd, str(fifo), timeout=60)
        assert_one_line_error(got.returncode, got.stderr, "pipe: not JSON")
    writer = subprocess.Popen(["sh", "-c", f"cat {ROOT / 'examples' / 'countdown.nasm'} > {fifo}"])
    try:
        got = run_subprocess("run", str(fifo), "--machine", "both", timeout=60)
    finally:
        writer.wait(timeout=60)
    plain = run_subprocess("run", str(ROOT / "examples" / "countdown.nasm"), "--machine", "both")
    assert got.returncode == plain.returncode == 0 and "traces equal" in got.stderr
    assert got.stdout == plain.stdout


def test_a_kill_while_the_interpreter_exits_is_a_kill_not_a_traceback():
    """SIGTERM stops a running command as Ctrl-C does; once the command is done the default
    is back, so a kill that lands in an exit handler ends the process as killed (-15 here,
    143 in a shell), not with a KeyboardInterrupt traceback and exit 0."""
    import signal
    import sys

    before = signal.getsignal(signal.SIGTERM)  # (Ray, started by an earlier test, sets one)
    before_int = signal.getsignal(signal.SIGINT)
    script = ("import atexit, os, signal\n"
              "from neurovm.cli import main\n"
              "atexit.register(lambda: os.kill(os.getpid(), signal.SIGTERM))\n"
              f"main(['asm', {str(ROOT / 'examples' / 'countdown.nasm')!r}])\n")
    got = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, check=False)
    assert got.returncode == -signal.SIGTERM, (got.returncode, got.stderr)
    assert "Traceback" not in got.stderr and "KeyboardInterrupt" not in got.stderr
    code, _, _ = invoke("asm", str(ROOT / "examples" / "countdown.nasm"))
    assert code == 0 and signal.getsignal(signal.SIGTERM) is before  # put back as it was
    assert signal.getsignal(signal.SIGINT) is before_int


def test_ctrl_c_while_loading_or_while_the_pool_shuts_down_is_no_traceback():
    """fuzz20 C1: Ctrl-C while the command line loads (before main) printed the import's
    traceback (-2); fuzz20 A1: one during the pool's shutdown after the results were
    written left the pool half shut down (a traceback, a hang, or exit 0 after "Exception
    ignored"). Both are sent here at exactly those points, from inside the process."""
    import signal
    import sys

    countdown = str(ROOT / "examples" / "countdown.nasm")
    loading = ("import os, signal, sys\n"
               "class Hit:\n"
               "    def find_spec(self, name, path=None, target=None):\n"
               "        if name == 'neurovm.cli.problems':\n"
               "            os.kill(os.getpid(), signal.SIGINT)\n"
               "sys.meta_path.insert(0, Hit())\n"
               "import neurovm.cli\n"
               "print('loaded')\n")
    got = subprocess.run([sys.executable, "-c", loading], capture_output=True, text=True,
                         timeout=120, check=False)
    assert (got.returncode, got.stdout, got.stderr) == (130, "", "aborted\n"), got.stderr[-800:]
    shutting = ("import os, signal, sys\n"
                "import neurovm.parallel as par\n"
                "real = par.shutdown_workers\n"
                "def late():\n"
                "    os.kill(os.getpid(), signal.SIGINT)\n"
                "    real()\n"
                "par.shutdown_workers = late\n"
                "from neurovm.cli import main\n"
                f"sys.argv = ['neurovm', 'asm', {countdown!r}]\n"
                "main()\n")
    got = subprocess.run([sys.executable, "-c", shutting], capture_output=True, text=True,
                         timeout=120, check=False)
    assert got.returncode == 0 and got.stderr == "", got.stderr[-800:]
    assert got.stdout == run_subprocess("asm", countdown).stdout
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # (this process's)


def test_build_sizes_are_shown_in_the_right_unit():
    """machine.format_bytes against hand-made sizes, and the refusal of a 2e11-neuron codec
    says how many TiB it would need (it said 0.0 TiB between 1 TiB and 1 PiB)."""
    from neurovm.machine import format_bytes

    assert format_bytes(512) == "512 B" and format_bytes(1536) == "1.5 KiB"
    assert format_bytes(3 * 2**30) == "3.0 GiB" and format_bytes(1.5 * 2**40) == "1.5 TiB"
    assert format_bytes(2**60) == "1,048,576 TiB"
    prog = ".register num a nil\n.codec num random 200000000000\nmain:\n    halt\n"
    from neurovm.asm import assemble
    from neurovm.nvm import compile_program

    with pytest.raises(NeurovmError, match=r"needs about [1-9][0-9,.]* [PT]iB") as e:
        compile_program(assemble(prog, "big.nasm"))
    assert "0.0 TiB" not in str(e.value)


@pytest.mark.parametrize("value", ["1_0", "\u0660.\u0660\u0661", "nan", "0x1", "1e5e"])
def test_float_flags_take_ascii_decimals_only(tmp_path, value):
    """float() reads 1_0 as 10 and Arabic-Indic digits as ASCII ones; the flags take what the
    README says (ASCII digits), as directives and --world do."""
    out = tmp_path / "o"
    assert_one_line_error(*_ce(invoke("train", "--lr", value, *TINY_TRAIN, "--out", str(out))),
                          "--lr", "is not a number")
    assert_one_line_error(*_ce(invoke("survey", "--noise", value, "--out", str(out))),
                          "--noise", "is not a number")
    assert not out.exists()


def test_ppo_options_need_algo_ppo(tmp_path):
    """--ppo-epochs / --ppo-clip with the default VPG did nothing but were recorded in the
    run's config; now refused in one line, as --address without --backend ray is."""
    out = tmp_path / "o"
    for flag, value in (("--ppo-epochs", "7"), ("--ppo-clip", "0.5")):
        assert_one_line_error(*_ce(invoke("train", flag, value, *TINY_TRAIN, "--out", str(out))),
                              f"{flag} is PPO's: it needs --algo ppo")
    assert not out.exists()


def test_render_names_the_file_that_does_not_fit_the_pybullet_world(tmp_path):
    """valid13 F6: render said `num_bases must be …` (an internal name) and no file; now the
    file and the rule solve --sim pybullet applies (2 bases or more, max_height 3)."""
    cases = (({"bases": 1, "start": [["b0"]], "goal": [["b0"]]}, "needs at least 2 bases"),
             ({"bases": 3, "max_height": 1, "start": [["b0"], ["b1"], []],
               "goal": [["b1"], ["b0"], []]}, "problems need max_height 3, this one has 1"),
             ({"bases": 4, "max_height": 6, "start": [["b0", "b1", "b2", "b3"], [], [], []],
               "goal": [[], ["b3", "b2", "b1", "b0"], [], []]}, "this one has 6"))
    for k, (problem, needle) in enumerate(cases):
        f = write_problem(tmp_path, json.dumps(problem), f"p{k}.json")
        out = tmp_path / f"p{k}.png"
        assert_one_line_error(*_ce(invoke("render", str(f), "--out", str(out))),
                              f"p{k}.json: the PyBullet world", needle)
        assert not out.exists()
        code, _, err = invoke("solve", str(f), "--sim", "none")  # valid without physics
        assert code == 0, err


def test_demo_takes_as_many_blocks_as_bases():
    """valid13 F4: demo's --blocks stopped at 7 although the limits are 2..10 (at most
    --bases); 9 blocks on 10 bases now solve without physics, NVM equal to RVM."""
    code, out, err = invoke("demo", "--blocks", "9", "--bases", "10", "--sim", "none")
    assert code == 0, err
    assert "symbolic distance 0" in out + err
    assert_one_line_error(*_ce(invoke("demo", "--blocks", "9", "--bases", "8", "--sim", "none")),
                          "--blocks 9 does not fit 8 bases")  # (world35 X2: one wording)


@pytest.mark.parametrize("sub", ["figures", "tensorboard"])
def test_an_unwritable_subfolder_is_found_before_the_run(trained, tmp_path, monkeypatch, sub):
    """fuzz15 F1/F2: a read-only figures/ was found only after the run's work (summary.json
    left behind the other files), a read-only tensorboard/ printed a thread's traceback.
    Now one line before anything is written. (As root, chmod does not stop writes: a
    read-only mount does, so os.access says it here.)"""
    import shutil

    out = tmp_path / "t"
    shutil.copytree(trained, out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode, **k: (
        False if Path(p).name == sub and mode & os.W_OK else real(p, mode, **k)))
    code, _, err = invoke("train", "--iterations", "2", *TINY_TRAIN, "--out", str(out),
                          "--resume")
    assert_one_line_error(code, err, f"{sub}: the folder is not writable")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def _disk_full_for(monkeypatch, prefix: str) -> None:
    """Writes of files whose (temporary) name starts with ``prefix`` meet a full disk."""
    import errno

    real = Path.write_bytes

    def full(self, data):
        if self.name.startswith(prefix):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", full)


def test_a_full_disk_under_the_checkpoint_is_one_line(trained, tmp_path, monkeypatch):
    """fuzz15 F3: torch.save on a full disk raised a RuntimeError, not an OSError: a
    traceback and exit status 1. The checkpoint is now serialized in memory and written as
    every other file, so a full disk reads as one."""
    import shutil

    out = tmp_path / "t"
    shutil.copytree(trained, out)
    _disk_full_for(monkeypatch, ".checkpoint.pt.")
    code, _, err = invoke("train", "--iterations", "2", *TINY_TRAIN, "--out", str(out),
                          "--resume")
    assert_one_line_error(code, err, "checkpoint.pt: cannot write: No space left on device")
    ckpt = torch.load(out / "checkpoint.pt", weights_only=True)
    assert ckpt["iteration"] == 1  # the old checkpoint, whole
    assert not [p for p in out.iterdir() if p.name.startswith(".checkpoint")]


@pytest.mark.parametrize("cmd", ["render", "solve"])
def test_a_full_disk_under_a_picture_is_one_line(problem, tmp_path, monkeypatch, cmd):
    """fuzz15 F10: on a full disk, render's PNG and solve's GIF printed the right line, then
    imageio's finalizer traceback as it retried the write at exit. Pictures are encoded in
    memory now and written as every other result file; nothing is left behind."""
    _disk_full_for(monkeypatch, ".pic.")
    args = {"render": ["render", str(problem), "--out", str(tmp_path / "pic.png")],
            "solve": ["solve", str(problem), "--sim", "pybullet", "--record",
                      str(tmp_path / "pic.gif")]}[cmd]
    assert_one_line_error(*_ce(invoke(*args)), "cannot write: No space left on device")
    assert not [p for p in tmp_path.iterdir() if p.name.startswith((".pic", "pic"))]


def test_resume_refuses_a_checkpoint_of_another_run_in_the_folder(trained, tmp_path):
    """fuzz15 F19: a checkpoint of seed 8 copied into a folder of seed 7, resumed with
    --seed 8: accepted, config.json rewritten to seed 8, metrics.csv mixing the two runs.
    The folder's config.json is now the run a resume must continue."""
    import shutil

    other = tmp_path / "other"
    args8 = [*[x if x != "7" else "8" for x in TINY_TRAIN]]
    code, _, err = invoke("train", "--iterations", "1", *args8, "--out", str(other))
    assert code == 0, err
    mix = tmp_path / "mix"
    shutil.copytree(trained, mix)
    shutil.copy(other / "checkpoint.pt", mix / "checkpoint.pt")
    before = {p.name: p.read_bytes() for p in mix.iterdir() if p.is_file()}
    assert_one_line_error(*_ce(invoke("train", "--iterations", "2", *args8, "--out", str(mix),
                                      "--resume")),
                          "config.json: the run in this folder has seed=7, not 8")
    assert {p.name: p.read_bytes() for p in mix.iterdir() if p.is_file()} == before
    (mix / "config.json").write_text("[1]")
    assert_one_line_error(*_ce(invoke("train", "--iterations", "2", *args8, "--out", str(mix),
                                      "--resume")),
                          "config.json: not a training run's configuration")
    (mix / "config.json").unlink()  # check15 K6: then the run's summary.json says the run
    assert_one_line_error(*_ce(invoke("train", "--iterations", "2", *args8, "--out", str(mix),
                                      "--resume")),
                          "summary.json: the run in this folder has seed=7, not 8")


def test_tune_table_names_a_file_as_no_folder_and_escapes_its_labels(tmp_path):
    """fuzz15 F24: a file (or <(echo)) read as "is the run finished?"; F25: a | or a line
    break in a folder's name broke the markdown table's columns."""
    f = tmp_path / "apipe"  # (a regular file is click's to refuse: "is a file")
    os.mkfifo(f)
    assert_one_line_error(*_ce(invoke("tune-table", str(f))), "apipe: not a folder")
    cfg = _tuning_copy(tmp_path / "a|b\nc")
    code, out, err = invoke("tune-table", str(cfg))
    assert code == 0, err
    rows = [ln for ln in out.splitlines() if ln.startswith("| a")]
    assert rows and all(ln.startswith("| a\\|b c (vpg) |") for ln in rows)
    assert {ln.count("|") - ln.count("\\|") for ln in rows[:1]} == {10}


def test_a_closed_standard_output_is_refused_not_silently_dropped():
    """Started with fd 1 closed (`neurovm ... >&-`), Python has no sys.stdout and every print
    vanished: `asm` and `--json` results were lost with exit 0 (fuzz15 F21). Now one line."""
    import subprocess
    import sys

    prog = str(ROOT / "examples" / "countdown.nasm")
    for args in (["asm", prog], ["run", prog, "--machine", "rvm", "--json"]):
        p = subprocess.run([sys.executable, "-m", "neurovm.cli", *args], stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True, timeout=120, check=False,
                           preexec_fn=lambda: os.close(1))
        assert_one_line_error(p.returncode, p.stderr, "standard output is closed")
    open_ = subprocess.run([sys.executable, "-m", "neurovm.cli", "asm", prog],
                           capture_output=True, text=True, timeout=120, check=False)
    assert open_.returncode == 0 and "halt" in open_.stdout  # the same command, fd 1 open


def test_a_stderr_that_cannot_be_written_keeps_the_exit_status(tmp_path):
    """fuzz15 F20: with stderr full or its reader gone (`2>/dev/full`, a closed log pipe)
    every command exited 1, the failed write's, success and bad input alike. The text is lost
    either way; the status still says 0 (halt), 1 (a fault) or 2 (bad input)."""
    import sys

    drift = tmp_path / "drift.nasm"  # (random codes too thin: the NVM faults; tests/test_cli.py)
    drift.write_text(countdown_program(24))
    good = str(ROOT / "examples" / "countdown.nasm")
    cases = ((["run", good, "--machine", "both"], 0), (["run", str(drift), "--machine", "nvm"], 1),
             (["run", str(tmp_path / "none.nasm")], 2), (["nosuch"], 2), (["run", good, "--seed", "x"], 2))
    for env in ({}, {"PYTHONUNBUFFERED": "1"}):
        for args, status in cases:
            read, write = os.pipe()
            os.close(read)  # (a write to stderr now fails with EPIPE)
            try:
                p = subprocess.run([sys.executable, "-m", "neurovm.cli", *args], stdout=subprocess.PIPE,
                                   stderr=write, timeout=120, check=False, env={**os.environ, **env})
            finally:
                os.close(write)
            assert p.returncode == status, (args, env, p.returncode)
    ok = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", good], capture_output=True,
                        text=True, timeout=120, check=False)
    assert ok.returncode == 0 and "halt after" in ok.stderr  # stderr open: the text is there


def test_tune_table_says_which_repeats_it_leaves_out(tmp_path):
    """check15: a folder whose repeat-0 was deleted (or whose repeat-2 never finished) was
    counted as the runs it held without a word: now a one-line warning names them."""
    import shutil
    import warnings

    from neurovm.experiments.tune_table import RunFolderWarning, run_summaries

    cfg = _tuning_copy(tmp_path / "cfg", (0, 1, 2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(run_summaries(cfg)) == 3  # all there: no word
    shutil.rmtree(cfg / "repeat-0")
    (cfg / "repeat-2" / "summary.json").unlink()
    with pytest.warns(RunFolderWarning) as caught:
        assert [s["seed"] for s in run_summaries(cfg)] == [1]
    text = str(caught[0].message)
    assert "repeat 2 not finished" in text and "repeat 0 missing" in text
    assert "counts the 1 finished runs" in text
    p = run_subprocess("tune-table", str(cfg), timeout=120)  # (a fresh warnings registry)
    assert p.returncode == 0 and "| 1 |" in p.stdout, p.stderr
    assert p.stderr.splitlines() == [f"neurovm: warning: {text}"]
    # fuzz24 C6: a file at repeat-3, beside finished repeats, went unsaid
    shutil.rmtree(cfg / "repeat-2")
    (cfg / "repeat-3").write_text("x\n")
    with pytest.warns(RunFolderWarning, match="repeat-3 not a folder: the table counts the 1"):
        assert [s["seed"] for s in run_summaries(cfg)] == [1]


def test_a_real_value_beyond_the_dtype_is_refused_and_json_is_strict(tmp_path, capsys):
    """fuzz16 A1: a .memory vector of 3.5e38 (finite, past float32's 3.4e38) became +inf on
    the NVM, printed as `Infinity` with exit 0. Refused in float32, held in float64; and
    --json never prints NaN or Infinity (they are null)."""
    import math

    from neurovm.cli.common import emit

    f = tmp_path / "big.nasm"
    f.write_text(".register k a nil\n.real v 2\n.connection c k v\n.memory c a [3.5e38, 1]\n"
                 ".memory c nil [0, 0]\nmain:\n    put k a\n    recall c\n    halt\n")
    assert_one_line_error(*_ce(invoke("run", str(f))), ".memory c a", "float32", "float64")
    code, out, err = invoke("run", str(f), "--dtype", "float64", "--json", "--machine", "both")
    assert code == 0, err
    both = json.loads(out)
    assert both["traces_equal"] and both["nvm"]["final"]["v"] == [3.5e38, 1.0]
    emit({"a": math.inf, "b": [1.0, math.nan, {"c": -math.inf}], "d": "x"})
    assert json.loads(capsys.readouterr().out, parse_constant=lambda c: 1 / 0) == {
        "a": None, "b": [1.0, None, {"c": None}], "d": "x"}


def test_large_real_values_are_equal_within_float32s_rounding(tmp_path):
    """fuzz16 B2: 4097.3 is 4097.2998 in float32, and --machine both called it a divergence
    (exit 1): real registers now compare within 1e-4 absolute or relative."""
    from neurovm.trace import Trace, first_divergence

    f = tmp_path / "v.nasm"
    f.write_text(".register k a nil\n.real v 2\n.connection c k v\n.memory c a [4097.3, 1e20]\n"
                 ".memory c nil [0, 0]\nmain:\n    put k a\n    recall c\n    halt\n")
    code, out, err = invoke("run", str(f), "--machine", "both")
    assert code == 0 and "traces equal at every tick" in out + err, err

    def trace(v):
        return Trace(registers=("v",), rows=[((v,), ())], outcome="halt")
    assert first_divergence(trace((4097.3, 1.0)), trace((4097.2998, 1.0))) is None
    assert first_divergence(trace((4097.3, 1.0)), trace((4097.8, 1.0)))["register"] == "v"
    assert first_divergence(trace((0.5, 1.0)), trace((0.5002, 1.0))) is not None  # 1e-4 absolute


def test_a_build_or_batch_past_the_machines_memory_is_one_line(tmp_path):
    """fuzz16 A2: NEUROVM_MAX_BUILD_BYTES raised past this computer's memory gave numpy's
    MemoryError traceback (exit 1), and NVM.run(batch=10**9) torch's allocation error."""
    import subprocess
    import sys

    from neurovm.asm import assemble
    from neurovm.nvm import NVM, compile_program

    f = tmp_path / "big.nasm"
    f.write_text(".stack 999999\nmain:\n    halt\n")
    p = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", str(f)], capture_output=True,
                       text=True, timeout=120, check=False,
                       env={**os.environ, "NEUROVM_MAX_BUILD_BYTES": "1" + "0" * 30})
    assert_one_line_error(p.returncode, p.stderr, "out of memory", "NEUROVM_MAX_BUILD_BYTES")
    nvm = NVM(compile_program(assemble((ROOT / "examples" / "countdown.nasm").read_text())))
    with pytest.raises(NeurovmError, match="a batch of 1000000000 instances needs .* past the "
                       "build limit"):
        nvm.run(batch=10**9)
    assert nvm.run(batch=3).outcome == ["halt"] * 3


def test_a_closed_pipe_a_deleted_folder_and_a_readonly_home_are_handled():
    """fuzz16 B9: `run ... | true` exited 1 (click's own broken-pipe status, which `run` uses
    for a fault); B8: in a deleted working folder oneMKL failed to load torch; B6: with HOME a
    file, matplotlib's two-line warning came before every error."""
    import subprocess
    import sys
    import tempfile

    cmd = [sys.executable, "-m", "neurovm.cli"]
    prog = str(ROOT / "examples" / "linked_list.nasm")
    p = subprocess.Popen([*cmd, "run", prog, "--machine", "both"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    p.stdout.close()  # the reader is gone before the first line
    err = p.stderr.read()
    assert p.wait(timeout=120) == 0 and "Traceback" not in err, err
    gone = Path(tempfile.mkdtemp())
    script = f"cd {gone} && rmdir {gone} && exec {sys.executable} -m neurovm.cli run {prog}"
    p2 = subprocess.run(["sh", "-c", script], capture_output=True, text=True, timeout=120,
                        check=False)
    assert_one_line_error(p2.returncode, p2.stderr, "the current folder no longer exists")
    home = gone.parent / f"{gone.name}.file"
    home.write_text("not a folder")
    env = {k: v for k, v in os.environ.items() if k not in ("MPLCONFIGDIR", "XDG_CONFIG_HOME")}
    p3 = subprocess.run([*cmd, "tune-table", str(gone / "nowhere")], capture_output=True,
                        text=True, timeout=120, env={**env, "HOME": str(home)}, check=False)
    home.unlink()
    assert_one_line_error(p3.returncode, p3.stderr, "no such folder")


@pytest.mark.parametrize("flag,value,needle", [
    ("--lr-per-connection", "ik=1_0e-4", "expected CONNECTION=RATE"),  # fuzz16 C1: as --lr
    ("--lr-per-connection", "ik=\u0660.\u0661", "expected CONNECTION=RATE"),
    ("--lr-per-connection", "ik= 0.1", "expected CONNECTION=RATE"),
    ("--freeze-keys", ",", "name at least one"),  # fuzz16 C2: as --trainable ','
])
def test_training_text_flags_take_what_the_number_flags_take(tmp_path, flag, value, needle):
    out = tmp_path / "t"
    assert_one_line_error(*_ce(invoke("train", "--iterations", "1", *TINY_TRAIN, flag, value,
                                      "--out", str(out))), flag, needle)
    assert not out.exists()


def test_tune_table_checks_every_output_name_before_writing(tmp_path):
    """fuzz16 B7: a configuration folder of 250 characters (legal) made fig14_<name>.png too
    long a name, found after tune_table.md and .json were written: now before anything."""
    cfg = _tuning_copy(tmp_path / ("w" * 250), (0,))
    out = tmp_path / "table"
    assert_one_line_error(*_ce(invoke("tune-table", str(cfg), "--out", str(out))),
                          "the file name is longer than")
    assert not out.exists()
    code, _, err = invoke("tune-table", str(cfg))  # the table alone writes no file: fine
    assert code == 0, err


def test_library_entry_points_check_their_arguments_before_any_file(tmp_path):
    """fuzz16 A4/B1: run_program ran the NVM for machine='RVM', compile_program dropped
    memories of an unknown connection (run_rvm refuses them), run_validation took seed=True
    and blocks=[3, 3] (and left a folder behind for trials=1.5), run_survey took noise=-1,
    evaluate noisy=-1 (NaN statistics), explain_checkpoint top=-3 (the list cut from the end)."""
    from neurovm.asm import assemble_file
    from neurovm.experiments.evaluate import evaluate
    from neurovm.experiments.explain import explain_checkpoint
    from neurovm.experiments.survey import SurveyConfig, run_survey
    from neurovm.experiments.validate import run_validation
    from neurovm.nvm import compile_program
    from neurovm.runner import run_program

    p = assemble_file(ROOT / "examples" / "countdown.nasm")
    ckpt = ROOT / "benchmarks/results/tuning/vpg-fanin/repeat-0/checkpoint.pt"
    calls = [
        (lambda: run_program(p, "RVM"), ValueError, "machine must be 'rvm' or 'nvm'"),
        (lambda: run_program(None), TypeError, "assembled Program"),
        (lambda: compile_program(p, memories={"typo": {}}), NeurovmError, "unknown connection"),
        (lambda: compile_program(p, seed=-1), ValueError, "seed"),
        (lambda: compile_program("main: halt"), TypeError, "assembled Program"),
        (lambda: evaluate(ckpt, noisy=-1), ValueError, "noisy"),
        (lambda: evaluate(ckpt, problems=True), TypeError, "problems"),
        (lambda: evaluate(ckpt, seed=2**64), NeurovmError, "--seed must be at most"),
        (lambda: explain_checkpoint(ckpt, top=-3), ValueError, "top"),
        (lambda: explain_checkpoint(123), TypeError, "file name"),
    ]
    for i, (kw, err, needle) in enumerate([
            ({"seed": True}, TypeError, "seed"), ({"seed": 2**64}, NeurovmError, "--seed"),
            ({"blocks": [3, 3]}, NeurovmError, "distinct"), ({"trials": 1.5}, TypeError, "trials"),
            ({"workers": 1.5}, TypeError, "workers"), ({"world": "hard"}, TypeError, "world")]):
        args = {"blocks": [3], "trials": 1, **kw}
        calls.append((lambda i=i, args=args: run_validation(tmp_path / f"v{i}", **args), err,
                      needle))
    for i, (kw, needle) in enumerate([({"noise": -1.0}, "--noise"), ({"seed": True}, "--seed"),
                                      ({"bases": 20}, "--bases"), ({"noise": math.nan}, "--noise")]):
        calls.append((lambda i=i, kw=kw: run_survey(tmp_path / f"s{i}", SurveyConfig(
            problems=1, blocks=(3,), **kw)), NeurovmError, needle))
    for call, err, needle in calls:
        with pytest.raises(err, match=re.escape(needle)):
            call()
    assert not list(tmp_path.iterdir())  # no folder made for a call refused


def test_a_step_that_moves_the_poses_past_a_turn_stops_before_saving(tmp_path):
    """fuzz16 B3: --lr 1 (in its documented range) moved the ik poses to 13-26 rad; the
    checkpoint saved then failed in every later iteration and resume ("diverged weights, or
    a damaged pose table?"). The run now stops at the update, naming --lr, with no checkpoint."""
    out = tmp_path / "t"
    assert_one_line_error(*_ce(invoke("train", "--iterations", "1", *TINY_TRAIN, "--lr", "1",
                                      "--out", str(out))), "iteration 0", "past a turn", "--lr 1")
    assert not (out / "checkpoint.pt").exists()


def test_files_of_two_runs_mixed_in_one_folder_are_refused(tmp_path):
    """fuzz16 A3: another run's metrics.csv in a folder was resumed (two runs' rows in one
    curve), and another run's summary.json + config.json beside this run's metrics.csv made
    tune-table report seed 1 with seed 0's Figure 14. The checkpoint keeps its rows'
    rewards, the summary its last row: both are checked."""
    import shutil

    runs = {}
    for seed in (0, 1):
        runs[seed] = tmp_path / f"s{seed}"
        tiny = [a if a != "7" else str(seed) for a in TINY_TRAIN]  # --seed 7 -> 0, 1
        code, _, err = invoke("train", "--iterations", "1", *tiny, "--out", str(runs[seed]))
        assert code == 0, err
    mixed = tmp_path / "mixed"
    shutil.copytree(runs[0], mixed)
    shutil.copy(runs[1] / "metrics.csv", mixed / "metrics.csv")
    tiny0 = [a if a != "7" else "0" for a in TINY_TRAIN]
    assert_one_line_error(*_ce(invoke("train", "--iterations", "2", *tiny0, "--out", str(mixed),
                                      "--resume")), "metrics.csv: its rows are not the checkpoint's")
    shutil.copy(runs[0] / "metrics.csv", mixed / "metrics.csv")
    for name in ("summary.json", "config.json"):
        shutil.copy(runs[1] / name, mixed / name)
    assert_one_line_error(*_ce(invoke("tune-table", str(mixed))),
                          "metrics.csv and summary.json are of different runs")
    code, _, err = invoke("tune-table", str(runs[0]))  # each run's own files: fine
    assert code == 0, err


def test_an_output_name_ending_in_a_slash_is_a_folder(tmp_path):
    """fuzz16 C3: `render --out x.png/` wrote the file x.png and said `wrote x.png/`."""
    for cmd, name in ((["render", str(ROOT / "docs" / "example.json"), "--out"], "x.png"),
                      (["solve", str(ROOT / "docs" / "example.json"), "--sim", "pybullet",
                        "--record"], "x.gif")):
        assert_one_line_error(*_ce(invoke(*cmd, str(tmp_path / name) + "/")),
                              "is a folder; name a file")
    assert not list(tmp_path.iterdir())


def test_machines_refuse_what_is_not_their_program():
    """fuzz16 B1: run_rvm(None), NVM(program) (a Program, not its compiled network),
    run_program(p, dtype='banana'), first_divergence(None, t) and solve(None) failed deep
    inside with AttributeError."""
    from neurovm.asm import assemble_file
    from neurovm.episode import machine_commands, solve
    from neurovm.nvm import NVM
    from neurovm.runner import run_program
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    p = assemble_file(ROOT / "examples" / "countdown.nasm")
    for call, needle in ((lambda: run_rvm(None), "assembled Program"),
                         (lambda: run_rvm(p, memories=5), "memories must be a dict"),
                         (lambda: NVM(p), "compile_program(program)"),
                         (lambda: run_program(p, dtype="banana"), "dtype"),
                         (lambda: first_divergence(None, None), "two Traces"),
                         (lambda: solve(None), "Problem objects"),
                         (lambda: machine_commands([{"bases": 7}], "rvm"), "Problem objects")):
        with pytest.raises((TypeError, ValueError), match=re.escape(needle)):
            call()


def test_assembler_inputs_and_tables_refuse_what_is_not_theirs(tmp_path):
    """fuzz17 B2: assemble(b"...") or assemble(None) failed inside `re`, machine="x" with an
    AttributeError, filename=None printed errors as "None:1:7"; run_rvm(inputs=5) was "'int'
    object is not iterable" and inputs="a b" fed one character a tick; tune_table("DIR")
    read the string as folders "/", "t", ... ("the same folder, given twice");
    markdown_table({}) a KeyError."""
    from neurovm.asm import assemble
    from neurovm.experiments.tune_table import markdown_table, tune_table
    from neurovm.rvm import run_rvm

    p = assemble("main: halt")
    for call, needle in ((lambda: assemble(b"main: halt"), "text must be the program as a str, got bytes"),
                         (lambda: assemble(None), "text must be the program as a str, got NoneType"),
                         (lambda: assemble("main: halt", machine="x"), "machine must be a MachineSpec"),
                         (lambda: assemble("main: halt", filename=None), "filename must be a str"),
                         (lambda: run_rvm(p, inputs=5), "inputs must be the symbols in order"),
                         (lambda: run_rvm(p, inputs="a b"), "split it"),
                         (lambda: tune_table(str(tmp_path)), "folders must be a list of folders"),
                         (lambda: tune_table(tmp_path), "folders must be a list of folders"),
                         (lambda: markdown_table({}), "what tune_table returns"),
                         (lambda: markdown_table(None), "what tune_table returns")):
        with pytest.raises(TypeError, match=re.escape(needle)):
            call()
    assert assemble("main: halt", filename=tmp_path / "a.nasm").source_file == str(tmp_path / "a.nasm")
    # fuzz18 B1: run_program iterated inputs itself first; a dict ran on its keys; an
    # NVMRun took trace('0') into a list index and -1 as Python's last; seed 2**64 compiled
    from neurovm.nvm import NVM, compile_program
    from neurovm.runner import run_program

    for call, err, needle in ((lambda: run_program(p, "nvm", inputs=5), TypeError, "inputs must be"),
                              (lambda: run_program(p, "nvm", inputs={"a": 1}), TypeError, "not a dict"),
                              (lambda: run_rvm(p, inputs={"a": 1}), TypeError, "not a dict"),
                              (lambda: compile_program(p, seed=2**64), ValueError,
                               "seed must be an integer from 0 to 2**63 - 1, got 18446744073709551616")):
        with pytest.raises(err, match=re.escape(needle)):
            call()
    run = NVM(compile_program(p)).run(1, record=True)
    for b, err in (("0", TypeError), (True, TypeError), (-1, IndexError), (1, IndexError)):
        for get in (run.trace, run.result):
            with pytest.raises(err, match="instance"):
                get(b)
    assert run.result(0).outcome == run.trace(0).outcome == "halt"
    assert run_rvm(p, inputs=("a" for _ in ())).outcome == "halt"  # any iterable of symbols


def test_json_nested_too_deeply_in_a_result_file_is_one_line(tmp_path):
    """fuzz17 A1: arrays nested 200,000 deep in a summary.json, config.json, trials.jsonl,
    survey_config.json or problems.jsonl raised RecursionError (a 40-line traceback, exit 1);
    in the pose cache the table is solved again, as for any other bad cache file."""
    from neurovm.experiments import survey, tune_table, validate_records
    from neurovm.experiments.train import TrainConfig
    from neurovm.experiments.train_config import check_config_file
    from neurovm.sim import ik

    deep = "[" * 200_000 + "]" * 200_000
    for name in ("summary.json", "config.json", "trials.jsonl", "survey_config.json",
                 "problems.jsonl"):
        (tmp_path / name).write_text(deep + "\n")
    cfg = survey.SurveyConfig(problems=1, blocks=(3,))
    cases = (
        (lambda: tune_table._read(tmp_path / "summary.json"), "summary.json: not a readable summary (nested too deeply)"),
        (lambda: check_config_file(tmp_path / "config.json", TrainConfig(blocks=(2,))),
         "config.json: not a training run's configuration"),
        (lambda: validate_records.read_trials(tmp_path / "trials.jsonl"), "trials.jsonl:1: not a trial record"),
        (lambda: survey._check_resume(tmp_path, cfg), "survey_config.json: not a survey configuration"),
        (lambda: survey.read_records(tmp_path / "problems.jsonl", cfg), "problems.jsonl:1: not a survey record"),
    )
    for call, needle in cases:
        with pytest.raises(NeurovmError, match=re.escape(needle)):
            call()
    assert tune_table._config_file_error(tmp_path, {"config": {}}) == (
        "its run's config.json is not readable JSON")
    assert ik._read_cache(tmp_path / "summary.json", 7, "exact") is None  # solved again


def test_a_survey_config_lacking_a_setting_or_holding_a_checkpoint_is_other_settings(tmp_path):
    """fuzz24 A1: a survey_config.json without "gallery" (or {}) was a KeyError traceback on
    every rerun; A2: one holding a checkpoint_sha256, rerun without --checkpoint, too."""
    from neurovm.experiments import survey

    cfg = survey.SurveyConfig(problems=1, blocks=(3,))
    path = tmp_path / "survey_config.json"
    full = cfg.to_json()
    for old, needle in (({k: v for k, v in full.items() if k != "gallery"}, "(gallery)"),
                        ({}, "other settings ("),
                        ({**full, "checkpoint_sha256": "abc"}, "(checkpoint_sha256)")):
        path.write_text(json.dumps(old))
        with pytest.raises(NeurovmError, match=re.escape(needle)):
            survey._check_resume(tmp_path, cfg)
        assert json.loads(path.read_text()) == old  # (left as it was)
    path.write_text(json.dumps({**full, "gallery": full["gallery"] + 1}))
    survey._check_resume(tmp_path, cfg)  # (the pictures' count: taken, and rewritten)
    assert json.loads(path.read_text()) == full


def test_a_matplotlib_backend_that_does_not_exist_does_not_stop_the_figures(tmp_path):
    """fuzz17 A2: MPLBACKEND=nonsense (a typo, a notebook's inline backend left behind) made
    every command that draws fail at matplotlib's import with a 30-line ValueError, exit 1.
    Figures are drawn on Agg's canvas, never through pyplot: the CLI takes Agg."""
    import sys

    cfg = _tuning_copy(tmp_path / "vpg")
    p = subprocess.run([sys.executable, "-m", "neurovm.cli", "tune-table", str(cfg), "--out",
                        str(tmp_path / "table")], capture_output=True, text=True, timeout=120,
                       check=False, env={**os.environ, "MPLBACKEND": "nonsense"})
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    assert (tmp_path / "table" / f"fig14_{cfg.name}.png").stat().st_size > 1000


def test_a_progress_bar_setting_tqdm_cannot_use_is_refused_before_any_work(tmp_path):
    """fuzz17 A3: tqdm reads TQDM_* variables as its defaults and keeps one it cannot convert
    as text, so TQDM_MININTERVAL=banana failed at the bar's first update, after the first
    trial was recorded: a traceback, exit 1, a stale summary. Now one line, nothing made."""
    import sys

    validate = ["validate", "--blocks", "3", "--trials", "1", "--workers", "1"]
    survey = ["survey", "--problems", "1", "--blocks", "3", "--gallery", "0", "--workers", "1"]
    # fuzz18 A1: other settings raise other errors (ASCII a ZeroDivisionError, a format a
    # KeyError), and one that fails tqdm's __init__ complained from __del__ after the line
    for args, name, value in ((validate, "TQDM_MININTERVAL", "banana"),
                              (survey, "TQDM_MININTERVAL", "banana"),
                              (validate, "TQDM_ASCII", "x"), (validate, "TQDM_BAR_FORMAT", "{zz}"),
                              (validate, "TQDM_POSITION", "x")):
        out = tmp_path / args[0]
        p = subprocess.run([sys.executable, "-m", "neurovm.cli", *args, "--out", str(out)],
                           capture_output=True, text=True, timeout=120, check=False,
                           env={**os.environ, name: value})
        assert_one_line_error(p.returncode, p.stderr, f"{name}={value!r}", "fix or unset")
        assert not out.exists()
    ok = subprocess.run([sys.executable, "-m", "neurovm.cli", "validate", "--blocks", "3", "--trials",
                         "1", "--workers", "1", "--out", str(tmp_path / "ok")], capture_output=True,
                        text=True, timeout=300, check=False,
                        env={**os.environ, "TQDM_MININTERVAL": "0.5", "TQDM_NCOLS": "abc"})
    assert ok.returncode == 0 and (tmp_path / "ok" / "summary.json").exists(), ok.stderr


def test_a_damaged_heldout_check_of_a_finished_run_is_run_again_not_trusted(tmp_path):
    """fuzz17 A5: `train --resume` of a finished run reused its summary's held-out check when
    four settings matched: a cut-down one was a KeyError traceback, one with no figures and
    a 1e308 s duration was written back (exit 0) and tune-table printed it. A check is
    reused only when whole and this run's; else it is run again, to the same numbers."""
    import shutil

    args = ["train", "--iterations", "1", *TINY_TRAIN[:-2], "--heldout-problems", "2",
            "--heldout-noisy", "1"]
    run = tmp_path / "run"
    code, _, err = invoke(*args, "--out", str(run))
    assert code == 0, err
    good = json.loads((run / "summary.json").read_text())["heldout"]
    keep = {k: good[k] for k in ("iteration", "problems", "noisy_episodes", "blocks")}
    for n, edit in enumerate(({}, {"seconds": 1.0}, {"seconds": "x"},
                              {"seconds": 1e308, "paired": {}, "episodes": good["episodes"]},
                              {**good, "seed": 1}, {**good, "bases": 7},
                              {**good, "paired": {**good["paired"], "reward": {}}})):
        copy = tmp_path / f"c{n}"
        shutil.copytree(run, copy)
        s = json.loads((copy / "summary.json").read_text())
        s["heldout"] = {**keep, **edit}
        (copy / "summary.json").write_text(json.dumps(s))
        code, _, err = invoke(*args, "--out", str(copy), "--resume")
        assert code == 0, (n, err)
        again = json.loads((copy / "summary.json").read_text())["heldout"]
        assert again["paired"] == good["paired"] and again["episodes"] == good["episodes"], n
        assert 0 <= again["seconds"] < 600 and (again["seed"], again["bases"]) == (good["seed"], good["bases"])
    code, _, err = invoke(*args, "--out", str(run), "--resume")  # whole: reused, bit for bit
    assert code == 0 and json.loads((run / "summary.json").read_text())["heldout"] == good


def test_a_matplotlibrc_with_an_unknown_key_in_the_working_folder_is_not_echoed(tmp_path):
    """fuzz17 B5: matplotlib reads ./matplotlibrc first, and an unknown key there put five
    lines of its own before every message (and on success). The figures come out as before."""
    import sys

    (tmp_path / "matplotlibrc").write_text("foo: bar\n")
    p = subprocess.run([sys.executable, "-m", "neurovm.cli", "render",
                        str(ROOT / "docs" / "example.json"), "--out", "r.png"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120, check=False)
    assert p.returncode == 0 and p.stderr.strip().splitlines() == ["wrote r.png"], p.stderr
    assert (tmp_path / "r.png").stat().st_size > 1000


def test_an_experiment_refuses_a_folder_whose_subfolders_hold_runs(tmp_path, trained):
    """fuzz21 B2: `validate --out par` over par/v0 (a validate run) and par/t0 (a train run)
    was taken, and both then refused their own --resume ("lies in a `neurovm validate`
    folder"). A --repeats folder's repeat-<r> runs are its own."""
    import shutil

    par = tmp_path / "par"
    par.mkdir()
    shutil.copytree(trained, par / "t0")
    for args in (("validate", "--blocks", "3", "--trials", "1", "--workers", "1"),
                 ("survey", "--problems", "1", "--blocks", "3", "--gallery", "0"),
                 ("train", "--iterations", "1", *TINY_TRAIN),
                 ("train", "--iterations", "1", *TINY_TRAIN, "--repeats", "2")):
        command = "train --repeats" if "--repeats" in args else args[0]
        assert_one_line_error(*_ce(invoke(*args, "--out", str(par))), "holds t0, a `neurovm "
                              f"train` folder: give `{command}` a folder of its own")
    assert sorted(p.name for p in par.iterdir()) == ["t0"]
    code, _, err = invoke("train", "--iterations", "1", *TINY_TRAIN, "--resume",
                          "--out", str(par / "t0"))
    assert code == 0, err


def test_a_repeats_folder_holds_one_configuration(tmp_path, trained):
    """fuzz21 A3: `train --out RPT/repeat-1` with other settings than RPT's repeat-0 was
    taken, and tune-table counted both as repeats of one configuration (repeat-0's config
    in its JSON). B3: a repeat-<r> that is a link to another run's folder was trained in
    place by `train --repeats --resume`."""
    import json
    import shutil

    base = ["--problems", "1", "--episodes", "3", "--blocks", "3", "--workers", "1",
            "--heldout-problems", "0"]  # TINY_TRAIN but its --seed and --bases
    rpt = tmp_path / "rpt"
    code, _, err = invoke("train", "--iterations", "1", *base, "--seed", "0", "--bases", "3",
                          "--out", str(rpt / "repeat-0"))  # (as `--repeats` writes it)
    assert code == 0, err
    for other, says in ((["--seed", "1", "--bases", "4"], "have bases=3, not 4"),
                        (["--seed", "1", "--bases", "3", "--lr", "0.1"], "have lr=0.0005, not 0.1"),
                        (["--seed", "5", "--bases", "3"], "have seed=1, not 5 (repeat r runs"),
                        (["--seed", "1", "--bases", "3", "--iterations", "2"],  # (fuzz22 B2)
                         "have iterations=1, not 2")):
        iterations = [] if "--iterations" in other else ["--iterations", "1"]
        assert_one_line_error(*_ce(invoke("train", *iterations, *base, *other, "--out",
                                          str(rpt / "repeat-1"))), says)
        assert not (rpt / "repeat-1").exists()
    code, _, err = invoke("train", "--iterations", "1", *base, "--seed", "1", "--bases", "3",
                          "--out", str(rpt / "repeat-1"))
    assert code == 0, err
    code, out, err = invoke("tune-table", str(rpt))
    assert code == 0 and "| rpt (vpg) | 2 |" in out, out + err
    for name in ("config.json", "summary.json"):  # repeat-1 as another configuration's run
        f = rpt / "repeat-1" / name
        doc = json.loads(f.read_text())
        (doc if name == "config.json" else doc["config"])["lr"] = 0.1
        f.write_text(json.dumps(doc))
    assert_one_line_error(*_ce(invoke("tune-table", str(rpt))), "repeat-0 ran lr=0.0005 and "
                          "repeat-1 lr=0.1: the runs of one folder are one configuration's")
    # fuzz22 B2: a repeat of another seed, found before repeat 0 is trained in full
    late = tmp_path / "late"
    code, _, err = invoke("train", "--iterations", "1", *base, "--seed", "5", "--bases", "3",
                          "--out", str(late / "repeat-1"))
    assert code == 0, err
    assert_one_line_error(*_ce(invoke("train", "--iterations", "1", *base, "--seed", "0",
                                      "--bases", "3", "--repeats", "2", "--resume", "--out",
                                      str(late))), "has seed=5, not 1")
    assert not (late / "repeat-0").exists()
    linked = tmp_path / "linked"
    linked.mkdir()
    (linked / "repeat-0").symlink_to(trained)
    before = {p: p.stat().st_mtime_ns for p in trained.rglob("*")}
    assert_one_line_error(*_ce(invoke("train", "--iterations", "2", *TINY_TRAIN, "--repeats",
                                      "2", "--resume", "--out", str(linked))),
                          "repeat-0 is a symbolic link")
    assert {p: p.stat().st_mtime_ns for p in trained.rglob("*")} == before
    shutil.rmtree(linked)


def test_a_result_folder_whose_name_is_not_utf8(tmp_path, trained):
    """fuzz21 A2: `train --out $'tx\\xff'` died in tensorboard's writer with a traceback and left
    a folder its rerun refused; `tune-table` of a run so named died writing tune_table.md after
    the figures and the JSON. --out takes UTF-8 names only; a table names the run as it is."""
    import os
    import shutil

    odd = tmp_path / os.fsdecode(b"tx\xff")
    for args in (("train", "--iterations", "1", *TINY_TRAIN), ("validate", "--blocks", "3",
                 "--trials", "1"), ("tune-table", str(trained))):
        assert_one_line_error(*_ce(invoke(*args, "--out", str(odd))),
                              "the name is not UTF-8 (byte 0xff): rename it")
        assert not odd.exists()
    run = tmp_path / os.fsdecode(b"t\xff")
    shutil.copytree(trained, run)
    code, out, err = invoke("tune-table", str(run), "--out", str(tmp_path / "table"))
    assert code == 0 and "Traceback" not in err, err
    table = (tmp_path / "table" / "tune_table.md").read_bytes()
    assert b"| t\\xff (vpg) |" in table and table.decode("utf-8", "replace").strip() == out.strip()
    # fuzz23 C7: the same folder in a message was 't\udcff'; now as the table writes it
    shutil.copytree(trained, tmp_path / "t_")
    line = assert_one_line_error(*_ce(invoke("tune-table", str(run), str(tmp_path / "t_"),
                                             "--out", str(tmp_path / "t2"))), "both drawn in")
    assert "t\\xff" in line and "udcff" not in line


def test_fuzz17_small_things(tmp_path, trained):
    """fuzz17 C1: render's --help named a campaign; C2: a --blocks past 200 characters was
    "expected a count"; C3: train's last line printed an --out with a line break raw; C4:
    tune-table wrote its files into a run's folder; C5: `.program main main v=[1,2]` was
    refused as "got 'v='"; C6: a trials.jsonl line with a key twice was read last-wins."""
    code, out, _ = invoke("render", "--help")
    assert code == 0 and "valid16" not in out and "fuzz" not in out
    assert_one_line_error(*_ce(invoke("validate", "--blocks", ",".join(["3"] * 101), "--trials", "1",
                                      "--out", str(tmp_path / "v"))), "--blocks: too long (at most 200")
    odd = tmp_path / "t\nx y"
    code, _, err = invoke("train", "--iterations", "1", *TINY_TRAIN, "--out", str(odd))
    assert code == 0 and f"1 iteration in {str(odd)!r}" in err.splitlines()[-1], err
    for where, says in ((trained, "holds metrics.csv, a `neurovm train` folder"),
                        (trained / "figures", "lies in a `neurovm train` folder"),
                        (trained / "figures" / "sub", "lies in a `neurovm train` folder")):
        assert_one_line_error(*_ce(invoke("tune-table", str(trained), "--out", str(where))),
                              says, "give `tune-table` a folder of its own")
    # fuzz20 B1: a table's folder is one too (a validate run there made the table's own
    # command refuse it), and the table may be written again where it is
    table = tmp_path / "table"
    for _ in range(2):
        code, _, err = invoke("tune-table", str(trained), "--out", str(table))
        assert code == 0 and (table / "tune_table.md").is_file(), err
    before = {p: p.stat().st_mtime_ns for p in table.rglob("*")}
    for args in (("validate", "--blocks", "3", "--trials", "1", "--out", str(table)),
                 ("survey", "--problems", "1", "--blocks", "3", "--out", str(table / "s")),
                 ("train", "--iterations", "1", *TINY_TRAIN, "--out", str(table))):
        assert_one_line_error(*_ce(invoke(*args)), "a `neurovm tune-table` folder",
                              f"give `{args[0]}` a folder of its own")
    assert {p: p.stat().st_mtime_ns for p in table.rglob("*")} == before
    prog = tmp_path / "preset.nasm"
    prog.write_text(".real v 2\n.program main main v=[1,2]\nmain: halt\n")
    assert_one_line_error(*_ce(invoke("asm", str(prog))), "got 'v=[1,2]': a .program presets symbols")
    from neurovm.atomic import loads_record

    with pytest.raises(ValueError, match="a key given twice"):
        loads_record('{"nvm_ticks": 482, "nvm_ticks": 483}')
    assert loads_record('{"a": {"b": 1}, "c": [{"d": 2}]}') == {"a": {"b": 1}, "c": [{"d": 2}]}


def test_a_torch_or_numpy_setting_they_cannot_start_with_is_one_line(tmp_path):
    """fuzz18 A2: TORCH_LOGS=banana, PYTORCH_JIT=banana or NUMPY_MADVISE_HUGEPAGE=banana made
    every command that imports them (even `run --machine rvm`) fail at the import with a
    45-line traceback, exit 1. Now one line naming the variable, exit 2."""
    import sys

    prog = str(ROOT / "examples" / "countdown.nasm")
    for name, value in (("TORCH_LOGS", "banana"), ("PYTORCH_JIT", "banana"),
                        ("NUMPY_MADVISE_HUGEPAGE", "banana")):
        p = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", prog, "--machine", "rvm"],
                           capture_output=True, text=True, timeout=120, check=False,
                           env={**os.environ, name: value})
        assert_one_line_error(p.returncode, p.stderr, f"{name}={value!r}", "fix or unset them")
    ok = subprocess.run([sys.executable, "-m", "neurovm.cli", "run", prog, "--machine", "nvm"],
                        capture_output=True, text=True, timeout=120, check=False,
                        env={**os.environ, "TORCH_CPP_LOG_LEVEL": "ERROR"})
    assert ok.returncode == 0 and "NVM: halt after" in ok.stderr, ok.stderr


def test_a_matplotlibrc_that_is_a_fifo_or_a_device_is_refused_not_read_for_ever(tmp_path):
    """fuzz18 A3: matplotlib reads ./matplotlibrc (and $MATPLOTLIBRC) at import: a FIFO there
    blocked every command that draws, even a flag error, and MATPLOTLIBRC=/dev/zero was read
    for ever. One line now; a folder of that name is no rc file and changes nothing."""
    import sys

    os.mkfifo(tmp_path / "matplotlibrc")
    cmd = [sys.executable, "-m", "neurovm.cli", "render", str(ROOT / "docs" / "example.json"),
           "--out", str(tmp_path / "r.png")]
    p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=60, check=False)
    assert_one_line_error(p.returncode, p.stderr, "'matplotlibrc', which matplotlib would read")
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False,
                       env={**os.environ, "MATPLOTLIBRC": "/dev/zero"})
    assert_one_line_error(p.returncode, p.stderr, "'/dev/zero', which matplotlib would read")
    os.unlink(tmp_path / "matplotlibrc")
    (tmp_path / "matplotlibrc").mkdir()
    p = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=60, check=False)
    assert p.returncode == 0 and (tmp_path / "r.png").exists(), p.stderr


def test_an_output_that_is_the_problem_file_itself_is_refused(tmp_path):
    """fuzz18 B2: `render p.png --out p.png` and `solve p.gif --record p.gif` (or a link to
    it) replaced the user's only copy of the problem with the picture, exit 0."""
    import shutil

    src = ROOT / "docs" / "example.json"
    png, gif = tmp_path / "p.png", tmp_path / "p.gif"
    shutil.copyfile(src, png)
    shutil.copyfile(src, gif)
    os.link(gif, tmp_path / "also.gif")
    for args, needle in ((["render", str(png), "--out", str(png)], "--out"),
                         (["solve", str(gif), "--sim", "pybullet", "--machine", "rvm", "--record",
                           str(tmp_path / "also.gif")], "--record")):
        assert_one_line_error(*_ce(invoke(*args)), needle, "is the problem file itself")
    assert png.read_bytes() == gif.read_bytes() == src.read_bytes()


def test_repeats_without_resume_on_a_folder_holding_runs_is_one_line(tmp_path, trained):
    """fuzz18 C1: `train --repeats 2` without --resume on a folder whose repeat-0 was stopped
    printed `repeat 1/2 (seed 0)` and then refused it under repeat-0's name. Now one line
    naming the folder given, before any run."""
    import shutil

    out = tmp_path / "rk"
    out.mkdir()
    shutil.copytree(trained, out / "repeat-0")
    code, _, err = invoke("train", "--iterations", "1", *TINY_TRAIN, "--repeats", "2", "--out", str(out))
    assert_one_line_error(code, err, f"{out} already holds runs of --repeats (repeat-0): pass --resume")
    assert not (out / "repeat-1").exists()


def test_repeats_refuse_a_file_where_a_repeat_would_run_before_any_run(tmp_path):
    """fuzz20 B3: `train --repeats 2` where repeat-1 was a file trained repeat-0 in full, and
    only then said "exists and is not a folder". Now before any run."""
    out = tmp_path / "rp"
    out.mkdir()
    (out / "repeat-1").write_text("x")
    code, _, err = invoke("train", "--iterations", "1", *TINY_TRAIN, "--repeats", "2", "--out", str(out))
    assert_one_line_error(code, err, "rp/repeat-1 exists and is not a folder: repeat 1 would run there")
    assert sorted(p.name for p in out.iterdir()) == ["repeat-1"]


def test_fuzz24_library_arguments_are_named(tmp_path, monkeypatch):
    """fuzz24 C1-C5: library callers' wrong arguments failed deep inside (raw TypeErrors and
    AttributeErrors, int()'s and matplotlib's and PIL's messages) or were taken: trainable
    "ik" was split into letters, a build
    limit of -1 or 1.5 B, strict_capacity "no", settle(-1), a lone b5 in a world of one.
    (Repeated block counts stay a library caller's choice: an older version recorded them.)"""
    from neurovm.asm import assemble
    from neurovm.experiments.evaluate import evaluate
    from neurovm.experiments.train_config import TrainConfig
    from neurovm.experiments.tune_table import tune_table
    from neurovm.nvm import compile_program
    from neurovm.sim.render import MotionRecorder, render_still, towers_strip
    from neurovm.sim.world import World

    program = assemble(".register r a b\nmain:\n    put r b\n    halt\n", "p.nasm")
    cases = [
        (lambda: TrainConfig(blocks=5), NeurovmError, "--blocks must be a list, got 5"),
        (lambda: TrainConfig(trainable=None), NeurovmError, "--trainable must be a list"),
        (lambda: TrainConfig(trainable="ik"), NeurovmError, "--trainable must be a list, got 'ik'"),
        (lambda: TrainConfig(lr_per_connection=5), NeurovmError, "--lr_per_connection must be text"),
        (lambda: TrainConfig(freeze_keys=5), NeurovmError, "--freeze_keys must be text"),
        (lambda: TrainConfig(address="x"), NeurovmError, "--address names a Ray cluster: it needs"),
        (lambda: tune_table([None]), TypeError, "folders must be paths, got None"),
        (lambda: tune_table([str(tmp_path)], figures=[]), TypeError, "figures must be a dict"),
        (lambda: evaluate(tmp_path / "c.pt", 1, world=5), TypeError, "world must be a preset"),
        (lambda: evaluate(tmp_path / "c.pt", 1, [2, 2]), ValueError, "distinct block counts"),
        (lambda: compile_program(program, max_build_bytes="x"), TypeError,
         "max_build_bytes must be an integer"),
        (lambda: compile_program(program, max_build_bytes=-1), ValueError,
         "max_build_bytes must be at least 1"),
        (lambda: compile_program(program, max_build_bytes=1.5), TypeError, "must be an integer"),
        (lambda: compile_program(program, strict_capacity="no"), TypeError,
         "strict_capacity must be True or False"),
        (lambda: towers_strip([["b0"], []], None, -5), ValueError, "width must be at least 1"),
        (lambda: World(2, solver_iterations=-1), ValueError, "solver_iterations must be at least 1"),
        (lambda: World(2, solver_residual=float("nan")), ValueError, "solver_residual must be"),
        (lambda: World(2, fast="no"), TypeError, "fast must be True or False"),
    ]
    for call, kind, text in cases:
        with pytest.raises(kind, match=re.escape(text)):
            call()
    monkeypatch.setenv("NEUROVM_MAX_BUILD_BYTES", "1.5")
    with pytest.raises(NeurovmError, match="NEUROVM_MAX_BUILD_BYTES='1.5' is not a number of bytes"):
        compile_program(program)
    monkeypatch.delenv("NEUROVM_MAX_BUILD_BYTES")
    with World(2) as world:
        for call, kind, text in (
                (lambda: world.settle(-1), ValueError, "steps must be at least 0"),
                (lambda: world.reset([["b5"], []]), NeurovmError, "must be b0 to b0"),
                (lambda: world.reset([["b0"], []], seed=-1), ValueError, "a world seed must"),
                (lambda: render_still(world, "8", "8"), TypeError, "width must be an integer"),
                (lambda: render_still(world, 100000, 1), ValueError, "at most 2048 pixels"),
                (lambda: MotionRecorder(world, every="x"), TypeError, "every must be an integer")):
            with pytest.raises(kind, match=re.escape(text)):
                call()
        steps = world.physics_steps
        world.settle(3)
        assert world.physics_steps == steps + 3
        recorder = MotionRecorder(world, width=32, height=24)
        recorder.capture()
        for bad in (float("nan"), -5, 0, "x"):
            with pytest.raises(ValueError, match="duration_ms must be a number of milliseconds"):
                recorder.save(tmp_path / "x.gif", duration_ms=bad)
        assert not (tmp_path / "x.gif").exists()
        assert recorder.save(tmp_path / "x.gif", duration_ms=40).stat().st_size > 0


def test_fuzz25_edges_of_the_new_checks(tmp_path):
    """fuzz25: an exponent past Decimal's range crashed the typed-number check (A1); numpy
    seed arrays and numpy scalars were refused where lists and Python numbers are taken (B1,
    C1); `--lr-per-connection ik=1e-3` did not resume a run of `ik=0.001` (B2); a GIF frame of
    1e7 ms was PIL's OverflowError and 0.4 ms was written (C2); the env refused a 2-block
    problem declared 3 high (C3) and left its seeds to gymnasium (C4); a name with a quote and
    an undecodable byte was shown two ways (C5)."""
    import os

    from neurovm.asm import assemble
    from neurovm.episode.rollout import _seeds
    from neurovm.errors import show_path
    from neurovm.experiments.evaluate import evaluate
    from neurovm.experiments.train_config import TrainConfig
    from neurovm.limits import typed_misfit
    from neurovm.nvm import compile_program
    from neurovm.sim.env import PoppyBlocksEnv
    from neurovm.sim.perturb import parse_world
    from neurovm.sim.render import MotionRecorder
    from neurovm.sim.world import World

    huge = "1e-" + "9" * 30
    assert typed_misfit(huge, 0, 1, True) == "rounds to 0"
    assert typed_misfit("1e" + "9" * 30, 0, 1) is None  # (inf: the caller's finite check)
    with pytest.raises(NeurovmError, match="is too small: it rounds to 0"):
        parse_world(f"friction_scale={huge}")
    assert_one_line_error(*_ce(invoke("train", "--lr", huge, "--out", str(tmp_path / "t"))),
                          "is too small: it rounds to 0")
    assert _seeds(np.array([1, 2])) == [1, 2] and _seeds(range(3)) == [0, 1, 2]
    with pytest.raises(TypeError, match="each of world_seeds must be an integer"):
        _seeds(np.array([1.5]))
    for a, b in (("pc=0.002,ik=0.001", "ik=1e-3,pc=0.002"), ("ik=rest+tc*", "ik=tc*+rest")):
        key = "freeze_keys" if "*" in a else "lr_per_connection"
        x, y = TrainConfig(**{key: a}), TrainConfig(**{key: b})
        assert x.difference(y) is None and getattr(x, key) == getattr(y, key)
    assert TrainConfig(blocks=np.array([2, 3])).blocks == (2, 3)
    program = assemble(".register r a b\nmain:\n    put r b\n    halt\n", "p.nasm")
    compile_program(program, strict_capacity=np.bool_(False))
    with pytest.raises(NeurovmError, match="c.pt"):  # (the blocks taken: the file is next)
        evaluate(tmp_path / "c.pt", 1, (np.int64(2),))
    with World(2, solver_residual=np.float32(1e-5), fast=np.bool_(True)) as world:
        recorder = MotionRecorder(world, width=16, height=16)
        recorder.capture()
        for bad in (1e7, 0.4):
            with pytest.raises(ValueError, match="from 1 to 655350"):
                recorder.save(tmp_path / "x.gif", duration_ms=bad)
    from neurovm.blocks.problem import Problem

    low = Problem(2, 3, (("b0",), ("b1",)), (("b1", "b0"), ()))
    with PoppyBlocksEnv(num_blocks=2, num_bases=2, max_height=2) as env:
        assert env.reset(seed=0, options={"problem": low})[1]["symbolic_distance"] == 1
        for seed, kind in ((-1, ValueError), (1.5, TypeError), (True, TypeError),
                           (2**64, ValueError)):  # (a wrong type a TypeError, as everywhere)
            with pytest.raises(kind, match="seed must be an integer from 0 to 2\\*\\*63"):
                env.reset(seed=seed)
    assert show_path(os.fsdecode(b"t'q\xff")) == '"t\'q\\xff"'


def test_session20_review_older_runs_and_numpy_values_still_work(tmp_path):
    """Review of session 20: a config an older version wrote with a block count twice is read
    (it ran so: refusing it broke evaluate, explain and resume of that run); a repeats
    folder whose repeat-0 an older version wrote with `--trainable ik,tc --lr-per-connection
    tc=1e-3` is one configuration with a repeat written now; numpy block counts go into
    evaluate's JSON as plain ints; a range of blocks, an iterator of world seeds and a
    problem without seeds are taken; a bytes path is shown as its str name is."""
    import os

    from neurovm.episode.rollout import _seeds
    from neurovm.errors import show_path
    from neurovm.experiments.checkpoint import config_errors
    from neurovm.experiments.run_folders import check_one_configuration
    from neurovm.experiments.train_config import TrainConfig

    old = TrainConfig(bases=3, blocks=(2, 3)).as_dict()
    old["blocks"] = [2, 3, 3]
    assert config_errors(old) == [] and TrainConfig.from_dict(old).blocks == (2, 3, 3)
    typed = {**TrainConfig().as_dict(), "trainable": ["ik", "tc"], "lr_per_connection": "tc=1e-3"}
    now = TrainConfig(trainable=("ik", "tc"), lr_per_connection="tc=1e-3").as_dict()
    assert now["trainable"] == ["tc", "ik"] and now["lr_per_connection"] == "tc=0.001"
    check_one_configuration(tmp_path, [tmp_path / "repeat-0", tmp_path / "repeat-1"],
                            [typed, {**now, "seed": 1}])
    with pytest.raises(NeurovmError, match="ran lr_per_connection="):
        check_one_configuration(tmp_path, [tmp_path / "repeat-0", tmp_path / "repeat-1"],
                                [typed, {**now, "lr_per_connection": "tc=0.002"}])
    assert TrainConfig(bases=5, blocks=range(3, 6)).blocks == (3, 4, 5)
    assert _seeds(iter([1, 2])) == [1, 2]
    assert show_path(b"tq\xff") == show_path(os.fsdecode(b"tq\xff")) == "'tq\\xff'"


def test_evaluate_takes_numpy_block_counts_as_plain_ints(trained, monkeypatch):
    """Review of session 20: numpy block counts passed the check, then an array failed in an
    `if` and np.int64 counts went into the result, which json.dumps refused."""
    import json

    from neurovm.experiments import evaluate as ev

    monkeypatch.setattr(ev, "evaluate_weights", lambda *a, **k: {"reward": 0.0})
    for blocks in (np.array([2]), [np.int64(2)]):
        out = ev.evaluate(trained / "checkpoint.pt", 1, blocks, workers=1)
        assert out["blocks"] == [2] and json.dumps(out["blocks"]) == "[2]"


def test_seeds_and_flags_are_checked_alike_by_every_caller():
    """Session 20's review: the seed range and the True-or-False check were written out in
    four places each, with different words and exception types (the World and the draw said
    NeurovmError, the env and the rollouts ValueError; the episode refused numpy's bools).
    One check each now (trace.checked_seed, trace.checked_bool): the same words everywhere."""
    from neurovm.asm import assemble
    from neurovm.blocks.problem import Problem
    from neurovm.episode import machine_commands, rollouts
    from neurovm.nvm import compile_program
    from neurovm.sim.env import PoppyBlocksEnv
    from neurovm.sim.perturb import PRESETS, draw
    from neurovm.sim.world import World

    p = assemble(countdown_program(256), "c.nasm")
    problem = Problem(2, 3, [["b0"], []], [[], ["b0"]])
    z = np.zeros((1, 6))
    with World(2) as world, PoppyBlocksEnv(num_blocks=2, num_bases=2) as env:
        calls = {"world": lambda s: world.reset([["b0"], []], seed=s),
                 "env": lambda s: env.reset(seed=s),
                 "rollouts": lambda s: rollouts(problem, z, z[None], world_seeds=[s, s]),
                 "draw": lambda s: draw(PRESETS["hard"], s),
                 "compile": lambda s: compile_program(p, seed=s)}
        for call in calls.values():
            for bad, kind in ((-1, ValueError), (2**63, ValueError), (2.0, TypeError),
                              ("7", TypeError), (False, TypeError)):
                with pytest.raises(kind, match=r"must be an integer from 0 to 2\*\*63 - 1, got"):
                    call(bad)
            call(np.uint64(2**63 - 1))  # (the top of the range, as a numpy integer)
    for bad in ("no", 1, None):
        for call in (lambda v: compile_program(p, sequential=v),
                     lambda v: machine_commands([problem], "nvm", trace=v),
                     lambda v: World(2, fast=v)):
            with pytest.raises(TypeError, match=r"must be True or False, got"):
                call(bad)
    assert machine_commands([problem], "rvm", trace=np.True_).result(0).trace  # (was refused)


def test_valid27_the_environment_is_blamed_not_a_line_and_tabs_keep_the_listing_aligned(
        tmp_path, monkeypatch):
    """valid27: a bad NEUROVM_MAX_BUILD_BYTES was reported as "prog.nasm:4:7: ..." (the
    `.heap` line, the first to need the limit), and `asm` printed a source line's tabs as
    they are, so the note and gate columns of that row stood off the others."""
    path = tmp_path / "p.nasm"
    path.write_text(".heap 16\nmain:\n    nop\t\t; a comment after tabs\n    halt\n")
    monkeypatch.setenv("NEUROVM_MAX_BUILD_BYTES", "abc")
    for command in ("asm", "run"):
        line = assert_one_line_error(*invoke(command, str(path))[::2], "NEUROVM_MAX_BUILD_BYTES")
        assert line == "neurovm: error: NEUROVM_MAX_BUILD_BYTES='abc' is not a number of bytes"
    monkeypatch.delenv("NEUROVM_MAX_BUILD_BYTES")
    code, out, _ = invoke("asm", str(path))
    rows = [r for r in out.splitlines() if r[:5].strip().isdigit()]
    assert code == 0 and "\t" not in out and len(rows) == 3
    assert rows[0].index("nop", 40) == rows[1].index("halt", 40), out  # (one note column)


def test_fuzz26_a_world_and_the_env_refuse_to_be_copied():
    """fuzz26 A4: deepcopy and pickle of a World (or the Gym env) went through; the copy held
    the same PyBullet client, and dropping it disconnected the original (pybullet.error:
    "Not connected to physics server"). Both refuse now, and the original stays usable."""
    import copy
    import gc

    from neurovm.sim.env import PoppyBlocksEnv
    from neurovm.sim.world import World

    with World(2) as world, PoppyBlocksEnv(num_blocks=2, num_bases=2) as env:
        world.reset([["b0"], ["b1"]])
        env.reset(seed=0)
        for thing, name in ((world, "a World"), (env, "a PoppyBlocksEnv")):
            for call in (copy.copy, copy.deepcopy, pickle.dumps):
                with pytest.raises(TypeError, match=f"{name} holds a PyBullet client"):
                    call(thing)
        gc.collect()
        assert len(world.joint_angles()) == 6 and env.reset(seed=1)[1] is not None


def test_fuzz26_encode_towers_names_its_arguments():
    """fuzz26 A16: more towers than bases was numpy's IndexError; None failed inside."""
    from neurovm.sim.env import encode_towers

    assert encode_towers([["b0", "b1"], []], 2, 3).tolist() == [[1, 2, 0], [0, 0, 0]]
    for args, kind, needle in ((([["b0"], ["b1"], ["b2"]], 2, 2), ValueError, "3 towers for 2"),
                               ((None, 2, 2), TypeError, "towers must be a list of towers"),
                               (([["b0"]], 0, 2), ValueError, "num_bases must be at least 1")):
        with pytest.raises(kind, match=re.escape(needle)):
            encode_towers(*args)


def test_fuzz27_the_cookie_of_this_machine_a_fifo_lock_a_linked_summary_and_a_page_break(
        tmp_path, monkeypatch):
    """fuzz27 D1: the display probe sent the first cookie of the display's number, another
    machine's in a shared home, and a working display was refused; D4: XAUTHORITY naming a
    FIFO, and D3: a FIFO for .neurovm.lock, blocked for ever; D2: a run-folder file linked
    into a folder where no file can be made was found after the work; D5: a line holding
    only a form feed (a page break) was refused as a space in code."""
    import socket
    import struct
    import threading

    from neurovm.asm import assemble
    from neurovm.experiments.run_folders import refuse_in_use
    from neurovm.out_paths import refuse_unwritable
    from neurovm.sim.display import _cookie, x_display_problem

    def entry(family: int, address: bytes, number: str, data: bytes) -> bytes:
        parts = [address, number.encode(), b"MIT-MAGIC-COOKIE-1", data]
        return struct.pack(">H", family) + b"".join(struct.pack(">H", len(p)) + p for p in parts)

    mine, other = b"\xbb" * 16, b"\xaa" * 16
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        number = str(server.getsockname()[1] - 6000)
        xauth = tmp_path / "xauth"
        xauth.write_bytes(entry(256, b"othermachine", number, other)
                          + entry(256, socket.gethostname().encode(), number, mine))
        monkeypatch.setenv("XAUTHORITY", str(xauth))
        assert _cookie("localhost", number) == (b"MIT-MAGIC-COOKIE-1", mine)

        def serve():  # an X server that takes this machine's cookie only
            conn, _ = server.accept()
            with conn:
                head = conn.recv(12)
                n, d = struct.unpack("<HH", head[6:10])
                body = conn.recv(4096)
                sent = body[(n + 3) // 4 * 4:][:d]
                conn.sendall(b"\1\0\x0b\0\0\0\0\0" if sent == mine else b"\0\5\x0b\0\0\0\0\0")

        thread = threading.Thread(target=serve, daemon=True)
        thread.start()
        assert x_display_problem(f"localhost:{number}", timeout=2) is None
        thread.join(5)
    fifo = tmp_path / "xfifo"
    os.mkfifo(fifo)
    monkeypatch.setenv("XAUTHORITY", str(fifo))
    assert _cookie("", "0") == (b"", b"")  # (at once, not waiting for a writer)
    run = tmp_path / "run"
    run.mkdir()
    os.mkfifo(run / ".neurovm.lock")
    refuse_in_use(run)  # (returns: a FIFO is no lock a run holds)
    if os.path.isdir("/proc/self"):
        (run / "summary.json").symlink_to("/proc/self/summary.json")
        with pytest.raises(NeurovmError, match="a symbolic link into /proc/[0-9a-z]*, where no file"):
            refuse_unwritable(run / "summary.json")
    assemble(".register r0 a b\n\f\nmain:\n    halt\n", "ff.nasm")  # (a page break)
    with pytest.raises(NeurovmError, match="U[+]000C FORM FEED in code"):
        assemble(".register r0 a\fb\nmain:\n    halt\n", "ff.nasm")
