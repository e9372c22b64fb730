"""parallel.run_jobs: every job's result comes back once, even when a worker dies."""

from __future__ import annotations

import os

from neurovm.parallel import JobFailed, run_jobs


def square_or_die(i: int, marker: str) -> int:
    # the first attempt at job 3 kills its worker process outright (as a segfault would)
    if i == 3 and not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(1)
    return i * i


def always_die(i: int) -> int:
    os._exit(1)


def raise_value_error(i: int) -> int:
    raise ValueError(f"bad {i}")


def test_a_dead_worker_is_retried_not_lost(tmp_path):
    marker = str(tmp_path / "died")
    out = dict(run_jobs(square_or_die, [(i, marker) for i in range(8)], workers=2))
    assert out == {i: i * i for i in range(8)}
    assert os.path.exists(marker)  # the worker really died once


def test_a_job_that_keeps_killing_workers_is_reported(tmp_path):
    out = dict(run_jobs(always_die, [(0,)], workers=2, retries=1))
    assert isinstance(out[0], JobFailed) and "died 2 times" in str(out[0])
    # the pool is rebuilt afterwards and works again
    assert dict(run_jobs(square_or_die, [(2, str(tmp_path / "m"))], workers=2)) == {0: 4}


def test_exceptions_become_job_failures():
    out = dict(run_jobs(raise_value_error, [(1,), (2,)], workers=2))
    assert all(isinstance(v, JobFailed) and "ValueError" in str(v) for v in out.values())
