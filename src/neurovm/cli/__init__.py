"""`neurovm ...`: the command line, the top layer (see interfaces.md).

Every command is a thin composition of library functions: the experiments are plain
functions with typed arguments; only this package imports click. Human text and progress go
to stderr; ``--json`` prints one JSON object on stdout. A user error (bad program, bad
problem file, bad flag) prints one line and exits with status 2.

Commands by module: :mod:`.problems` (solve, compare, trace, render), :mod:`.programs` (asm,
run), :mod:`.tools` (demo, bench), :mod:`.experiments` (validate, train, evaluate, explain).
"""

from __future__ import annotations

import _signal  # first: the C module, so the handler below is set before `signal` loads enum
import os
import sys


def _stopped_while_loading(signum, frame) -> None:
    """Ctrl-C while the command line loads (torch, PyBullet: a few tenths of a second), before
    :func:`main` takes the signal: "aborted", exit 130, not a traceback of the import
    (fuzz20 C1; resume31 R5: one while `import signal` loaded enum, in the first 30 ms, was a
    traceback). Nothing is written yet."""
    try:
        sys.stderr.write("aborted\n")
        sys.stderr.flush()
    except (OSError, ValueError, AttributeError):
        pass
    os._exit(130)


_INT_BEFORE = _signal.getsignal(_signal.SIGINT)
_LOADING = [s for s, plain in ((_signal.SIGINT, _signal.default_int_handler),  # a kill too
                               (_signal.SIGTERM, _signal.SIG_DFL), (_signal.SIGHUP, _signal.SIG_DFL))
            if _signal.getsignal(s) is plain]  # (solve35 X3: it was killed, 143, not 130)
for _sig in _LOADING:
    try:
        _signal.signal(_sig, _stopped_while_loading)
    except ValueError:  # (not in the main thread)
        break

import signal


def _usable_folders() -> None:
    """Before torch or matplotlib load: a deleted working folder is one line (fuzz16 B8:
    oneMKL's "Cannot load libtorch_cpu.so"); matplotlib on Agg whatever MPLBACKEND says; and
    where matplotlib cannot write its config folder (a read-only HOME) a private one under
    the temp folder, so that its two-line warning does not come before every error (fuzz16
    B6)."""
    try:
        os.getcwd()
    except FileNotFoundError:
        sys.stderr.write("neurovm: error: the current folder no longer exists: cd to another\n")
        raise SystemExit(2) from None
    if os.environ.get("MPLBACKEND"):  # every figure is drawn on Agg's canvas (no pyplot): a
        os.environ["MPLBACKEND"] = "Agg"  # stale or mistyped name would fail the import (fuzz17 A2)
    _regular_matplotlibrc()
    import logging  # a ./matplotlibrc with an unknown key: five lines before every message

    logging.getLogger("matplotlib").setLevel(logging.ERROR)  # (fuzz17 B5)
    if os.environ.get("MPLCONFIGDIR"):
        return
    home = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    try:
        if home.startswith("~"):  # no home folder (cli33 X12): not a ./~ folder made here
            raise OSError
        os.makedirs(os.path.join(home, "matplotlib"), exist_ok=True)
        if os.access(os.path.join(home, "matplotlib"), os.W_OK):
            return
    except OSError:
        pass
    import tempfile

    own = os.path.join(tempfile.gettempdir(), f"neurovm-matplotlib-{os.getuid()}")
    try:
        os.makedirs(own, mode=0o700, exist_ok=True)
        os.environ["MPLCONFIGDIR"] = own
    except OSError:
        pass  # (then matplotlib's own fallback, and its warning)


class _TolerantStderr:
    """fd 2 as a raw stream whose failed writes are dropped: with stderr full or gone
    (`2>/dev/full`, a closed log pipe) the human text is lost either way, and the exit status
    must still say what happened (0, 1 a fault, 2 bad input), not Python's 1 for the failed
    write (fuzz15 F20)."""

    def __init__(self, raw):
        self._raw = raw

    def __getattr__(self, name):
        return getattr(self._raw, name)

    def write(self, b) -> int:
        try:
            return self._raw.write(b)
        except OSError:
            return len(b)

    def flush(self) -> None:
        try:
            self._raw.flush()
        except OSError:
            pass

    def close(self) -> None:  # (fd 2 stays open: sys.__stderr__ still writes to it)
        self.flush()


def _tolerant_stderr() -> None:
    """The process's own stderr only (not a test's or CliRunner's capture), once."""
    import io

    err = sys.stderr
    if err is None or err is not sys.__stderr__ or not hasattr(err, "buffer"):
        return
    raw = getattr(err.buffer, "raw", err.buffer)  # (no BufferedWriter under python -u)
    try:
        err.flush()
    except OSError:
        pass
    tolerant = _TolerantStderr(raw)
    layer = tolerant if raw is err.buffer else io.BufferedWriter(tolerant)  # type: ignore[arg-type]
    sys.stderr = io.TextIOWrapper(layer, encoding=err.encoding, errors=err.errors,  # type: ignore[arg-type]
                                  line_buffering=err.line_buffering,
                                  write_through=err.write_through)


def _regular_matplotlibrc() -> None:
    """matplotlib reads ./matplotlibrc and $MATPLOTLIBRC at import: a FIFO there blocked
    every command that draws, and /dev/zero was read for ever (fuzz18 A3). One line."""
    env = os.environ.get("MATPLOTLIBRC")
    places = ["matplotlibrc"]
    if env:
        places += [env, os.path.join(env, "matplotlibrc")] if os.path.isdir(env) else [env]
    for p in places:
        if os.path.exists(p) and not os.path.isfile(p) and not os.path.isdir(p):
            sys.stderr.write(f"neurovm: error: {p!r}, which matplotlib would read as its rc "
                             "file, is not a regular file (a FIFO or a device): remove it "
                             "or run elsewhere\n")
            raise SystemExit(2)


def _libraries_start() -> None:
    """numpy and torch read some variables at import and fail on a bad one with a traceback
    (fuzz18 A2: TORCH_LOGS=banana, PYTORCH_JIT=banana, NUMPY_MADVISE_HUGEPAGE=banana, even
    for `run --machine rvm`). Where such variables are set, both are imported here first,
    and a failure is one line (exit 2); otherwise torch stays lazy."""
    set_ = sorted(k for k in os.environ if k.startswith(("TORCH_", "PYTORCH_", "NUMPY_")))
    if not set_:
        return
    try:
        import numpy  # noqa: F401
        import torch  # noqa: F401
    except Exception as e:  # noqa: BLE001 (whatever the library raises for its setting)
        shown = ", ".join(f"{k}={os.environ[k]!r}" for k in set_)[:300]
        why = str(e).strip().splitlines()[0][:200] if str(e).strip() else type(e).__name__
        sys.stderr.write(f"neurovm: error: numpy or torch cannot start with {shown} ({why}): "
                         "fix or unset them\n")
        raise SystemExit(2) from None


_usable_folders()
_libraries_start()

import click

from neurovm.cli import experiments, problems, programs, stops, tools
from neurovm.cli.common import block_range, emit, pending_status, say, stdout_failed
from neurovm.errors import NeurovmError, one_line, show_path
from neurovm.parallel import JobFailed

__all__ = ["block_range", "cli", "emit", "main", "say"]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="neurovm")
def cli() -> None:
    """neurovm: a neural virtual machine that runs symbolic programs as recurrent networks,
    here driving a simulated Poppy Ergo Jr arm that restacks blocks."""


def _refuse_repeated_options(command: click.Command) -> None:
    """An option that takes a value given twice is a usage error: click keeps the last one
    without a word (valid15 C3: `run --input a --input eof` dropped `a`). Flags may repeat,
    but not both halves of a --x/--no-x pair."""
    parse = command.parse_args
    names = {o: p for p in command.params if isinstance(p, click.Option)
             and not (p.is_flag or p.count) for o in p.opts}
    flags = {o for p in command.params if isinstance(p, click.Option)
             and (p.is_flag or p.count) for o in (*p.opts, *p.secondary_opts)}
    # both halves of a --x/--no-x pair (fuzz21 C5: `--physics --no-physics`, the last won)
    halves = {o: p for p in command.params if isinstance(p, click.Option) and p.secondary_opts
              for o in (*p.opts, *p.secondary_opts)}

    def parse_args(ctx: click.Context, args: list[str]) -> list[str]:
        try:
            return checked(ctx, args)
        except click.UsageError as e:  # (cli33 X4: click's parser gives "--seed requires an
            e.ctx = e.ctx or ctx  # argument" no context: "neurovm: error:", not the command)
            raise

    def checked(ctx: click.Context, args: list[str]) -> list[str]:
        seen: dict[str, str] = {}
        if any(a in ctx.help_option_names for a in args):  # help first (check15 K2)
            return parse(ctx, args)
        it = iter(args)
        for a in it:
            if a == "--":
                break
            name = a.split("=", 1)[0]
            if name in halves:
                other = seen.setdefault(halves[name].name, name)
                if other != name:
                    raise click.UsageError(f"{other} and {name}: give one", ctx=ctx)
            if name in flags or name not in names:
                continue
            if names[name].name in seen:
                first = seen[names[name].name]
                also = "" if first == name else f" (first as {first})"
                raise click.UsageError(f"{name} given twice{also}: it takes one value; give it "
                                       "once", ctx=ctx)
            seen[names[name].name] = name
            if "=" not in a:
                next(it, None)  # its value, which may look like an option
        return parse(ctx, args)

    command.parse_args = parse_args  # type: ignore[method-assign]


for _module in (problems, programs, tools, experiments):
    for _command in _module.COMMANDS:
        _refuse_repeated_options(_command)
        cli.add_command(_command)
for _sig in _LOADING:  # loaded: main() takes them
    if signal.getsignal(_sig) is _stopped_while_loading:
        signal.signal(_sig, _INT_BEFORE if _sig == signal.SIGINT else signal.SIG_DFL)


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors -> one line on stderr, exit status 2."""
    _tolerant_stderr()
    _one_torch_thread()
    _one_line_warnings()
    _terminate_as_interrupt()
    try:
        _run(argv)
    finally:
        from neurovm.parallel import shutdown_workers

        stops.cancel()
        _hold_stops()  # (fuzz20 A1: a Ctrl-C here left the pool half shut down, and hung)
        try:
            shutdown_workers()  # (a kill or a Ctrl-C in a run: its workers go with it)
        finally:
            _terminate_by_default(process=argv is None)


def _terminate_as_interrupt() -> None:
    """SIGTERM (kill, a job scheduler) stops a command as Ctrl-C does: "aborted", exit 130,
    the worker pool shut down; results already written stay whole (atomic writes)."""
    for sig in (signal.SIGTERM, signal.SIGHUP):  # (a closed terminal too: fuzz16 C6)
        if signal.getsignal(sig) is signal.SIG_DFL:
            signal.signal(sig, _stop)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _stop)


def _stop(signum, frame) -> None:
    """The first stop signal aborts the command; the ones after it are ignored, so that its
    exit (the pool shut down, the interpreter's exit handlers) is not broken off half-way:
    fuzz19 A3: Ctrl-C twice, or Ctrl-C under `timeout`, which sends it on once more, gave a
    traceback after "aborted", or a death by SIGINT in place of exit status 130. One in an
    import is raised once it is done (solve35 X1: torch's start-up swallowed it)."""
    _hold_stops()
    stops.interrupt(frame)


def _held(signum, frame) -> None:
    """A stop signal while the command stops (or its work is done and its pool shuts down):
    taken, and nothing more done; the exit goes on (but for an import that has kept the
    first one for over a second: it may never end)."""
    stops.insist()


def _hold_stops() -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) is _stop:
            signal.signal(sig, _held)


def _terminate_by_default(process: bool = False) -> None:
    """Once the command is done (its results written), SIGTERM and SIGHUP are the defaults
    again: a kill during the interpreter's exit ends it as a kill (status 143), not as a
    KeyboardInterrupt raised in some finalizer, which Python prints as a traceback and then
    exits 0. Ctrl-C: in neurovm's own ``process`` it stays taken through the exit (fuzz20
    A1: one in threading's shutdown printed a traceback), ignored, as a Python handler is
    not: the interpreter's finalization sets every signal with one back to the default,
    and a Ctrl-C after that, while torch's and the other libraries' exit code ran, killed the
    finished command (cli33 X14: `trace` died of SIGINT after its table was out, 1 try in
    2 at the right moment); in a caller's process, Python's default."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(sig) in (_stop, _held):
            signal.signal(sig, signal.SIG_DFL)
    if signal.getsignal(signal.SIGINT) in (_stop, _held):
        signal.signal(signal.SIGINT, signal.SIG_IGN if process else signal.default_int_handler)


def _run(argv: list[str] | None) -> None:
    if sys.stdout is None:  # started with fd 1 closed: every print would vanish (fuzz15 F21)
        click.echo("neurovm: error: standard output is closed: results would be lost "
                   "(redirect it, e.g. >/dev/null)", err=True)
        sys.exit(2)
    stdout = sys.stdout
    pending_status()  # (none yet: a verdict of an earlier command in this process dropped)
    try:
        cli.main(args=argv, prog_name="neurovm", standalone_mode=False)
        if stops.cancel():  # a stop kept through an import the command ended in (X1)
            raise click.exceptions.Abort
    except SystemExit:  # click's own exit 1 on a closed pipe (fuzz16 B9: `run ... | true`)
        if sys.stdout is not stdout and type(sys.stdout).__name__ == "_PacifyFlushWrapper":
            sys.exit(pending_status())  # as a BrokenPipeError below: the reader took what it
        raise  # wanted, and the command's verdict stands (cli33 X9)
    except NeurovmError as e:  # the last line of defence: still one short line
        click.echo(f"neurovm: error: {one_line(str(e))}", err=True)
        sys.exit(2)
    except click.exceptions.NoArgsIsHelpError as e:
        click.echo(e.ctx.get_help() if e.ctx else str(e), err=True)
        sys.exit(2)
    except click.UsageError as e:
        cmd = e.ctx.command_path if e.ctx else "neurovm"
        why = e.format_message()
        if why.startswith("No such command") and "Did you mean" not in why:  # (cli33 X7:
            why += " `neurovm --help` lists the commands."  # `neurovm help`, nothing more)
        click.echo(f"{one_line(cmd)}: error: {one_line(why)}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as e:
        click.echo(f"neurovm: error: {one_line(e.format_message())}", err=True)
        sys.exit(e.exit_code if e.exit_code else 2)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except BrokenPipeError:
        sys.exit(pending_status())
    except MemoryError as e:  # (fuzz16 A2: NEUROVM_MAX_BUILD_BYTES raised past the machine)
        _out_of_memory(str(e))
    except RuntimeError as e:
        if "alloc" not in str(e) or "memory" not in str(e):  # torch's allocator, else a bug
            raise
        _out_of_memory(str(e))
    except Warning as e:  # a warning raised as an error (PYTHONWARNINGS=error, -W error)
        click.echo(f"neurovm: error: {one_line(str(e))}", err=True)
        sys.exit(2)
    except OSError as e:  # a file the user named or left in a result folder: still one line
        where = f"{show_path(e.filename)}: " if e.filename is not None else stdout_failed(e)
        click.echo(f"neurovm: error: {where}{one_line(e.strerror or str(e))}", err=True)
        sys.exit(2)
    except JobFailed as e:  # a worker that kept dying (not bad input): one line, status 1
        click.echo(f"neurovm: error: {one_line(str(e))}", err=True)
        sys.exit(1)


def _out_of_memory(why: str) -> None:
    why = f" ({one_line(why, 100)})" if why.strip() else ""  # (fuzz17 B1: "out of memory ()")
    click.echo(f"neurovm: error: out of memory{why}: what the command asked for (an NVM "
               "build, a batch, a file read whole) does not fit this computer's memory "
               "(NEUROVM_MAX_BUILD_BYTES bounds a build)", err=True)
    sys.exit(2)


def _one_line_warnings() -> None:
    """neurovm's own warnings (e.g. a codec too small for its recalls) as one line each,
    ``neurovm: warning: ...``, not Python's two lines with a source line of ours; other
    libraries' warnings keep Python's format (their location helps whoever reports them)."""
    import warnings

    plain = warnings.formatwarning
    if getattr(plain, "neurovm", False):  # installed by an earlier main() in this process
        return

    def fmt(message, category, filename, lineno, line=None):
        if category.__module__.split(".")[0] == "neurovm":
            return f"neurovm: warning: {one_line(str(message))}\n"
        if category.__module__.split(".")[0] == "tqdm":  # (fuzz18 C3: TQDM_COLOUR=nonsense,
            return f"neurovm: warning: progress bar: {one_line(str(message))}\n"  # 4 lines)
        return plain(message, category, filename, lineno, line)

    fmt.neurovm = True  # type: ignore[attr-defined]
    warnings.formatwarning = fmt
    warnings.filterwarnings("once", module="tqdm")  # (one per bar otherwise)
    # fuzz28 E1: a run stopped while its worker pool had work in flight left the pool's
    # semaphores to multiprocessing's resource tracker, whose own process (started with
    # this process's -W options) cleans them up and said so in two lines after "aborted".
    quiet = "ignore::UserWarning:multiprocessing.resource_tracker"
    if quiet not in sys.warnoptions:
        sys.warnoptions.append(quiet)


def _one_torch_thread() -> None:
    # the NVM's layers are small: one thread is as fast as two and never fights other work.
    # torch is imported only by the commands that need it; it reads this at import.
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
    else:
        os.environ["OMP_NUM_THREADS"] = "1"
