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


# --------------------------------------------------------------------------- Ray


@pytest.fixture(scope="module")
def ray_address():
    """One small Ray cluster of this machine for the module's Ray tests (its start-up is
    the slow part); ``address="local"``: a new one, even beside a cluster of `ray start`."""
    import ray

    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


def _divide(a, b):
    return a / b


def test_x1_a_failed_ray_job_says_what_a_local_one_says(ray_address):
    """ray33 X1: on Ray a job's exception came wrapped in RayTaskError, whose message is
    Ray's traceback in colour: a refused input (a joint command of diverged weights: the
    command's one line) was five lines with ANSI codes, and a trial record's error differed
    from the local backend's."""
    from neurovm.parallel import JobFailed, check_backend

    def divide(a, b):  # (nested: Ray pickles it by value, as the tests folder is no package)
        return a / b

    [(_, local)] = run_jobs(_divide, [(1, 0)], workers=1)
    [(_, on_ray)] = run_jobs(divide, [(1, 0)], backend="ray", address=ray_address)
    assert isinstance(on_ray, JobFailed) and not on_ray.bad_input
    assert str(on_ray) == str(local) == "job 0: ZeroDivisionError: division by zero"
    [(_, refused)] = run_jobs(check_backend, [("nope",)], backend="ray", address=ray_address)
    assert isinstance(refused, JobFailed) and refused.bad_input
    assert str(refused) == "--backend 'nope': choose local or ray"


def test_x2_ray_messages_stay_off_stdout(ray_address, capfd):
    """ray33 X2: a Ray worker that died (kill -9, a crash) made the driver print
    "(raylet) A worker died or was killed ..." on stdout, where `--json` writes its object
    (`validate --json` no longer parsed); those messages go to stderr."""
    from neurovm.parallel import JobFailed, start_backend

    def die():
        os._exit(1)

    start_backend("ray", ray_address)
    capfd.readouterr()
    [(_, res)] = run_jobs(die, [()], backend="ray", address=ray_address, retries=0)
    assert isinstance(res, JobFailed) and "died" in str(res)
    out = err = ""
    deadline = time.time() + 20
    while "(raylet)" not in out + err and time.time() < deadline:
        time.sleep(0.2)
        got = capfd.readouterr()
        out, err = out + got.out, err + got.err
    assert "(raylet)" not in out, out[-500:]
    assert "(raylet)" in err  # (the message came, on stderr)


@pytest.mark.parametrize(("address", "needle"), [
    ("foo:bar", "Unable to parse port number"),
    ("", "is empty"),
    ("  ", "is empty"),
])
def test_x3_x4_a_bad_address_is_one_line(tmp_path, address, needle):
    """ray33 X3: Ray's INFO line "Connecting to existing Ray cluster at address: foo:bar..."
    came before the one-line error (two lines); X4: an empty --address said it could not
    start "a local Ray" (ValueError: 'Invalid address format: ')."""
    from clihelp import assert_one_line_error, run_subprocess

    out = tmp_path / "o"
    r = run_subprocess("validate", "--blocks", "3", "--trials", "1", "--backend", "ray",
                       "--address", address, "--out", str(out), timeout=100)
    assert_one_line_error(r.returncode, r.stderr, needle)
    assert not out.exists()


def test_x4_an_address_that_is_not_text_is_a_type_error():
    from neurovm.parallel import start_backend

    for bad in (5, b"127.0.0.1:6379", ["a:1"]):
        with pytest.raises(TypeError, match="address must be"):
            list(run_jobs(abs, [(1,)], backend="ray", address=bad))
        with pytest.raises(TypeError, match="address must be"):
            start_backend("ray", bad)


def test_x5_worker_counts_of_public_calls_are_checked_before_any_work(tmp_path):
    """ray33 X5: the Python API took a million workers (a process per job in flight, where
    --workers stops at 256), refused numpy's 2 as "not at least 1", and run_survey and
    evaluate checked the count only in the physics' first call: the survey's folder was
    made and left started, evaluate had loaded and run the compiled weights."""
    import numpy as np

    from neurovm.errors import NeurovmError
    from neurovm.experiments.evaluate import evaluate
    from neurovm.experiments.survey import SurveyConfig, run_survey
    from neurovm.experiments.validate import run_validation

    with pytest.raises(ValueError, match="at most 256"):
        list(run_jobs(abs, [(1,)], workers=10**6))
    assert list(run_jobs(abs, [(-3,)], workers=np.int64(1))) == [(0, 3)]
    for bad in (0, 1000, "2"):
        out = tmp_path / f"survey{bad}"
        with pytest.raises(ValueError, match="workers must be a count"):
            run_survey(out, SurveyConfig(problems=1, blocks=(3,)), workers=bad)
        assert not out.exists()
        with pytest.raises(ValueError, match="workers must be a count"):
            evaluate(tmp_path / "no-such-checkpoint.pt", 1, workers=bad)
    with pytest.raises(NeurovmError, match="--backend 'x'"):
        evaluate(tmp_path / "no-such-checkpoint.pt", 1, backend="x")
    out = tmp_path / "validate"
    with pytest.raises(NeurovmError, match="--workers must be at most 256"):
        run_validation(out, [3], 1, workers=1000)
    assert not out.exists()


def test_x7_run_jobs_checks_its_retries_and_function_first():
    """ray33 X7: retries=None (or "2") failed with a bare "'>' not supported" TypeError
    at a worker's first death, the run under way; a function that is not callable gave
    every job a JobFailed instead of one TypeError."""
    for bad in (None, "2", 1.5):
        with pytest.raises(TypeError, match="retries must be an integer"):
            list(run_jobs(abs, [(1,)], workers=1, retries=bad))
    with pytest.raises(ValueError, match="retries must be at least 0"):
        list(run_jobs(abs, [(1,)], workers=1, retries=-1))
    with pytest.raises(TypeError, match="fn must be a function"):
        list(run_jobs(5, [(1,)], workers=1))


def test_x8_workers_on_ray_is_the_jobs_in_flight(ray_address):
    """ray33 X8: `--workers W --backend ray` is "jobs in flight on Ray" (--help), but
    2 W were in flight, and as many ran at once on a cluster with the CPUs: --workers 1
    ran two trials at a time. Counted here as the jobs taken before the first result."""
    taken = []

    def jobs():
        for i in range(4):
            taken.append(i)
            yield (i,)

    def triple(i):
        return 3 * i

    results = run_jobs(triple, jobs(), workers=1, backend="ray", address=ray_address)
    assert next(results) == (0, 0)
    assert taken == [0]
    assert sorted(results) == [(1, 3), (2, 6), (3, 9)]


def test_x5_the_default_worker_count_is_one_the_checks_take(monkeypatch):
    """ray33 X5 follow-up: with the count checked against 256, a machine of more cores
    must still get a default (one worker per core, up to 256) that the checks take."""
    from neurovm.parallel import checked_workers, default_workers

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(1000)), raising=False)
    assert default_workers() == 256 == checked_workers(default_workers())
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)  # (cli33 X5: else the count)
    monkeypatch.setattr(os, "cpu_count", lambda: 1000)
    assert default_workers() == 256 == checked_workers(default_workers())
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert default_workers() == 1


def test_x9_an_address_where_nothing_listens_is_refused_at_once(tmp_path):
    """ray33 X9: `--address 127.0.0.1:PORT` with nothing listening kept ray.init in its
    C++ connection retries for over 13 minutes (README: "over 2 minutes"), deaf to Ctrl-C
    and SIGTERM; a TCP connection tried first refuses it in one line, in seconds."""
    import socket

    from clihelp import assert_one_line_error, run_subprocess

    with socket.socket() as held:  # bound, never listening: connections are refused
        held.bind(("127.0.0.1", 0))
        port = held.getsockname()[1]
        out = tmp_path / "o"
        t0 = time.time()
        r = run_subprocess("validate", "--blocks", "3", "--trials", "1", "--backend", "ray",
                           "--address", f"127.0.0.1:{port}", "--out", str(out), timeout=90)
    assert_one_line_error(r.returncode, r.stderr, "cannot reach the cluster", "refused")
    assert time.time() - t0 < 60 and not out.exists()


def test_x9_a_ray_address_variable_where_nothing_listens_is_refused_too(tmp_path):
    """ray33 X9: without --address, ray.init connects to RAY_ADDRESS: the same retries."""
    import socket
    import subprocess
    import sys

    from clihelp import assert_one_line_error

    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        env = {**os.environ, "RAY_ADDRESS": f"127.0.0.1:{held.getsockname()[1]}"}
        out = tmp_path / "o"
        r = subprocess.run([sys.executable, "-m", "neurovm.cli", "validate", "--blocks", "3",
                            "--trials", "1", "--backend", "ray", "--out", str(out)],
                           capture_output=True, text=True, timeout=60, env=env, check=False)
    assert_one_line_error(r.returncode, r.stderr, "(RAY_ADDRESS)", "refused")
    assert not out.exists()


def _die():
    os._exit(1)


def test_x10_a_job_whose_worker_keeps_dying_reads_the_same_on_ray(ray_address):
    """ray33 X10: a job whose Ray worker died more than `retries` times was "job 0:
    WorkerCrashedError: The worker died unexpectedly while executing this task. Check
    python-core-worker-*.log files ...", locally "job 0: worker died 1 times": the
    failed trial's record depended on where it ran."""

    def die():
        os._exit(1)

    [(_, local)] = run_jobs(_die, [()], workers=2, retries=0)
    [(_, on_ray)] = run_jobs(die, [()], backend="ray", address=ray_address, retries=0)
    assert str(on_ray) == str(local) == "job 0: worker died 1 times"
    parallel.shutdown_workers()


def test_x11_a_survey_job_that_crashed_is_not_called_bad_input(tmp_path, monkeypatch):
    """ray33 X11: a survey problem whose job crashed (its worker kept dying, or it raised
    something not a NeurovmError) was raised as a NeurovmError, exit status 2 (bad input);
    train and evaluate report a crash as JobFailed, exit 1 ("a worker that kept dying")."""
    from neurovm.errors import NeurovmError
    from neurovm.experiments import survey
    from neurovm.parallel import JobFailed

    def crash(*args):
        raise RuntimeError("segfault-like")

    def refuse(*args):
        raise NeurovmError("a joint target must lie within +-6.28 rad")

    monkeypatch.setattr(survey, "survey_episodes", crash)
    with pytest.raises(JobFailed, match="survey problem 0: job 0: RuntimeError") as e:
        survey.run_survey(tmp_path / "a", survey.SurveyConfig(problems=1, blocks=(3,)),
                          workers=1)
    assert not isinstance(e.value, NeurovmError)
    monkeypatch.setattr(survey, "survey_episodes", refuse)
    with pytest.raises(NeurovmError, match="survey problem 0: a joint target"):
        survey.run_survey(tmp_path / "b", survey.SurveyConfig(problems=1, blocks=(3,)),
                          workers=1)


def test_x12_a_job_that_is_not_arguments_is_a_type_error_on_one_worker_too():
    """ray33 X12: run_jobs(abs, [1, 2]) raised TypeError on 2 workers (and on Ray) but gave
    each job a JobFailed on one worker, where it ran in this process."""
    for workers in (1, 2):
        with pytest.raises(TypeError, match="not iterable"):
            list(run_jobs(abs, [1, 2], workers=workers))
    assert list(run_jobs(abs, [[-2]], workers=1)) == [(0, 2)]
    parallel.shutdown_workers()
