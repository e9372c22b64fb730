"""Run a general program on either machine: the one call behind ``neurovm run``.

``start`` picks a named program (``.program``; None: the default one), ``inputs`` is what
the environment writes when the program executes ``in REG`` (symbols in order, or a
function ``(tick, register) -> symbol``).
"""

from __future__ import annotations

from dataclasses import replace

from neurovm.asm.program import Program
from neurovm.trace import DEFAULT_MAX_TICKS, InputSource, RunResult, check_inputs

# an NVM fault found without a recording is run again, recorded, for its registers, over at
# most this many ticks (a recording costs about 0.2 ms a tick here: 3 s at this length)
RECORDED_RERUN_TICKS = 16_384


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
        if (not record and res.outcome == "fault" and not callable(inputs)
                and res.ticks <= RECORDED_RERUN_TICKS):
            # the unrecorded run's watch (NVM.run(watch=True)) stopped at most 64 ticks past
            # the tick where an undecodable write shows: the same run again (deterministic),
            # recorded to there, reports the fault's tick and registers as the RVM does
            again = nvm.run(1, max_ticks=res.ticks, record=True, starts=start,
                            inputs=streams).result(0)
            if again.outcome == "fault":  # (its trace was not asked for)
                return replace(again, trace=None, seconds=res.seconds + again.seconds)
    return res
