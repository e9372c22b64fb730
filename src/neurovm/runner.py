"""Run a general program on either machine: the one call behind ``neurovm run``.

``start`` picks a named program (``.program``; None: the default one), ``inputs`` is what
the environment writes when the program executes ``in REG`` (symbols in order, or a
function ``(tick, register) -> symbol``).
"""

from __future__ import annotations

from dataclasses import replace

from neurovm.asm.program import Program
from neurovm.trace import (
    DEFAULT_MAX_TICKS,
    InputSource,
    RunResult,
    check_input_source,
    check_inputs,
    checked_bool,
    checked_seed,
)


def run_program(program: Program, machine: str = "nvm", *, start: str | None = None,
                inputs: InputSource | None = None, max_ticks: int = DEFAULT_MAX_TICKS,
                record: bool = False, seed: int = 0, dtype: str = "float32",
                device: str = "cpu") -> RunResult:
    """One run of ``program`` on ``machine`` (``rvm`` or ``nvm``).

    An unknown ``start`` or an input symbol no ``in`` can read is a NeurovmError raised
    before either machine is built.
    """
    if machine not in ("rvm", "nvm"):  # (fuzz16 A4: 'RVM', 'both' ran the NVM)
        raise ValueError(f"machine must be 'rvm' or 'nvm', got {machine!r:.40}")
    if not isinstance(program, Program):
        raise TypeError(f"program must be an assembled Program, got {type(program).__name__}")
    if dtype not in ("float16", "float32", "float64"):
        raise ValueError(f"dtype must be float16, float32 or float64, got {dtype!r:.40}")
    checked_seed(seed)  # (api35 X2: with machine="rvm", seed="x" and device=[] were taken
    check_device(device)  # unread, where machine_commands refuses them for either machine)
    checked_bool(record, "record")
    program.start(start)
    if isinstance(inputs, (list, tuple)):
        check_inputs(program, inputs)
    if machine == "rvm":
        from neurovm.rvm import RVM

        return RVM(program, start=start, inputs=inputs).run(max_ticks=max_ticks, trace=record)
    import torch

    from neurovm.nvm import NVM, compile_program

    with torch.no_grad():
        nvm = NVM(compile_program(program, seed=seed), getattr(torch, dtype), device)
        check_input_source(inputs)  # (fuzz18 B1: inputs=5 failed inside _recorded)
        given: list[str] = []  # what a function or an iterator gave, for the re-run
        source = inputs if inputs is None or isinstance(inputs, (list, tuple)) else (
            _recorded(inputs, given))
        res = nvm.run(1, max_ticks=max_ticks, record=record, starts=start,
                      inputs=None if source is None else [source], watch=True).result(0)
        if res.outcome == "fault":
            # a watched run (NVM.run(watch=True), recorded or not) names the fault's tick but
            # went on past it: the same run again (deterministic, unrecorded) to that tick
            # holds the registers and memories there, as the RVM reports them; a function or
            # an iterator cannot be read again, so what it gave is replayed in order
            again_in = None if inputs is None else [
                inputs if isinstance(inputs, (list, tuple)) else given]
            again = nvm.run(1, max_ticks=res.ticks, starts=start, inputs=again_in).result(0)
            return replace(res, final=again.final, memories=again.memories,
                           seconds=res.seconds + again.seconds)
    return res


def _recorded(source: InputSource, given: list[str]) -> InputSource:
    """``source`` (a function ``(tick, register) -> symbol`` or an iterable), appending every
    symbol it gives to ``given``."""
    if callable(source):
        def live(tick: int, register: str) -> str | None:
            sym = source(tick, register)
            if sym is not None:
                given.append(sym)
            return sym
        return live

    def stream():
        for sym in source:
            given.append(sym)
            yield sym
    return stream()


def check_device(device: object) -> None:
    """A torch device argument: a name ('cpu', 'cuda:0') or a torch.device, whichever machine
    runs (the RVM ignores it; the NVM checks that it can run there)."""
    import sys

    torch = sys.modules.get("torch")  # (the RVM path imports no torch)
    if not isinstance(device, str) and not (torch is not None and isinstance(device, torch.device)):
        from neurovm.errors import show

        raise TypeError("device must be a torch device or its name (cpu, cuda, cuda:N, mps), "
                        f"got {show(device)}")  # (as the NVM's own check says it)
