"""parallel.run_jobs: every job's result comes back once, even when a worker dies."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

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


def test_a_worker_count_below_one_is_refused():
    """fuzz23 A2: run_jobs(..., workers=-1) queued no job and gave nothing back, so a
    caller's results were [None] without a word."""
    for bad in (-1, 0, 2.0, True):
        with pytest.raises(ValueError, match="workers must be a count of at least 1"):
            list(run_jobs(abs, [(1,), (2,)], workers=bad))
    assert [r for _, r in run_jobs(abs, [(-1,), (-2,)], workers=1)] == [1, 2]


def test_exceptions_become_job_failures():
    out = dict(run_jobs(raise_value_error, [(1,), (2,)], workers=2))
    assert all(isinstance(v, JobFailed) and "ValueError" in str(v) for v in out.values())


def _children(pid: int) -> set[int]:
    """The PIDs whose parent is ``pid`` (Linux /proc)."""
    out = set()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    fields = f.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.add(int(entry))
    return out


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for p in pids:
        try:
            with open(f"/proc/{p}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] != "Z":
                    alive.add(p)
        except OSError:
            pass
    return alive


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGKILL])
def test_a_stopped_run_takes_its_workers_with_it(tmp_path, sig):
    """kill (SIGTERM), Ctrl-C (SIGINT to the whole group, as a terminal sends it; twice) and a
    closed terminal (SIGHUP) stop a run with "aborted", exit 130, no traceback from any
    worker and the folder's lock gone; after SIGKILL, which the
    run cannot see, its workers notice their parent is gone and exit within seconds (they
    used to idle on for good, holding the caller's stderr open)."""
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-m", "neurovm.cli", "validate", "--blocks", "3-4",
                          "--trials", "200", "--workers", "2", "--out", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        deadline = time.time() + 120
        trials = out / "trials.jsonl"  # (made empty at the start; a line once a trial is done)
        while time.time() < deadline and not (trials.exists() and trials.stat().st_size > 0):
            time.sleep(0.2)
        workers = _children(p.pid)
        assert len(workers) >= 2, "the pool did not start"
        if sig == signal.SIGINT:
            os.killpg(p.pid, sig)
            time.sleep(0.01)  # fuzz19 A3: Ctrl-C twice (or under `timeout`, which sends it
            os.killpg(p.pid, sig)  # on again) gave a traceback after "aborted", or -2
        else:
            p.send_signal(sig)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    if sig == signal.SIGKILL:
        assert p.returncode == -signal.SIGKILL
    else:
        assert p.returncode == 130, err[-2000:]
        assert "Traceback" not in err and err.replace("\r", "\n").strip().splitlines()[-1] == "aborted"
        assert not (out / ".neurovm.lock").exists()  # (fuzz16 C6: SIGHUP left it, exit 129)
    deadline = time.time() + 15
    while _alive(workers) and time.time() < deadline:
        time.sleep(0.2)
    assert not _alive(workers)


def test_a_ray_run_stopped_by_sigterm_says_aborted_too(tmp_path):
    """fuzz26 A6: `ray.init` put its fatal-signal handler over the command's, so SIGTERM on a
    `--backend ray` run printed Ray's C++ stack dump and exited 15, not "aborted" and 130."""
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-m", "neurovm.cli", "validate", "--blocks", "3-4",
                          "--trials", "60", "--workers", "1", "--backend", "ray",
                          "--out", str(out)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        deadline = time.time() + 120
        trials = out / "trials.jsonl"
        while time.time() < deadline and not (trials.exists() and trials.stat().st_size > 0):
            time.sleep(0.2)
        assert p.poll() is None, "the run ended before a trial was written"
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err[-2000:]
    assert "SIGTERM received" not in err and "Traceback" not in err, err[-2000:]
    assert err.replace("\r", "\n").strip().splitlines()[-1] == "aborted"
