"""ckpt32: checkpoints as users hand them to commands. Adam's moments and step counts are
updated in place by a resumed run: a moment that was a broadcast view made `train --resume`
a traceback, and two tensors on one memory made it a silently different run (X1); a step
count kept in a small integer or half-precision tensor wrapped round or stopped counting
(X2)."""

from __future__ import annotations

import shutil

import pytest
import torch

from clihelp import invoke

TINY = ("--problems", "1", "--episodes", "3", "--blocks", "2", "--bases", "2", "--seed", "3",
        "--heldout-problems", "1", "--heldout-noisy", "1", "--workers", "1")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A finished two-iteration run (seconds)."""
    out = tmp_path_factory.mktemp("ckpt32") / "run"
    code, _, err = invoke("train", "--iterations", "2", *TINY, "--out", str(out))
    assert code == 0, err
    return out


@pytest.fixture()
def ckpt(run):
    return torch.load(run / "checkpoint.pt", weights_only=True)


def _refused(ckpt: dict, needle: str) -> None:
    from neurovm.errors import NeurovmError
    from neurovm.experiments.checkpoint import check_checkpoint

    with pytest.raises(NeurovmError) as e:
        check_checkpoint(ckpt, "c.pt")
    assert "\n" not in str(e.value)
    assert str(e.value).startswith("c.pt: not a valid neurovm checkpoint: adam's "), e.value
    assert needle in str(e.value)


def _states(ckpt: dict) -> list[dict]:
    return list(ckpt["adam"]["state"].values())


def _names(ckpt: dict) -> list[str]:
    """The connections of :func:`_states`, in its order."""
    return [ckpt["config"]["trainable"][k] for k in ckpt["adam"]["state"]]


def test_the_run_s_own_checkpoint_is_accepted(ckpt):
    from neurovm.experiments.checkpoint import check_checkpoint

    check_checkpoint(ckpt)
    steps = [s["step"] for s in _states(ckpt)]
    assert steps and all(s.dtype == torch.float32 and s.dim() == 0 for s in steps)
    for s in _states(ckpt):  # a float64 count (torch's under a float64 default) counts right
        s["step"] = s["step"].double()
    check_checkpoint(ckpt)


def test_a_broadcast_moment_is_refused(ckpt):
    """X1: exp_avg.lerp_ raised 'more than one element of the written-to tensor refers to a
    single memory location' out of `train --resume`."""
    s = _states(ckpt)[0]
    s["exp_avg"] = torch.zeros(1).expand(s["exp_avg"].shape)
    _refused(ckpt, f"exp_avg of {_names(ckpt)[0]} is not a tensor of its own")


def test_moments_on_one_memory_are_refused(ckpt):
    """X1: exp_avg and exp_avg_sq the same tensor: both updated twice a step, accepted."""
    s = _states(ckpt)[0]
    s["exp_avg"] = s["exp_avg_sq"]
    _refused(ckpt, "is not a tensor of its own")


def test_one_step_count_shared_by_two_connections_is_refused(ckpt):
    """X1: each connection's update counted the one tensor on."""
    a, b = _states(ckpt)[:2]
    b["step"] = a["step"]
    _refused(ckpt, f"step of {_names(ckpt)[1]} shares its memory")


@pytest.mark.parametrize("dtype", [torch.uint8, torch.int8, torch.float16, torch.bfloat16,
                                   torch.int64])
def test_a_step_count_of_another_dtype_is_refused(ckpt, dtype):
    """X2: torch counts on in the step tensor's dtype: uint8 255 + 1 = 0 (a ZeroDivisionError
    in the bias correction), int8 127 + 1 = -128 (a complex-number RuntimeError), float16 and
    bfloat16 stop counting (another run's numbers)."""
    for s in _states(ckpt):
        s["step"] = s["step"].to(dtype)
    _refused(ckpt, f"step of {_names(ckpt)[0]} is a tensor of dtype {str(dtype).removeprefix('torch.')}")


def test_resume_refuses_a_broadcast_moment_in_one_line_leaving_the_run(run, ckpt, tmp_path):
    """X1 end to end: the resume was a traceback (exit 1)."""
    out = tmp_path / "run"
    shutil.copytree(run, out)
    s = _states(ckpt)[0]
    s["exp_avg"] = torch.zeros(1).expand(s["exp_avg"].shape)
    torch.save(ckpt, out / "checkpoint.pt")
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    code, _, err = invoke("train", "--iterations", "3", *TINY, "--out", str(out), "--resume")
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert f"adam's exp_avg of {_names(ckpt)[0]} is not a tensor of its own" in err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


@pytest.mark.parametrize("fn", ["checkpoint_sha256", "safe_load", "load_checkpoint"])
def test_a_descriptor_number_is_no_checkpoint_path(run, fn):
    """X3: checkpoint_sha256(fd) and safe_load(fd) read whatever file the process had open
    as descriptor fd (the SHA-256 of summary.json here) and closed it behind its owner."""
    import os

    from neurovm.experiments import checkpoint

    fd = os.open(run / "summary.json", os.O_RDONLY)
    try:
        for arg in (fd, True, 2.0):
            with pytest.raises(TypeError, match="a checkpoint's path must be a file name, got"):
                getattr(checkpoint, fn)(arg)
        os.fstat(fd)  # still open: nothing read it or closed it
    finally:
        os.close(fd)


@pytest.mark.parametrize("blocks", [(), []])
def test_evaluate_refuses_no_block_counts(run, blocks):
    """X4: blocks=() (or []) evaluated the checkpoint's trained block counts, as None does,
    and reported them as asked."""
    from neurovm.experiments.evaluate import evaluate

    with pytest.raises(ValueError, match="blocks must name at least one block count"):
        evaluate(run / "checkpoint.pt", 1, blocks, workers=1)
