"""What every command shares: output helpers, option parsers, and options built from a config.

Human text and progress go to stderr (:func:`say`); ``--json`` prints one JSON object on
stdout (:func:`emit`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import sys
import types
import typing
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import click

from neurovm import limits
from neurovm.cli.params import DEVICE, SEED, SEED_HELP, FiniteFloat, NoiseKind, bounded_int
from neurovm.errors import NeurovmError, show, show_path

MACHINE = click.Choice(["rvm", "nvm"])
SIM = click.Choice(["none", "pybullet"])
DTYPE = click.Choice(["float32", "float64"])


def say(msg: str = "") -> None:
    click.echo(msg, err=True)


@contextlib.contextmanager
def progress_bar(unit: str, desc: str, *, per_call: int | None = None
                 ) -> Iterator[Callable[[int, int], None]]:
    """A tqdm bar on stderr for a long run's ``progress(n, total)`` callback, opened at its
    first call (so a run with nothing to do draws none) and closed on exit. The bar advances
    by ``n``, or by ``per_call`` on every call when given."""
    from tqdm import tqdm

    _check_tqdm_settings(tqdm, unit=unit, desc=desc, dynamic_ncols=True)
    bar = None

    def progress(n: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, file=sys.stderr, unit=unit, desc=desc, dynamic_ncols=True)
        bar.update(n if per_call is None else per_call)

    try:
        yield progress
    finally:
        if bar is not None:
            bar.close()


def _check_tqdm_settings(tqdm, **kw) -> None:
    """tqdm takes its defaults from TQDM_* variables and keeps a value it cannot convert as
    text, which fails at the bar's first update: after a run's first record (fuzz17 A3:
    TQDM_MININTERVAL=banana, a traceback and a stale summary). Tried before any work, and
    any failure of the trial bar is one line (fuzz18 A1: TQDM_ASCII=x, TQDM_BAR_FORMAT)."""
    import gc
    import io

    failure = None
    hook = sys.unraisablehook  # (a bar its __init__ gave up on complains from __del__)
    sys.unraisablehook = lambda _: None
    try:
        with tqdm(total=3, file=io.StringIO(), **kw) as trial:
            trial.update(1)
            trial.update(2)
    except Exception as e:  # noqa: BLE001 (whatever a setting makes tqdm raise)
        failure = f"{type(e).__name__}: {e}"
    finally:
        gc.collect()
        sys.unraisablehook = hook
    if failure is None:
        return
    names = ", ".join(f"{k}={v!r}" for k, v in sorted(os.environ.items()) if k.startswith("TQDM_"))
    raise NeurovmError(f"the progress bar (tqdm) cannot use {names or 'the TQDM_* settings'} "
                       f"({failure}): fix or unset them")


_VERDICT = {"status": 0}


def verdict(failed: bool) -> None:
    """Set before a command prints: it will end with exit status 1 (``failed``: the machines
    part, a run that did not halt) once its output is out. A reader that closes the pipe
    early (``| head -1``, ``| true``) ends the command at its next write; the status is still
    this one, not 0 (cli33 X9: `run` of a faulting program, or `compare --json` of parting
    machines, piped into `true` exited 0)."""
    _VERDICT["status"] = 1 if failed else 0


def pending_status() -> int:
    """The exit status :func:`verdict` set (0 if none), read once: the next command starts
    from 0."""
    status, _VERDICT["status"] = _VERDICT["status"], 0
    return status


def results_written() -> None:
    """The command's results are all written: a stop signal from here on is taken and
    nothing more, and the command ends as it would have (README "stopping a run"; resume31
    R4: a Ctrl-C while validate, train or survey printed its summary said "aborted", exit
    130, its --json never printed). Outside neurovm's own handlers nothing changes."""
    from neurovm.cli import _hold_stops, stops

    _hold_stops()
    stops.cancel()  # (one kept through an import: solve35 X1)


def emit(obj: dict) -> None:
    """``obj`` as one line of strict JSON on stdout: a NaN or an infinity is null (JSON has
    neither; fuzz16 A1 printed ``Infinity``)."""
    try:
        text = json.dumps(obj, default=_jsonable, allow_nan=False)
    except ValueError:
        text = json.dumps(_nulls(json.loads(json.dumps(obj, default=_jsonable))), allow_nan=False)
    click.echo(text)


def _nulls(x):
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, list):
        return [_nulls(v) for v in x]
    return {k: _nulls(v) for k, v in x.items()} if isinstance(x, dict) else x


def _jsonable(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(type(x).__name__)


def block_range(text: str, option: str = "--blocks", top: int = limits.MAX_BLOCKS,
                bottom: int = 2) -> list[int]:
    """'3-7' -> [3, 4, 5, 6, 7]; '5' -> [5]; '3,5' -> [3, 5]; every count in bottom..top."""
    out: set[int] = set()
    bad = NeurovmError(f"{option}: expected a count or a range like 3-7, got {show(text)}")
    if not isinstance(text, str):
        raise bad
    if len(text) > 200:  # (fuzz17 C2: a long list of counts was "expected a count")
        raise NeurovmError(f"{option}: too long (at most 200 characters), got {show(text)}")
    for part in text.split(","):
        ends = part.split("-", 1) if "-" in part.strip()[1:] else [part]
        nums = []
        for e in ends:
            e = e.strip()
            if not e.isdigit() or not e.isascii() or len(e) > 6:
                if len(ends) == 1 and e.lstrip("-").isdigit() and e.startswith("-"):  # (-3)
                    raise NeurovmError(f"{option}: block counts must be >= {bottom}, "
                                       f"got {show(text)}")
                raise bad
            nums.append(int(e))
        lo, hi = nums[0], nums[-1]
        if lo > hi:
            raise bad
        if lo < bottom:
            raise NeurovmError(f"{option}: block counts must be >= {bottom}, got {show(text)}")
        if hi > top:
            raise NeurovmError(f"{option}: block counts must be at most {top}, got {show(text)}")
        if twice := out.intersection(range(lo, hi + 1)):  # (fuzz28 E2: 2,2 was taken as 2)
            raise NeurovmError(f"{option}: block count {min(twice)} given twice, got {show(text)}")
        out.update(range(lo, hi + 1))
    return sorted(out)


def name_list(option: str) -> Callable[[str | None], tuple[str, ...]]:
    """A parser for comma-separated names (``--trainable above,ik``); None (the option not
    given): the default, ``()``. An empty value or an empty name (``ik,``) is refused."""

    def parse(text: str | None) -> tuple[str, ...]:
        if text is None:
            return ()
        names = tuple(n.strip() for n in text.split(","))
        if not any(names):
            raise NeurovmError(f"{option}: name at least one")
        if not all(names):
            raise NeurovmError(f"{option}: an empty name in {show(text)}")
        return names

    return parse


def check_video_path(path: str) -> None:
    """``--record PATH``: a .gif or .mp4 file the episode can be written to, checked before
    the episode runs (a one-line NeurovmError, not a refusal after the work)."""
    from neurovm.out_paths import check_out_file
    from neurovm.sim.render import VIDEO_SUFFIXES, video_backend

    video_backend(check_out_file(path, VIDEO_SUFFIXES, "--record"), f"--record {path}")


def file_argument(what: str) -> Callable:
    """A click callback for a file argument (a program, a problem, a checkpoint): ``-``, which
    Unix tools read as standard input, is refused in one line saying so, not "-: no such
    file" (cli33 X2); a file named ``-`` in the current folder is still read."""

    def check(ctx, param, value):
        if value == "-" and not os.path.lexists(value):
            pipe = "" if what == "checkpoint" else ", or /dev/stdin to read a pipe"
            raise click.BadParameter(f"'-' (standard input) is not read as a {what} file: give "
                                     f"its file name{pipe}", ctx, param)
        return value

    return check


def not_the_input(out: str, given: str, option: str) -> None:
    """An output that is the input file itself (the same file: a name, a link) would replace
    the user's problem (fuzz18 B2: `render p.png --out p.png`): one line, before the work."""
    try:
        same = os.path.exists(out) and os.path.samefile(out, given)
    except OSError:
        same = False
    if same:
        raise NeurovmError(f"{option} {show_path(out)} is the problem file itself: it would be "
                           "replaced; write elsewhere")


def seed_option(f):
    # every command takes --seed (interfaces.md); deterministic commands simply ignore it
    return click.option("--seed", type=SEED, default=0, show_default=True, help=SEED_HELP)(f)


def json_option(f):
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")(f)


def nvm_options(f):
    f = click.option("--dtype", type=DTYPE, default="float32", show_default=True,
                     help="NVM floating-point precision.")(f)
    f = click.option("--device", type=DEVICE, default="cpu", show_default=True,
                     help="torch device for the NVM (e.g. cuda).")(f)
    return f


# --------------------------------------------------------------------------- config -> options


def _click_type(hint: Any, meta: dict) -> tuple[Any, bool]:
    """The click type of a field's annotation and bounds (``min``, ``max``, ``above``: an
    open lower bound), and whether None is allowed."""
    optional = False
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        optional, hint = True, args[0]
    if "choices" in meta:
        if set(meta["choices"]) == set(NoiseKind.KINDS):  # train --noise (world35 X4)
            return NoiseKind(list(meta["choices"])), optional
        return click.Choice(list(meta["choices"])), optional
    if hint is int:
        return bounded_int(meta.get("min"), meta.get("max"), meta.get("why", "")), optional
    if hint is float:
        if "above" in meta:
            return FiniteFloat(meta["above"], meta["max"], lo_open=True,
                               unit=meta.get("unit", "")), optional
        return FiniteFloat(meta.get("min", -math.inf), meta.get("max", math.inf),
                           unit=meta.get("unit", ""), why=meta.get("why", "")), optional
    return str, optional  # text, parsed by the command (tuples: ranges, name lists)


def config_options(cls: type, text: dict[str, Callable[[Any], str]] | None = None,
                   callbacks: dict[str, Callable] | None = None):
    """Click options for every field of the config dataclass ``cls``, defaults, help and
    bounds from the fields themselves (``metadata``), so they are written once.

    Fields whose value is not a plain int / float / str / choice are passed as text; ``text``
    maps such a field to how its default is shown (e.g. ``(5,)`` -> ``"5"``), and the command
    parses the text back. ``callbacks`` maps a field to a click callback (``--backend``).
    """
    hints = typing.get_type_hints(cls)
    text = text or {}
    callbacks = callbacks or {}

    def decorate(f):
        for fld in reversed(dataclasses.fields(cls)):
            meta = dict(fld.metadata)
            kind, _ = _click_type(hints[fld.name], meta)
            default = fld.default
            if fld.name in text:
                default = text[fld.name](default) or None
            help_text = meta.get("help", "")
            f = click.option(f"--{fld.name.replace('_', '-')}", fld.name, type=kind,
                             default=default, show_default=default is not None,
                             help=help_text, callback=callbacks.get(fld.name),
                             metavar="SETTING" if meta.get("world") else None)(f)
        return f

    return decorate


def stdout_failed(e: OSError) -> str:
    """``"standard output: "`` where the OSError without a file name came from writing
    standard output (`> /dev/full`, a full disk under a redirect): a frame of its traceback
    writes to a ``file`` on descriptor 1, as click.echo does; else ``""`` (fuzz36 X1: "No
    space left on device" did not say which file was full)."""
    tb = e.__traceback__
    while tb is not None:
        file = tb.tb_frame.f_locals.get("file")
        try:
            if file is not None and file.fileno() == 1:
                return "standard output: "
        except (AttributeError, OSError, ValueError):
            pass
        tb = tb.tb_next
    return ""
