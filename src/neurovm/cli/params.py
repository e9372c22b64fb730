"""Click parameter types that check a flag's value where it is parsed (the CLI layer).

Each type turns a bad value into one short line (``click.BadParameter``) naming the flag
and the accepted range, from :mod:`neurovm.limits`. The library below never sees an
out-of-range value, so it never has to turn a ``ValueError`` deep inside numpy, torch or the
OS into a message.

- :data:`SEED`: ``--seed``, a non-negative integer below 2**63 (negatives are rejected, not
  wrapped: numpy's seed sequences refuse them and a silent mapping would alias seeds).
- :data:`DEVICE`: ``--device``, a torch device this machine has (cpu, cuda, cuda:N, mps).
- :class:`FiniteFloat`: a float flag in a range, never NaN or infinite.
- :data:`OUT_DIR`: ``--out DIR``, checked while parsing, created only when the command
  starts its work (:func:`neurovm.out_paths.make_out_dir`), so a command that fails on another
  flag leaves no empty folder behind.
- :func:`bounded_int`: an integer range, ASCII digits only (no `1_0`, no other scripts' digits,
  which click.IntRange takes), whose message never echoes a huge value.
- :data:`INPUT_SYMBOLS`: ``run --input "a b c"``, the symbols ``in`` reads, as a tuple
  (which register may hold each is checked against the program by :mod:`neurovm.runner`).
- :func:`backend_callback`: ``--backend ray`` needs Ray (:func:`neurovm.parallel.check_backend`).
- :data:`WORLD` / :func:`world_option`: ``--world SETTING``, perturbations of the PyBullet
  world (:func:`neurovm.sim.perturb.parse_world`), as a WorldSetting.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click

from neurovm import limits
from neurovm.errors import NeurovmError, show
from neurovm.out_paths import check_out_dir

_INT_DIGITS = 40  # no bounded integer flag needs more; Python refuses past 4,300


def _integer(param_type: click.ParamType, value: Any, param, ctx) -> int:
    if isinstance(value, bool):
        param_type.fail(f"{show(value)} is not an integer", param, ctx)
    if isinstance(value, int):
        return value
    text = str(value).strip()
    digits = text[1:] if text[:1] in ("+", "-") else text  # (fuzz21 A1: one sign, `+-5`)
    if not digits.isdigit() or not digits.isascii():
        param_type.fail(f"{show(value)} is not an integer", param, ctx)
    if len(digits.lstrip("0")) > _INT_DIGITS:
        param_type.fail(f"an integer of {len(digits):,} digits is out of range", param, ctx)
    return int(text)


class BoundedInt(click.ParamType):
    """An integer in ``[lo, hi]`` (``hi`` None: no upper bound beyond 40 digits)."""

    name = "integer"

    def __init__(self, lo: int | None = None, hi: int | None = None, why: str = "") -> None:
        self.lo, self.hi, self.why = lo, hi, why

    def get_metavar(self, param, ctx=None) -> str:  # click 8.1 and 8.2 both call this
        return "INTEGER"

    def convert(self, value, param, ctx) -> int:
        n = _integer(self, value, param, ctx)
        if (self.lo is not None and n < self.lo) or (self.hi is not None and n > self.hi):
            why = f" ({self.why})" if self.why else ""
            self.fail(f"{show(n, 30)} is not in {self._range()}{why}", param, ctx)
        return n

    def _range(self) -> str:
        lo = "" if self.lo is None else f"{self.lo}"
        hi = "" if self.hi is None else f"{self.hi:,}" if self.hi < 10**15 else f"{self.hi}"
        return f"the range {lo}..{hi}"

    def __repr__(self) -> str:
        return f"BoundedInt({self.lo}, {self.hi})"


def bounded_int(lo: int | None = None, hi: int | None = None, why: str = "") -> BoundedInt:
    return BoundedInt(lo, hi, why)


SEED = BoundedInt(0, limits.MAX_SEED, limits.SEED_WHY)
SEED_HELP = "Random seed: an integer from 0 to 2**63 - 1 (negative seeds are rejected)."
WORKERS = BoundedInt(1, limits.MAX_WORKERS)


class FiniteFloat(click.ParamType):
    """A float in ``(lo, hi]`` (``lo_open``) or ``[lo, hi]``; NaN and infinities never."""

    name = "float"

    def __init__(self, lo: float, hi: float, *, lo_open: bool = False, unit: str = "",
                 why: str = "") -> None:
        self.lo, self.hi, self.lo_open, self.unit, self.why = lo, hi, lo_open, unit, why

    def convert(self, value, param, ctx) -> float:
        x = value if isinstance(value, float) else limits.decimal(str(value))
        if x is None:
            self.fail(f"{show(value)} is not a number (ASCII digits, e.g. 0.5)", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{show(value)} is not a finite number", param, ctx)
        misfit = None if isinstance(value, float) else limits.typed_misfit(
            str(value), self.lo, self.hi, self.lo_open)  # (fuzz23 C6: 1.00000000000000001)
        if misfit == "rounds to 0":
            self.fail(f"{show(value)} is too small: it rounds to 0", param, ctx)  # (fuzz22 C4)
        if misfit or x < self.lo or (self.lo_open and x == self.lo) or x > self.hi:
            left = "(" if self.lo_open else "["
            unit = f" {self.unit}" if self.unit else ""
            why = f" ({self.why})" if self.why else ""
            typed = str(value).strip() if misfit else repr(x)
            self.fail(f"{typed} is not a number in {left}{self.lo:g}, {self.hi:g}]{unit}{why}",
                      param, ctx)
        return x

    def __repr__(self) -> str:
        return f"FiniteFloat({self.lo}, {self.hi})"


class NoiseSize(FiniteFloat):
    """``survey --noise EPS``: the exploration noise's size (rad), which ``train`` calls
    --epsilon; train's --noise names its kind, which is refused here saying so (world35 X4)."""

    KINDS = ("independent", "antithetic")

    def convert(self, value, param, ctx) -> float:
        if isinstance(value, str) and value.strip() in self.KINDS:
            self.fail(f"{show(value.strip())} is a kind of noise (train's --noise); survey's "
                      "--noise is the noise's size eps in rad, as train's --epsilon (0: none)",
                      param, ctx)
        return super().convert(value, param, ctx)


class NoiseKind(click.Choice):
    """``train --noise KIND`` (independent, antithetic); a number given there is refused
    naming --epsilon, the noise's size, which survey calls --noise (world35 X4)."""

    KINDS = NoiseSize.KINDS

    def convert(self, value, param, ctx):
        if isinstance(value, str) and limits.decimal(value) is not None:
            self.fail(f"{value.strip()} is a size: train's --noise is the noise's kind "
                      f"({', '.join(self.choices)}); its size is --epsilon (rad), which "
                      "survey calls --noise", param, ctx)
        return super().convert(value, param, ctx)


LR = FiniteFloat(0.0, limits.MAX_LR, lo_open=True)
EPSILON = FiniteFloat(0.0, limits.MAX_EPSILON, lo_open=True, unit="rad")


class Device(click.ParamType):
    """A torch device that exists here: ``cpu``, ``cuda``, ``cuda:N``, ``mps``."""

    name = "device"
    KINDS = ("cpu", "cuda", "mps")

    def convert(self, value, param, ctx) -> str:
        text = str(value)
        try:
            return check_device(text)
        except NeurovmError as e:
            self.fail(str(e), param, ctx)


def check_device(text: str) -> str:
    """``text`` if it names a torch device this machine can run the NVM on, else a one-line
    NeurovmError saying what it has."""
    import torch

    choose = "choose cpu, cuda, cuda:N or mps (where this machine has them)"
    try:
        dev = torch.device(text)
    except (RuntimeError, TypeError, ValueError):
        raise NeurovmError(f"{show(text)} is not a torch device: {choose}") from None
    if dev.type not in Device.KINDS:
        raise NeurovmError(f"{show(text)} cannot run the NVM: {choose}")
    from neurovm.nvm.network import device_missing

    if (why := device_missing(dev)) is not None:  # (the library's rule: api35 X2)
        raise NeurovmError(f"{show(text)}: {why.replace('use cpu', 'use --device cpu')}")
    return text


DEVICE = Device()


class OutDir(click.ParamType):
    """``--out DIR``: a folder for results that can be created (see
    :func:`neurovm.out_paths.check_out_dir`); nothing is created while parsing."""

    name = "directory"

    def convert(self, value, param, ctx) -> str:
        if isinstance(value, Path):
            value = str(value)
        option = param.opts[0] if param is not None and param.opts else "--out"
        try:
            check_out_dir(value, option)
        except NeurovmError as e:
            self.fail(str(e).removeprefix(f"{option} "), param, ctx)
        return value


OUT_DIR = OutDir()


class InputSymbols(click.ParamType):
    """Symbols separated by spaces, each a symbol of the assembly language."""

    name = "symbols"

    def convert(self, value, param, ctx) -> tuple[str, ...]:
        if isinstance(value, tuple):
            return value
        from neurovm.machine import SYMBOL_RE

        symbols = tuple(str(value).split())
        if len(symbols) > limits.MAX_INPUT_SYMBOLS:
            self.fail(f"{len(symbols):,} symbols is more than {limits.MAX_INPUT_SYMBOLS:,} "
                      "(one `in` reads one symbol per tick)", param, ctx)
        for sym in symbols:
            if not SYMBOL_RE.match(sym):
                self.fail(f"{show(sym)} is not a symbol (letters, digits, _ . + -)", param, ctx)
        return symbols


INPUT_SYMBOLS = InputSymbols()


def backend_callback(ctx, param, value):
    """A click callback for ``--backend``: checks Ray is there when it is chosen."""
    from neurovm.parallel import check_backend

    try:
        check_backend(value)
    except NeurovmError as e:
        raise click.BadParameter(str(e).removeprefix("--backend "), ctx, param) from None
    return value


class World(click.ParamType):
    """``--world SETTING``: a preset (default, hard), KEY=VALUE,... or PRESET,KEY=VALUE,...
    (:func:`neurovm.sim.perturb.parse_world`), converted to a WorldSetting."""

    name = "setting"

    def convert(self, value, param, ctx):
        from neurovm.sim.perturb import WorldSetting, parse_world

        if isinstance(value, WorldSetting):
            return value
        try:
            return parse_world(value)
        except NeurovmError as e:
            self.fail(str(e).removeprefix("--world: "), param, ctx)


WORLD = World()
WORLD_HELP = f"{limits.WORLD_HELP}."


def world_option(f=None, *, default: str | None = "default", help_text: str = WORLD_HELP):
    """The one ``--world`` option (validate, evaluate, survey; train's comes from
    TrainConfig.world, checked by :func:`world_callback`)."""
    def decorate(g):
        return click.option("--world", "world", type=WORLD, default=default,
                            show_default=default is not None, help=help_text)(g)

    return decorate(f) if f is not None else decorate


def world_callback(ctx, param, value):
    """A click callback for a text ``--world`` (train's, from TrainConfig): checked where it
    is parsed, kept as text (TrainConfig records its canonical spec)."""
    if value is None:
        return value
    WORLD.convert(value, param, ctx)
    return value
