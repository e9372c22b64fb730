"""Driving ``neurovm.cli.main`` in process (click's CliRunner streams) and by subprocess.

``invoke`` lets any exception other than ``SystemExit`` escape: an input that makes the CLI
raise anything but a clean exit fails the test that fed it, with the traceback to read.
"""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from click.testing import CliRunner

from neurovm.limits import MESSAGE_LIMIT

ROOT = Path(__file__).resolve().parents[1]
#: metrics.csv columns that measure time: they differ between runs that compute the same
TIMING = {"seconds", "nvm_seconds", "physics_seconds", "backward_seconds"}


def run_main(*args: str) -> None:
    """``neurovm ARGS`` in this process, exceptions and exits escaping to the test."""
    from neurovm.cli import main

    main(list(args))


def metric_numbers(rows: list[dict]) -> list[dict]:
    """metrics.csv rows without the timing columns; NaN (a split-half cosine with nothing to
    compare) compares equal to itself here."""
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v)
             for k, v in r.items() if k not in TIMING} for r in rows]


@contextmanager
def local_ray(num_cpus: int = 1) -> Iterator[str]:
    """A Ray cluster of this machine for the duration of the block, started by (and
    connected to) this process; yields its address for ``--address``. Ray is part of the
    package: no Ray is a failure, not a skip."""
    import ray

    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def invoke(*args: str) -> tuple[int, str, str]:
    """(exit status, stdout, stderr) of ``neurovm ARGS`` run in this process."""
    from neurovm.cli import main

    runner = CliRunner()
    with runner.isolation() as streams:
        try:
            main(list(args))
            code = 0
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        out = streams[0].getvalue().decode("utf-8", "replace")
        err = streams[1].getvalue().decode("utf-8", "replace")
    return code, out, err


def run_subprocess(*args: str, timeout: float = 120, cwd: Path | None = None
                   ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "neurovm.cli", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, check=False)


def error_lines(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.strip()]


def assert_one_line_error(code: int, err: str, *needles: str) -> str:
    """Exit 2, exactly one short line on stderr, no traceback; returns the line."""
    lines = error_lines(err)
    assert code == 2, (code, err[-2000:])
    assert "Traceback" not in err, err[-2000:]
    assert len(lines) == 1, err[-2000:]
    line = lines[0]
    assert "error:" in line, line
    assert len(line) <= MESSAGE_LIMIT + 80, line[:300]
    for n in needles:
        assert n in line, (n, line)
    return line


def countdown_program(neurons: int) -> str:
    """n9 down to nil through a `dec` successor table, compared with `cmp` every step, in
    random codes of ``neurons`` neurons for the 11 symbols (a thin codec at 24-64)."""
    return (".register num n0 n1 n2 n3 n4 n5 n6 n7 n8 n9 nil\n"
            ".connection dec num num default nil\n"
            + "".join(f".memory dec n{i} n{i - 1}\n" for i in range(9, 0, -1))
            + f".memory dec n0 nil\n.codec num random {neurons}\n"
            "main:\n    put num n9\nloop:\n    cmp num nil\n    jeq done\n    recall dec\n"
            "    jmp loop\ndone:\n    halt\n")


def tuned_checkpoint(tmp_path: Path, tuned: dict, trainable: tuple[str, ...],
                     bases: int = 3) -> Path:
    """A complete checkpoint of one iteration (what explain and evaluate check) on ``bases``
    bases, its weights ``tuned`` (connection -> array or tensor), at ``tmp_path/ck.pt``."""
    import torch

    from neurovm.experiments.checkpoint import new_state, save_checkpoint
    from neurovm.experiments.train import TrainConfig, network

    cfg = TrainConfig(iterations=1, problems=1, episodes=3, blocks=(3,), bases=bases,
                      trainable=trainable)
    state = new_state(cfg, network(bases, "float32"))
    for p in state.params.values():
        p.grad = torch.zeros_like(p)
    state.optimizer.step()  # an optimizer state as a real iteration leaves it
    state.iteration = 1
    with torch.no_grad():
        for name, w in tuned.items():
            state.params[name].copy_(torch.as_tensor(w).float())
    path = tmp_path / "ck.pt"
    save_checkpoint(path, state)
    return path
