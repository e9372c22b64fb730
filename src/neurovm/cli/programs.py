"""Commands on general programs: asm, run."""

from __future__ import annotations

import sys

import click

from neurovm import limits
from neurovm.cli.common import MACHINE, emit, json_option, nvm_options, say, seed_option
from neurovm.cli.params import INPUT_SYMBOLS, bounded_int


@click.command()
@click.argument("program", type=click.Path(dir_okay=False))
@seed_option
@json_option
def asm(program, seed, as_json):
    """Assemble PROGRAM.nasm and print its listing (address, source line, gates)."""
    from neurovm.asm import assemble_file

    p = assemble_file(program)
    if as_json:
        emit({"addresses": len(p.code), "entry": p.entry, "labels": p.labels,
              "gates": list(p.gates),
              "registers": {r.name: (r.size if r.real else len(r.symbols or ())) for r in p.registers},
              "code": [{"address": a, "line": i.loc.line if i.loc else None, "note": i.note,
                        "gates": list(i.gate_names)} for a, i in enumerate(p.code)]})
    else:
        click.echo(p.listing())


@click.command()
@click.argument("program", type=click.Path(dir_okay=False))
@click.option("--machine", type=MACHINE, default="nvm", show_default=True)
@click.option("--max-ticks", type=bounded_int(1, limits.MAX_RUN_TICKS), default=100_000,
              show_default=True)
@click.option("--trace", "show_trace", is_flag=True, help="Also print the whole trace table.")
@click.option("--program", "start", default=None, metavar="NAME",
              help="Which named program (.program) to run; default: the default one.")
@click.option("--input", "inputs", type=INPUT_SYMBOLS, default=None, metavar='"a b c"',
              help="Symbols `in` reads, in order, separated by spaces.")
@nvm_options
@seed_option
@json_option
def run(program, machine, max_ticks, show_trace, start, inputs, dtype, device, seed, as_json):
    """Run a general PROGRAM.nasm and print the final registers."""
    from neurovm.asm import assemble_file
    from neurovm.runner import run_program
    from neurovm.trace import format_table

    p = assemble_file(program)
    res = run_program(p, machine, start=start, inputs=inputs, max_ticks=max_ticks,
                      record=show_trace, seed=seed, dtype=dtype, device=device)
    if show_trace and res.trace is not None:
        click.echo(format_table(res.trace, p, 0, res.trace.ticks + 1))
    if as_json:
        emit({"ticks": res.ticks, "outcome": res.outcome, "message": res.message,
              "final": res.final, "memories": res.memories, "seconds": res.seconds})
    else:
        say(f"{machine.upper()}: {res.outcome} after {res.ticks} ticks"
            + (f" ({res.message})" if res.message else ""))
        for k, v in res.final.items():
            val = " ".join(f"{x:+.4f}" for x in v) if isinstance(v, tuple) else v
            click.echo(f"{k:>8s}  {val}")
    if res.outcome != "halt":
        sys.exit(1)


COMMANDS = [asm, run]
