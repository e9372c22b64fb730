"""Held-out campaign ray33: the parallel backends (neurovm.parallel, --workers, --backend
ray, --address) against one local worker."""

from __future__ import annotations

import os
import signal
import time

import pytest

from neurovm import parallel
from neurovm.parallel import run_jobs


def _dead(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
def test_x6_a_worker_killed_between_two_calls_does_not_break_the_next():
    """ray33 X6: the pool is kept between calls (training iterations); a worker killed
    while it idled made the next call's submit raise BrokenProcessPool (train: a traceback,
    exit 1) instead of rebuilding the pool."""
    assert sorted(run_jobs(abs, [(-i,) for i in range(4)], workers=2)) == [
        (i, i) for i in range(4)]
    victim = next(iter(parallel._POOL[1]._processes))
    os.kill(victim, signal.SIGKILL)
    deadline = time.time() + 10
    while not _dead(victim) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)  # (the pool's manager thread marks it broken)
    assert sorted(run_jobs(abs, [(-i,) for i in range(5)], workers=2)) == [
        (i, i) for i in range(5)]
    parallel.shutdown_workers()
