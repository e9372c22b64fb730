"""fuzz28 E2, E3, F1: repeated block counts on the command line, explain's baseline, and
public calls given a wrong type or value: each refused by name, in one line, before any work
(not an AttributeError or IndexError deep inside, torch's ten-line message, or a hang)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from clihelp import ROOT
from neurovm.errors import NeurovmError


def _countdown():
    from neurovm.asm import assemble_file

    return assemble_file(str(ROOT / "examples" / "countdown.nasm"))


def test_trace_calls_name_a_wrong_trace_program_or_tick() -> None:
    """F1: format_table(None, p) and to_json(program=1) were AttributeErrors, value(2**63, r)
    a bare IndexError of the rows list (and value(-1, r) read the last row)."""
    from neurovm.rvm import run_rvm
    from neurovm.trace import format_table

    p = _countdown()
    tr = run_rvm(p).trace
    n = len(tr.rows)
    for bad in (None, 1, "x", p):
        with pytest.raises(TypeError, match="trace must be a Trace"):
            format_table(bad, p)
    for bad in (None, 1, "x", tr):
        with pytest.raises(TypeError, match="program must be a Program"):
            format_table(tr, bad)
    for bad in (1, "x", object()):
        with pytest.raises(TypeError, match="program must be a Program or None"):
            tr.to_json(program=bad)
    assert "source" in tr.to_json(program=p)["rows"][0] and "source" not in tr.to_json()["rows"][0]
    for tick in (n, 2**63, -1):
        with pytest.raises(IndexError, match=f"tick {tick} is not in the trace: it has {n} rows"):
            tr.value(tick, "ipt")
    with pytest.raises(TypeError, match="tick must be an integer"):
        tr.value(1.5, "ipt")
    with pytest.raises(ValueError, match="register 'nope' is not in the trace"):
        tr.value(0, "nope")
    last = tr.rows[n - 1][0][tr.registers.index("ipt")]  # the oracle: the rows themselves
    assert tr.value(n - 1, "ipt") == last and tr.value(np.int64(n - 1), "ipt") == last


def test_run_flags_inputs_outputs_and_device_are_checked() -> None:
    """F1: trace="x", record="no", watch=NaN were taken by truthiness; a 0-d tensor as inputs
    or outputs failed in torch ("iteration over a 0-d tensor"); device=None gave torch's
    multi-line "invalid combination of arguments" inside a NeurovmError."""
    from neurovm.nvm import NVM, compile_program
    from neurovm.runner import run_program
    from neurovm.rvm import run_rvm

    p = _countdown()
    nvm = NVM(compile_program(p))
    for bad in ("x", math.nan, object(), [], 1):
        with pytest.raises(TypeError, match="trace must be True or False"):
            run_rvm(p, trace=bad)
        with pytest.raises(TypeError, match="record must be True or False"):
            nvm.run(record=bad)
        with pytest.raises(TypeError, match="watch must be True or False"):
            nvm.run(watch=bad)
    assert run_rvm(p, trace=np.bool_(False)).trace is None
    assert run_rvm(p, trace=np.bool_(True)).trace.rows
    zero_d = torch.tensor(3)
    for call in (lambda: run_rvm(p, inputs=zero_d), lambda: nvm.run(inputs=zero_d),
                 lambda: run_program(p, "rvm", inputs=zero_d),
                 lambda: run_program(p, "nvm", inputs=zero_d)):
        with pytest.raises(TypeError, match="inputs must be the symbols in order"):
            call()
    for call in (lambda: run_rvm(p, outputs=zero_d), lambda: nvm.run(outputs=zero_d)):
        with pytest.raises(TypeError, match="outputs must be a sequence of register names"):
            call()
    for bad in (None, True, 1.5, [], object()):
        with pytest.raises(TypeError, match="device must be a torch device or its name") as e:
            run_program(p, "nvm", device=bad)
        assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="device 'bogus': not a torch device") as e:
        run_program(p, "nvm", device="bogus")
    assert "\n" not in str(e.value)
    assert run_program(p, "nvm", device=torch.device("cpu")).outcome == "halt"


def test_pose_targets_takes_a_symbol_and_a_world_s_bases() -> None:
    """F1: num_bases inf gave NaN targets, 2.0 was taken as 2, 11 and 10**30 (past MAX_BASES)
    positions no World builds; a list symbol failed on .split, a numpy one on indexing."""
    from neurovm import limits
    from neurovm.sim import world as w
    from neurovm.sim.ik import pose_targets

    for bases in (math.inf, 2.0, limits.MAX_BASES + 1, 10**30, 2**63, 1, True, "3"):
        with pytest.raises(NeurovmError, match=f"num_bases must be an integer from 2 to "
                                               f"{limits.MAX_BASES}"):
            pose_targets("tc0_0", num_bases=bases)
    for bad in (["tc0_0"], np.float64(1.0), None, b"tc0_0"):
        with pytest.raises(TypeError, match="symbol must be a pose symbol"):
            pose_targets(bad)
    want = w.fingertip_targets(1, 2, w.CLOSED_DELTA, 4)  # the oracle: the world's own
    got = pose_targets(np.str_("tc1_2"), num_bases=4)
    assert np.isfinite(got).all() and np.allclose(got, want)


@pytest.mark.sim
def test_world_calls_check_their_arguments_before_acting(monkeypatch) -> None:
    """F1: render_still(None) failed on world.client; settle(2**63) ran for ever; rollout's
    recorder=True failed at the first physics step, after the world was reset, and its
    trajectory/frames/cubes flags were taken by truthiness."""
    from neurovm.blocks.problem import Problem
    from neurovm.episode.rollout import rollout
    from neurovm.sim.render import render_still
    from neurovm.sim.world import World
    from neurovm.sim.world_checks import MAX_SETTLE_STEPS

    for bad in (None, 1, "w"):
        with pytest.raises(TypeError, match="world must be a World"):
            render_still(bad)
    problem = Problem(2, 3, [["b0"], []], [[], ["b0"]])
    z = np.zeros((1, 6))
    with World(2) as world:
        before = world.physics_steps
        for steps in (2**63, MAX_SETTLE_STEPS + 1):
            with pytest.raises(ValueError, match=f"steps must be at most {MAX_SETTLE_STEPS}"):
                world.settle(steps)
        world.settle(2)
        assert world.physics_steps == before + 2

        def no_reset(*a, **k):
            raise AssertionError("the world was reset before the arguments were checked")

        monkeypatch.setattr(world, "reset", no_reset)
        for bad in (True, 1, "x", object()):
            with pytest.raises(TypeError, match="recorder must have an on_step"):
                rollout(world, problem, z, recorder=bad)
        for flag in ("trajectory", "frames", "cubes"):
            for bad in ("x", math.nan, [], object()):
                with pytest.raises(TypeError, match=f"{flag} must be True or False"):
                    rollout(world, problem, z, **{flag: bad})
        monkeypatch.undo()
        run = rollout(world, problem, z, trajectory=np.bool_(True))
        assert run.trajectory is not None and run.trajectory.shape[1:] == (3,)


def test_repeated_block_counts_are_refused_on_the_command_line(tmp_path) -> None:
    """E2: `--blocks 2,2` (or 2-3,3) was silently read as [2] (the parser collected a set),
    so train, evaluate, validate and survey took a count typed twice."""
    from clihelp import assert_one_line_error, invoke
    from neurovm.cli import block_range

    assert block_range("2-3,5") == [2, 3, 5]  # distinct counts still taken
    for text, twice in (("2,2", 2), ("2-3,3", 3), ("2-4,3-5", 3)):
        with pytest.raises(NeurovmError, match=f"block count {twice} given twice"):
            block_range(text)
    ck = tmp_path / "c.pt"
    ck.write_bytes(b"")
    for args in (("train", "--out", str(tmp_path / "t")),
                 ("evaluate", str(ck)),
                 ("validate", "--out", str(tmp_path / "v")),
                 ("survey", "--out", str(tmp_path / "s"))):
        code, _, err = invoke(*args, "--blocks", "2,2")
        assert_one_line_error(code, err, "--blocks: block count 2 given twice")
    assert not any((tmp_path / d).exists() for d in "tvs")


@pytest.mark.sim
def test_explain_measures_training_against_this_machine_s_compiled_table(tmp_path) -> None:
    """E3: a checkpoint whose `initial` ik is 0.01 off the compiled table (inside the 0.05
    tolerance kept for other computers' IK) reported that shift as training: 7.3 deg where
    there were 1.6. A 2 degree turn of one pose reads as 2 degrees whatever `initial` says."""
    from neurovm.episode import compiled_restack
    from neurovm.experiments.checkpoint import new_state, save_checkpoint
    from neurovm.experiments.explain import explain_checkpoint
    from neurovm.experiments.train import TrainConfig, network
    from neurovm.nvm.learning import fast_store_erase

    c = compiled_restack(3, 3, "pybullet")
    new = list(c.decode_memory("ik", c.weights["ik"])["to1_0"])
    new[1] += math.radians(2.0)
    tuned = fast_store_erase(c.weights["ik"], c.encode_value("tar", "to1_0"),
                             torch.tensor(new, dtype=torch.float64))
    cfg = TrainConfig(iterations=1, problems=1, episodes=3, blocks=(3,), bases=3,
                      trainable=("ik",))
    state = new_state(cfg, network(3, "float32"))
    state.params["ik"].grad = torch.zeros_like(state.params["ik"])
    state.optimizer.step()
    state.iteration = 1
    with torch.no_grad():
        state.params["ik"].copy_(tuned.float())
    path = tmp_path / "ck.pt"
    save_checkpoint(path, state)
    ckpt = torch.load(path, weights_only=True)
    ckpt["initial"]["ik"] += 1e-2  # another computer's table, as far as the check allows
    torch.save(ckpt, path)
    ik = explain_checkpoint(path, top=1)["connections"]["ik"]
    assert ik["max_joint_change_deg"] == pytest.approx(2.0, abs=1e-3)
    assert ik["largest_gripper_shifts"][0]["pose"] == "to1_0"
    assert ik["max_abs_change"] == pytest.approx(
        float((tuned.float().double() - c.weights["ik"].float().double()).abs().max()))
