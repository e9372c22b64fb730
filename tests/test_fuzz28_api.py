"""fuzz28: public calls given bad arguments refuse them by name, whatever ran before, instead
of taking them silently (a string split into letters, a NaN tolerance, a recording never
made) or running for ever."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clihelp import ROOT

REAL = """\
.register k a b nil
.real v 3
.connection f k v default [0, 0, 0]
.memory f a [1, 2.5, -3e-1]
.memory f b [4097.3, 0, 1]
main:
    put k a
    recall f
    put k b
    recall f
    halt
"""


def test_rvm_outputs_are_register_names_as_for_the_nvm() -> None:
    """A1: run_rvm(outputs="num") recorded the registers 'n', 'u', 'm' (empty), and an
    unknown name an empty list; a generator is read once, its names kept."""
    from neurovm.asm import assemble_file
    from neurovm.rvm import run_rvm

    p = assemble_file(str(ROOT / "examples" / "countdown.nasm"))
    with pytest.raises(TypeError, match="outputs must be a sequence of register names"):
        run_rvm(p, outputs="num")
    with pytest.raises(ValueError, match="outputs: 'nope' is not a register of the program"):
        run_rvm(p, outputs=("nope",))
    with pytest.raises(TypeError, match="outputs must be a sequence"):
        run_rvm(p, outputs=5)
    writes = run_rvm(p, outputs=(r for r in ["num"])).outputs["num"]
    assert writes and writes == run_rvm(p, outputs=["num"]).outputs["num"]


def test_first_divergence_tolerance_is_a_finite_number() -> None:
    """A2: atol NaN reported equal real values as a divergence, inf called 2.5 and 99 equal,
    True was taken as 1; a negative or text atol failed inside math.isclose."""
    from neurovm.asm import assemble
    from neurovm.nvm import NVM, compile_program
    from neurovm.rvm import run_rvm
    from neurovm.trace import first_divergence

    p = assemble(REAL, "real.nasm")
    a = run_rvm(p).trace
    b = NVM(compile_program(p)).run(batch=1, record=True).trace(0)
    assert first_divergence(a, b) is None
    for atol, err in ((math.nan, ValueError), (math.inf, ValueError), (-1, ValueError),
                      (True, TypeError), ("x", TypeError), (None, TypeError)):
        with pytest.raises(err, match="atol must be"):
            first_divergence(a, b, atol)
    b.rows[3] = (tuple((1.0, 99.0, 0.0) if r == "v" else x
                       for r, x in zip(b.registers, b.rows[3][0])), b.rows[3][1])
    assert first_divergence(a, b, 1e-4)["register"] == "v"  # the oracle: 2.5 != 99
    assert first_divergence(a, b, np.float64(1e-3))["tick"] == 3


def test_all_states_refuses_more_than_it_can_list() -> None:
    """B1: 2**63 blocks ran for ever (blocks that do not fit have no arrangement: []); the
    counts it lists are checked against a count by hand."""
    from neurovm.blocks.problem import all_problems, all_states, count_states, on_top_pairs
    from neurovm.errors import NeurovmError

    # 2 blocks on 2 bases of height 3: 2 orders x 3 height splits (2-0, 1-1, 0-2) = 6
    assert len(all_states(2, 2, 3)) == count_states(2, 2, 3) == 6
    # 3 blocks on 3 bases, unbounded enough: 3 * 4 * 5 arrangements
    assert len(set(all_states(3, 3, 3))) == count_states(3, 3, 3) == 60
    states = all_states(3, 3, 3)
    assert len(all_problems(3, 3, 3)) == sum(
        1 for s in states for g in states if on_top_pairs(g) - on_top_pairs(s))
    for args, words in (((2**63, 2, 2), "blocks must be at most"),
                        ((2, 2**63, 2), "bases must be at most"),
                        ((2, 2, 2**64), "max_height must be at most"),
                        ((9, 7, 6), "1,745,089,920 arrangements, more than the 1,000,000")):
        with pytest.raises(NeurovmError, match=words):
            all_states(*args)
    assert all_states(5, 2, 2) == all_problems(5, 2, 2) == [] and count_states(5, 2, 2) == 0
    with pytest.raises(NeurovmError, match="pairs of arrangements"):
        all_problems(6, 3, 3)  # 6! orders x 7 height splits = 5,040 states, 25.4M pairs


def test_solve_refuses_world_arguments_the_symbolic_world_cannot_use(tmp_path) -> None:
    """B2: solve(..., 'none', record='x.gif') made no recording and said nothing; junk seeds,
    devices, worlds and world seeds were taken whenever the machine or world did not read
    them."""
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import machine_commands, solve

    p = sample_problem(np.random.default_rng(0), 3, 5)
    gif = tmp_path / "x.gif"
    for kw, err, words in (({"record": str(gif)}, ValueError, "record is for sim='pybullet'"),
                           ({"world": object()}, ValueError, "world is for sim='pybullet'"),
                           ({"world_seed": 3}, ValueError, "world_seed is for"),
                           ({"seed": "x"}, TypeError, "seed must be an integer"),
                           ({"seed": math.nan}, TypeError, "seed must be an integer"),
                           ({"device": object()}, TypeError, "device must be a torch device")):
        with pytest.raises(err, match=words):
            solve(p, "rvm", "none", **kw)
    assert not gif.exists()
    with pytest.raises(TypeError, match="record must be a file path"):
        solve(p, "rvm", "pybullet", record=12345)
    with pytest.raises(TypeError, match="world_seed must be an integer"):
        solve(p, "rvm", "pybullet", world_seed="y")
    with pytest.raises(TypeError, match="device must be"):
        machine_commands([p], "rvm", sim="none", device=[])
    assert solve(p, "rvm", "none", seed=np.int64(3))[0].symbolic_distance == 0


def test_the_restacking_nvm_s_seed_is_checked_before_its_cache() -> None:
    """B3: -0.0, 0.0, np.float64(0) and False were refused in a fresh process but taken once
    seed 0 had run (they hash as 0, so the cache answered before the check)."""
    from neurovm.blocks.problem import sample_problem
    from neurovm.episode import compiled_restack, restack_nvm, solve

    p = sample_problem(np.random.default_rng(0), 3, 5)
    assert solve(p, "nvm", "none", seed=0)[0].symbolic_distance == 0
    for s in (-0.0, 0.0, np.float64(0), False):
        with pytest.raises(TypeError, match="seed must be an integer"):
            solve(p, "nvm", "none", seed=s)
        with pytest.raises(TypeError, match="seed must be an integer"):
            restack_nvm(5, 3, "none", seed=s)
        with pytest.raises(TypeError, match="seed must be an integer"):
            compiled_restack(5, 3, "none", s)


def test_more_blocks_than_bases_names_the_problem_file(tmp_path) -> None:
    """prob29 F5: every other problem error names the file; this one did not."""
    from clihelp import assert_one_line_error, invoke

    path = tmp_path / "nb4k3.json"
    path.write_text('{"bases":3,"start":[["b0","b1"],["b2","b3"],[]],'
                    '"goal":[["b0"],["b1"],["b2","b3"]]}')
    for command in ("compare", "solve", "trace"):
        line = assert_one_line_error(*invoke(command, str(path))[::2],
                                     "needs at most one block per base: 4 blocks on 3 bases")
        assert line.startswith(f"neurovm: error: {path}: the restacking program"), line


def test_validate_resume_refuses_physics_steps_no_episode_can_take(tmp_path) -> None:
    """C1: a trial record with 10**12 physics steps (or the RVM's 0) was summarized."""
    import json

    from clihelp import assert_one_line_error, invoke

    out = tmp_path / "v"
    args = ("validate", "--blocks", "3", "--trials", "2", "--seed", "0", "--workers", "1",
            "--out", str(out))
    assert invoke(*args)[0] == 0
    lines = (out / "trials.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    assert first["traces_equal"] and len(first["nvm_penalties"]) == 9
    for key, value, words in (("rvm_physics_steps", 10**12, "exceed what 9 motions can take"),
                              ("nvm_physics_steps", 10**12, "exceed what 9 motions can take"),
                              ("rvm_physics_steps", 0, "fewer than its motions")):
        bad = dict(first, **{key: value})
        (out / "trials.jsonl").write_text("\n".join([json.dumps(bad), *lines[1:]]) + "\n")
        assert_one_line_error(*invoke(*args, "--resume")[::2], "trials.jsonl:1:", key, words)


def test_a_cached_pose_turned_by_a_full_turn_is_solved_again(tmp_path, monkeypatch) -> None:
    """D1: a joint of a cached pose + 2 pi kept every fingertip in place, so the FK check
    passed, and the arm turned a whole revolution on its way there, knocking the tower: the
    cache now holds the solver's wrapped angles ([-pi, pi]) only."""
    import json

    from neurovm.sim import ik

    monkeypatch.setenv("NEUROVM_CACHE", str(tmp_path))
    ik._cached_table.cache_clear()
    try:
        first = ik.pose_table(3)
        (path,) = tmp_path.glob("ik-*.json")
        data = json.loads(path.read_text())
        data["poses"]["to1_0"][0] += 2 * math.pi
        path.write_text(json.dumps(data))
        ik._cached_table.cache_clear()
        again = ik.pose_table(3)
        np.testing.assert_allclose(again["to1_0"], first["to1_0"], atol=1e-12)
        assert abs(json.loads(path.read_text())["poses"]["to1_0"][0]) <= math.pi  # rewritten
    finally:
        ik._cached_table.cache_clear()


LEAK = """
import os, sys
if sys.argv[1] == "cli":
    from neurovm.cli import _one_line_warnings
    _one_line_warnings()
import multiprocessing as mp
lock = mp.get_context("spawn").Lock()  # registered with multiprocessing's resource tracker
os._exit(0)  # as a pool stopped with work in flight: nothing unregisters it
"""


def test_the_resource_tracker_keeps_quiet_about_a_stopped_pool() -> None:
    """E1: `train` stopped by SIGTERM while its held-out pool had work in flight printed
    "aborted" and then the resource tracker's two-line warning about leaked semaphores (it
    cleans them up). Its process starts with neurovm's -W options, which now quiet it; the
    plain interpreter shows what the test would catch."""
    import subprocess
    import sys

    def stderr_of(mode: str) -> str:
        return subprocess.run([sys.executable, "-c", LEAK, mode], check=False, capture_output=True,
                              text=True, timeout=120, cwd=ROOT).stderr

    assert "leaked semaphore" in stderr_of("plain")
    assert stderr_of("cli") == ""
