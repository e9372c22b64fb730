"""Run many independent jobs (physics episodes, trials) in parallel.

``backend="local"`` (the default) uses worker processes of this machine, started with the
``spawn`` method (PyBullet clients and torch state must not be inherited through fork); a
worker that dies takes only its own job down with it: the pool is rebuilt and every job that
had not finished is run again, up to ``retries`` times. ``backend="ray"`` sends the jobs to a
Ray cluster (``address``; None starts a local Ray instance), the engine people use when one
machine is not enough. Both call the same top-level function on the same arguments, so the
numbers are the same for the same seed.

Job functions keep per-process state (a PyBullet world, a compiled NVM) in module globals
of their own module, created on first use inside the worker.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import numbers
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from neurovm.errors import NeurovmError

BACKENDS = ("local", "ray")


class JobFailed(Exception):
    """A job that kept failing (its worker died ``retries + 1`` times, or it raised).
    ``bad_input``: it raised a NeurovmError (the job's input was refused, e.g. a joint
    command of diverged weights), not a crash."""

    def __init__(self, message: str, bad_input: bool = False):
        super().__init__(message)
        self.bad_input = bad_input


def _failed(i: int, e: BaseException) -> JobFailed:
    """A refused input says what it said (a user's line); a crash names the job and the
    exception's type."""
    if isinstance(e, NeurovmError):
        return JobFailed(str(e), True)
    return JobFailed(f"job {i}: {type(e).__name__}: {e}")


def default_workers() -> int:
    """One worker per CPU this process may run on (cli33 X5: its affinity under taskset or a
    cpuset, not the host's count), at most ``limits.MAX_WORKERS`` (what checked_workers takes)."""
    from neurovm.limits import MAX_WORKERS
    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # (no affinity call on macOS and Windows)
        usable = os.cpu_count() or 1
    return min(MAX_WORKERS, max(1, usable))


def checked_workers(workers: object) -> int | None:
    """None (the default) or a count 1..``limits.MAX_WORKERS`` (numpy's too), else a
    ValueError (fuzz23 A2: -1 ran nothing; ray33 X5: 10**6 was taken, numpy's 2 refused)."""
    from neurovm.limits import MAX_WORKERS

    if workers is None:
        return None
    if isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or not (
            1 <= workers <= MAX_WORKERS):
        raise ValueError(f"workers must be a count of at least 1 and at most {MAX_WORKERS} "
                         f"(None: the default), got {workers!r:.40}")
    return int(workers)


def check_backend(backend: str) -> None:
    """``backend`` is one of :data:`BACKENDS` and, for ``ray``, Ray imports; else a one-line
    NeurovmError saying how to install it."""
    from neurovm.errors import NeurovmError, show

    if backend == "local":
        return
    if backend != "ray":
        raise NeurovmError(f"--backend {show(backend)}: choose local or ray")
    try:
        import ray  # noqa: F401
    except ImportError:
        raise NeurovmError("--backend ray needs Ray, which is not installed: "
                           "pip install 'neurovm[ray]' (or pip install ray)") from None
    except Exception as e:  # noqa: BLE001 - a broken Ray install is the user's environment
        raise NeurovmError(f"--backend ray: Ray is installed but cannot be imported "
                           f"({type(e).__name__}: {show(str(e), 120)}); reinstall it") from None


def _init_worker() -> None:
    """First thing in every worker: Ctrl-C is the parent's to handle (a worker importing
    torch when it comes would print its own traceback), and a worker whose parent died
    (SIGKILL) exits within a second instead of idling on forever."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="neurovm-parent-watch").start()
    import torch

    torch.set_num_threads(1)


def shutdown_workers() -> None:
    """Stop this process's worker pool now (the command line's exit path, normal or
    aborted): its processes are terminated, not joined at interpreter exit."""
    global _POOL
    if _POOL is None:
        return
    ex = _POOL[1]
    _POOL = None
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        proc.terminate()
    ex.shutdown(wait=False, cancel_futures=True)


def run_jobs(
    fn: Callable[..., Any],
    jobs: Iterable[tuple],
    *,
    workers: int | None = None,
    backend: str = "local",
    address: str | None = None,
    retries: int = 2,
) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, fn(*job))`` for every job as it completes (in completion order).

    A job whose function raised, or whose worker died more than ``retries`` times, yields
    ``(index, JobFailed(...))`` instead of stopping the whole run.

    ``jobs`` is consumed lazily: at most :data:`IN_FLIGHT` jobs per worker (on Ray: per
    cluster CPU, or ``workers`` jobs, so many running at once) are taken from it before
    their results come back, so a run of any length (a generator of a trillion
    trials) holds only a bounded number of jobs in memory.
    """
    check_address(backend, address)
    workers = checked_workers(workers)
    # (ray33 X7: retries=None failed at a worker's first death; fn=5 a JobFailed per job)
    if isinstance(retries, bool) or not isinstance(retries, numbers.Integral):
        raise TypeError(f"retries must be an integer, got {retries!r:.40}")
    if retries < 0:
        raise ValueError(f"retries must be at least 0, got {retries}")
    if not callable(fn):
        raise TypeError(f"fn must be a function of the jobs' arguments, got {fn!r:.40}")
    if backend == "ray":
        yield from _run_ray(fn, iter(jobs), address, retries, workers)
        return
    if backend != "local":
        raise ValueError(f"unknown backend {backend!r}")
    workers = workers or default_workers()
    if workers == 1:
        for i, job in enumerate(jobs):
            job = tuple(job)  # (ray33 X12: not arguments: a TypeError, as on 2 workers, Ray)
            try:
                yield i, fn(*job)
            except Exception as e:  # noqa: BLE001 - reported per job
                yield i, _failed(i, e)
        return
    source = enumerate(jobs)
    pending: dict[int, tuple] = {}  # taken from ``jobs``, no result yet (bounded)
    deaths: dict[int, int] = {}
    exhausted = False

    def refill() -> None:
        nonlocal exhausted
        while not exhausted and len(pending) < IN_FLIGHT * workers:
            try:
                i, job = next(source)
            except StopIteration:
                exhausted = True
                return
            pending[i] = tuple(job)
            deaths[i] = 0

    refill()
    while pending:
        futs = {_submit(workers, fn, job): i for i, job in pending.items()}
        broken = False
        while futs:
            done, _ = wait(futs, return_when=FIRST_COMPLETED)
            for f in done:
                i = futs.pop(f)
                try:
                    res = f.result()
                except BrokenProcessPool:
                    broken = True
                    deaths[i] += 1
                    if deaths[i] > retries:
                        pending.pop(i)
                        yield i, JobFailed(f"job {i}: worker died {deaths.pop(i)} times")
                    continue
                except Exception as e:  # noqa: BLE001
                    pending.pop(i)
                    deaths.pop(i)
                    yield i, _failed(i, e)
                    continue
                pending.pop(i)
                deaths.pop(i)
                yield i, res
            if broken:
                break  # rebuild the pool; unfinished jobs run again
            # keep every worker busy: submit as many new jobs as finished
            before = set(pending)
            refill()
            for j in pending.keys() - before:
                futs[_submit(workers, fn, pending[j])] = j
        if broken:
            _discard_pool()
        refill()


#: Jobs per worker taken from the job iterator ahead of their results.
IN_FLIGHT = 2



# One pool per process, kept between calls: workers keep their per-process state (a PyBullet
# world, imported torch) from one call to the next, e.g. across training iterations.
_POOL: tuple[int, ProcessPoolExecutor] | None = None


def _pool(workers: int) -> ProcessPoolExecutor:
    global _POOL
    if _POOL is None or _POOL[0] != workers:
        _discard_pool()
        ex = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"),
                                 initializer=_init_worker)
        _POOL = (workers, ex)
    return _POOL[1]


def _submit(workers: int, fn: Callable[..., Any], job: tuple):
    """``fn(*job)`` on the pool, replaced first if it broke while it idled (ray33 X6: a worker
    killed between two calls made the next ``submit`` raise BrokenProcessPool)."""
    try:
        return _pool(workers).submit(fn, *job)
    except BrokenProcessPool:
        _discard_pool()
        return _pool(workers).submit(fn, *job)


def _discard_pool() -> None:
    global _POOL
    if _POOL is not None:
        _POOL[1].shutdown(wait=False, cancel_futures=True)
        _POOL = None


def check_address(backend: str, address: str | None) -> None:
    """An ``address`` names a Ray cluster: given with another backend it would be ignored,
    so it is refused (a one-line NeurovmError); so is an empty one (ray33 X4: "cannot start
    a local Ray"); one that is not text is a TypeError."""
    from neurovm.errors import NeurovmError, show

    if address is not None and not isinstance(address, str):
        raise TypeError(f"address must be a Ray cluster's address (text) or None, got "
                        f"{show(address)}")
    if address is not None and backend != "ray":
        raise NeurovmError("--address names a Ray cluster: it needs --backend ray")
    if address is not None and not address.strip():
        raise NeurovmError(f"--address {show(address)} is empty: give the HOST:PORT that "
                           "`ray start --head` prints, or leave it out for a local Ray")


def start_backend(backend: str, address: str | None = None) -> None:
    """Reach the backend before a command writes its first file: for ``ray``, connect to
    the cluster at ``address`` (None: start a local Ray), a one-line NeurovmError when it
    cannot be reached, so a wrong address leaves no result files behind; ``local`` starts
    its workers with the first jobs."""
    check_backend(backend)
    check_address(backend, address)
    if backend != "ray":
        return
    import ray

    # (ray33 X9: without --address, ray.init reads RAY_ADDRESS: the same retries)
    target = address if address is not None else os.environ.get("RAY_ADDRESS") or None
    if target is not None and not ray.is_initialized():
        _check_reachable(target, "" if address is not None else " (RAY_ADDRESS)")

    from neurovm.errors import NeurovmError, show
    if not ray.is_initialized():
        import signal

        # (fuzz26 A6: ray.init put its own fatal-signal handler over the command's: SIGTERM
        # printed a C++ stack dump and exited 15, not "aborted" and 130; the command's back)
        held = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGHUP)}
        try:
            # (ray33 X3: INFO "Connecting to existing Ray cluster..." before the error line)
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     logging_level=logging.WARNING,
                     runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
        except Exception as e:  # noqa: BLE001 - Ray raises bare Exceptions for bad addresses
            where = f"the cluster at {show(address)}" if address else "a local Ray"
            raise NeurovmError(f"--backend ray: cannot start or reach {where}: "
                               f"{type(e).__name__}: {show(str(e), 160)}") from None
        finally:
            for sig, handler in held.items():
                if handler is not None:
                    with contextlib.suppress(ValueError):  # (not the main thread)
                        signal.signal(sig, handler)
    _ray_messages_to_stderr()


#: Seconds a TCP connection to ``--address`` may take before the cluster is called unreachable.
CONNECT_TIMEOUT = 10.0


def _check_reachable(address: str, source: str = "") -> None:
    """(ray33 X9: nothing listening there kept ray.init retrying in C++ for 13+ minutes, deaf
    to Ctrl-C) a TCP connection to ``HOST:PORT`` first; other forms are left to Ray."""
    import socket

    from neurovm.errors import NeurovmError, show

    host, sep, port = address.strip().rpartition(":")
    host = host.strip("[]")  # ([::1]:6379)
    if not sep or not host or "/" in host or not port.isdigit() or not 0 < int(port) < 65536:
        return
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT).close()
    except OSError as e:
        why = "no answer" if isinstance(e, TimeoutError) else (e.strerror or type(e).__name__)
        raise NeurovmError(f"--backend ray: cannot reach the cluster at {show(address)}"
                           f"{source}: "
                           f"{why} (the address `ray start --head` prints)") from None


def _ray_messages_to_stderr() -> None:
    """(ray33 X2) Ray's pushed messages (``(raylet) A worker died ...``) went to stdout,
    into ``--json``'s object: they go to stderr."""
    from ray._private import worker as ray_worker

    original = getattr(ray_worker, "print_to_stdstream", None)
    if original is None or getattr(original, "neurovm_stderr", False):
        return

    def to_stderr(data, *args, **kwargs):
        return original({**data, "is_err": True}, *args, **kwargs)

    to_stderr.neurovm_stderr = True
    ray_worker.print_to_stdstream = to_stderr


def _run_ray(fn, jobs, address, retries, workers=None) -> Iterator[tuple[int, Any]]:
    import ray

    start_backend("ray", address)
    remote = ray.remote(max_retries=retries, num_cpus=1)(fn)
    # --workers: the jobs in flight (ray33 X8: 2 W ran at once); else IN_FLIGHT per CPU
    limit = workers or IN_FLIGHT * max(1, int(ray.cluster_resources().get("CPU", 1)))
    source = enumerate(jobs)
    refs: dict[Any, int] = {}
    exhausted = False
    while True:
        while not exhausted and len(refs) < limit:
            try:
                i, job = next(source)
            except StopIteration:
                exhausted = True
                break
            refs[remote.remote(*job)] = i
        if not refs:
            return
        done, _ = ray.wait(list(refs), num_returns=1)
        for r in done:
            i = refs.pop(r)
            try:
                res = ray.get(r)
            except ray.exceptions.WorkerCrashedError:
                # (ray33 X10: "WorkerCrashedError: The worker died ...": as locally now)
                res = JobFailed(f"job {i}: worker died {retries + 1} times")
            except ray.exceptions.RayTaskError as e:
                # (ray33 X1: its message was Ray's traceback in colour) the job's own
                cause = getattr(e, "cause", None)
                res = _failed(i, cause if isinstance(cause, Exception) else e)
            except Exception as e:  # noqa: BLE001
                res = _failed(i, e)
            yield i, res


class TrackedJobs:
    """Jobs generated lazily, of known number, each remembered only while it runs.

    Iterating (as :func:`run_jobs` does) generates the jobs one by one; :meth:`done` hands
    back job ``j`` when its result arrives and forgets it, so memory stays bounded by the
    jobs in flight whatever ``total`` is. ``len()`` is ``total`` (for a progress bar).
    """

    def __init__(self, jobs: Iterable[tuple], total: int) -> None:
        self._jobs = jobs
        self.total = total
        self._running: dict[int, tuple] = {}

    def __iter__(self) -> Iterator[tuple]:
        for j, job in enumerate(self._jobs):
            self._running[j] = job
            yield job

    def __len__(self) -> int:
        return self.total

    def __bool__(self) -> bool:
        return self.total > 0

    def done(self, j: int) -> tuple:
        """Job ``j`` (whose result has come), forgotten from now on."""
        return self._running.pop(j)
