"""Run a general program on either machine: the one call behind ``neurovm run``.

``start`` picks a named program (``.program``; None: the default one), ``inputs`` is what
the environment writes when the program executes ``in REG`` (symbols in order, or a
function ``(tick, register) -> symbol``).
"""

from __future__ import annotations

from dataclasses import replace

from neurovm.asm.program import Program
from neurovm.trace import DEFAULT_MAX_TICKS, InputSource, RunResult, check_inputs


def run_program(program: Program, machine: str = "nvm", *, start: str | None = None,
                inputs: InputSource | None = None, max_ticks: int = DEFAULT_MAX_TICKS,
                record: bool = False, seed: int = 0, dtype: str = "float32",
                device: str = "cpu") -> RunResult:
    """One run of ``program`` on ``machine`` (``rvm`` or ``nvm``).

    An unknown ``start`` or an input symbol no ``in`` can read is a NeurovmError raised
    before either machine is built.
    """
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
        streams = [inputs] if inputs is not None else None
        res = nvm.run(1, max_ticks=max_ticks, record=record, starts=start, inputs=streams,
                      watch=True).result(0)
        if res.outcome == "fault" and (inputs is None or isinstance(inputs, (list, tuple))):
            # a watched run (NVM.run(watch=True), recorded or not) names the fault's tick but
            # went on past it: the same run again (deterministic, unrecorded) to that tick
            # holds the registers and memories there, as the RVM reports them (a function
            # or an iterator as the input cannot be read again)
            again = nvm.run(1, max_ticks=res.ticks, starts=start, inputs=streams).result(0)
            return replace(res, final=again.final, memories=again.memories,
                           seconds=res.seconds + again.seconds)
    return res
