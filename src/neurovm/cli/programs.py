"""Commands on general programs: asm, run."""

from __future__ import annotations

import sys

import click

from neurovm import limits
from neurovm.cli.common import (
    emit,
    file_argument,
    json_option,
    nvm_options,
    say,
    seed_option,
    verdict,
)
from neurovm.cli.params import INPUT_SYMBOLS, bounded_int
from neurovm.errors import counted

RUN_MACHINE = click.Choice(["rvm", "nvm", "both"])
program_argument = click.argument("program", type=click.Path(dir_okay=False),
                                  callback=file_argument("program"))


@click.command()
@program_argument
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
        click.echo(p.listing(aligned=True))


@click.command()
@program_argument
@click.option("--machine", type=RUN_MACHINE, default="nvm", show_default=True,
              help="both: run RVM and NVM, recorded, and compare their traces tick by tick.")
@click.option("--max-ticks", type=bounded_int(1, limits.MAX_RUN_TICKS), default=100_000,
              show_default=True, help="Stop a run that has not halted after this many ticks.")
@click.option("--trace", "show_trace", is_flag=True, help="Also print the whole trace table.")
@click.option("--program", "start", default=None, metavar="NAME",
              help="Which named program (.program) to run; default: the default one.")
@click.option("--input", "inputs", type=INPUT_SYMBOLS, default=None, metavar='"a b c"',
              help="Symbols `in` reads, in order, separated by spaces.")
@nvm_options
@seed_option
@json_option
def run(program, machine, max_ticks, show_trace, start, inputs, dtype, device, seed, as_json):
    """Run a general PROGRAM.nasm and print the final registers (--machine both: compare the
    two machines' traces)."""
    from neurovm.asm import assemble_file
    from neurovm.runner import run_program
    from neurovm.trace import first_divergence, first_memory_divergence, format_table

    p = assemble_file(program)
    machines = ("rvm", "nvm") if machine == "both" else (machine,)
    record = show_trace or machine == "both"
    results = {m: run_program(p, m, start=start, inputs=inputs, max_ticks=max_ticks,
                              record=record, seed=seed, dtype=dtype, device=device)
               for m in machines}
    div = mdiv = None
    if machine == "both":
        div = first_divergence(results["rvm"].trace, results["nvm"].trace)
        mdiv = first_memory_divergence(results["rvm"].memories, results["nvm"].memories)
    failed = div is not None or mdiv is not None or any(
        res.outcome != "halt" for res in results.values())
    verdict(failed)
    if show_trace:  # human text: on stderr when stdout carries the JSON object
        for m, res in results.items():
            if len(results) > 1:
                click.echo(f"{m.upper()}:", err=as_json)
            click.echo(format_table(res.trace, p, 0, res.trace.ticks + 1), err=as_json)
    if as_json:
        out = {m: _result_json(res, p if show_trace else None) for m, res in results.items()}
        emit(out[machine] if machine != "both" else
             {**out, "traces_equal": div is None, "first_divergence": div,
              "memories_equal": mdiv is None, "first_memory_divergence": mdiv})
    else:
        for m, res in results.items():
            say(f"{m.upper()}: {res.outcome} after {counted(res.ticks, 'tick')}"
                + (f" ({res.message})" if res.message else ""))
        if machine == "both":
            say(divergence_text(div))
            if mdiv is not None:  # (valid29 F2: with every tick's registers equal)
                say(memory_divergence_text(mdiv))
        _final_table(results)
    if failed:
        sys.exit(1)


def divergence_text(div: dict | None) -> str:
    """:func:`neurovm.trace.first_divergence`'s answer in words."""
    if div is None:
        return "traces equal at every tick"
    t, reg, a, b = div["tick"], div["register"], div["expected"], div["got"]
    if reg == "ticks":
        what = f"the RVM's trace has {a} ticks, the NVM's {b}"
    elif reg == "outcome":
        what = f"the RVM ends in {a}, the NVM in {b}"
    elif reg == "gts":
        what = f"open gates {' '.join(a) or '-'} on the RVM, {' '.join(b) or '-'} on the NVM"
    else:
        what = f"{reg} holds {a} on the RVM, {b} on the NVM"
    return f"traces diverge at tick {t}: {what}"


def memory_divergence_text(mdiv: dict) -> str:
    """:func:`neurovm.trace.first_memory_divergence`'s answer (not None) in words."""
    return (f"final memories differ: {mdiv['connection']}[{mdiv['key']}] holds "
            f"{mdiv['expected']} on the RVM, {mdiv['got']} on the NVM")


def _result_json(res, traced_program=None) -> dict:
    """One machine's run as JSON; given the program (``--trace``) its trace too, each row
    with its tick and source line, as ``neurovm trace --json`` writes rows."""
    out = {"ticks": res.ticks, "outcome": res.outcome, "message": res.message,
           "final": res.final, "memories": res.memories, "seconds": res.seconds}
    if traced_program is not None and res.trace is not None:
        out["trace"] = res.trace.to_json(traced_program)
    return out


def _final_table(results: dict) -> None:
    """The final registers, one line each (one column per machine, headed when two)."""
    def cell(v) -> str:
        from neurovm.trace import signed

        return " ".join(signed(x, 4) for x in v) if isinstance(v, tuple) else str(v)

    names = list(next(iter(results.values())).final)
    cols = [[cell(res.final.get(k)) for k in names] for res in results.values()]
    if len(cols) == 1:
        for k, v in zip(names, cols[0]):
            click.echo(f"{k:>8s}  {v}")
        return
    width = max(3, *(len(v) for v in cols[0]))
    click.echo(f"{'':>8s}  {'RVM':<{width}s}  NVM")
    for k, a, b in zip(names, *cols):
        click.echo(f"{k:>8s}  {a:<{width}s}  {b}")


COMMANDS = [asm, run]
