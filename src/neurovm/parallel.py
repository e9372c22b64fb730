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

import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

BACKENDS = ("local", "ray")


class JobFailed(Exception):
    """A job that kept failing (its worker died ``retries + 1`` times, or it raised)."""


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def _init_worker() -> None:
    import torch

    torch.set_num_threads(1)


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
    """
    jobs = list(jobs)
    if backend == "ray":
        yield from _run_ray(fn, jobs, address, retries)
        return
    if backend != "local":
        raise ValueError(f"unknown backend {backend!r}")
    workers = workers or default_workers()
    if workers == 1:
        for i, job in enumerate(jobs):
            try:
                yield i, fn(*job)
            except Exception as e:  # noqa: BLE001 - reported per job
                yield i, JobFailed(f"job {i}: {type(e).__name__}: {e}")
        return
    pending = dict(enumerate(jobs))
    deaths = {i: 0 for i in pending}
    while pending:
        ex = _pool(workers)
        futs = {ex.submit(fn, *job): i for i, job in pending.items()}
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
                        yield i, JobFailed(f"job {i}: worker died {deaths[i]} times")
                    continue
                except Exception as e:  # noqa: BLE001
                    pending.pop(i)
                    yield i, JobFailed(f"job {i}: {type(e).__name__}: {e}")
                    continue
                pending.pop(i)
                yield i, res
            if broken:
                break  # rebuild the pool; unfinished jobs run again
        if broken:
            _discard_pool()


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


def _discard_pool() -> None:
    global _POOL
    if _POOL is not None:
        _POOL[1].shutdown(wait=False, cancel_futures=True)
        _POOL = None


def _run_ray(fn, jobs, address, retries) -> Iterator[tuple[int, Any]]:
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the environment
        from neurovm.errors import NeurovmError

        raise NeurovmError("--backend ray needs Ray: pip install 'neurovm[ray]'") from e
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}})
    remote = ray.remote(max_retries=retries, num_cpus=1)(fn)
    refs = {remote.remote(*job): i for i, job in enumerate(jobs)}
    while refs:
        done, _ = ray.wait(list(refs), num_returns=1)
        for r in done:
            i = refs.pop(r)
            try:
                yield i, ray.get(r)
            except Exception as e:  # noqa: BLE001
                yield i, JobFailed(f"job {i}: {type(e).__name__}: {e}")
