"""`neurovm ...`: thin subcommands over the library (see interfaces.md).

Human text and progress go to stderr; ``--json`` prints one JSON object on stdout. A user
error (bad program, bad problem file, bad flag) prints one line and exits with status 2.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from neurovm.errors import NeurovmError

MACHINE = click.Choice(["rvm", "nvm"])
SIM = click.Choice(["none", "pybullet"])
DTYPE = click.Choice(["float32", "float64"])


def say(msg: str = "") -> None:
    click.echo(msg, err=True)


def emit(obj: dict) -> None:
    click.echo(json.dumps(obj, default=_jsonable))


def _jsonable(x):
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(type(x).__name__)


def block_range(text: str) -> list[int]:
    """'3-7' -> [3, 4, 5, 6, 7]; '5' -> [5]; '3,5' -> [3, 5]."""
    out: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                a, b = part.split("-", 1)
                lo, hi = int(a), int(b)
                if lo > hi:
                    raise ValueError
                out.extend(range(lo, hi + 1))
            else:
                out.append(int(part))
    except ValueError:
        raise NeurovmError(f"--blocks: expected a count or a range like 3-7, got {text!r}") from None
    if not out or min(out) < 2:
        raise NeurovmError(f"--blocks: block counts must be >= 2, got {text!r}")
    return sorted(set(out))


def seed_option(f):
    # every command takes --seed (interfaces.md); deterministic commands simply ignore it
    return click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")(f)


def json_option(f):
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")(f)


def nvm_options(f):
    f = click.option("--dtype", type=DTYPE, default="float32", show_default=True,
                     help="NVM floating-point precision.")(f)
    f = click.option("--device", default="cpu", show_default=True,
                     help="torch device for the NVM (e.g. cuda).")(f)
    return f


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="neurovm")
def cli() -> None:
    """neurovm: a neural virtual machine that runs symbolic programs as recurrent networks,
    here driving a simulated Poppy Ergo Jr arm that restacks blocks."""


# ---------------------------------------------------------------------------------- problems
@cli.command()
@click.argument("problem", type=click.Path(dir_okay=False))
@click.option("--machine", type=MACHINE, default="nvm", show_default=True)
@click.option("--sim", type=SIM, default="none", show_default=True)
@click.option("--record", type=click.Path(dir_okay=False), default=None,
              help="With --sim pybullet: record the episode as .gif or .mp4.")
@click.option("--gui", is_flag=True, help="With --sim pybullet: watch in a PyBullet window.")
@nvm_options
@seed_option
@json_option
def solve(problem, machine, sim, record, gui, dtype, device, seed, as_json):
    """Run the restacking program on one PROBLEM file."""
    from neurovm.blocks.problem import format_problem, format_towers, load_problem
    from neurovm.episode import solve as solve_episode

    if (record or gui) and sim != "pybullet":
        raise NeurovmError("--record and --gui need --sim pybullet")
    prob = load_problem(problem)
    world = None
    if gui:
        from neurovm.sim.world import World

        world = World(prob.bases, gui=True)
    ep, _ = solve_episode(prob, machine, sim, seed=seed, dtype=dtype, device=device,
                          world=world, record=record)
    if as_json:
        out = ep.to_json()
        out.pop("poses")
        emit(out)
    else:
        say(format_problem(prob))
        say("final:")
        say(format_towers(ep.final))
        say(_summary(ep))
    if record:
        say(f"recorded {record}")


def _summary(ep) -> str:
    pen = "" if ep.movement_penalty is None else f", movement penalty {ep.movement_penalty:.4f}"
    errs = f", {len(ep.world_errors)} world errors" if ep.world_errors else ""
    return (f"{ep.machine.upper()}: {ep.ticks} ticks, {ep.motions} motions, symbolic distance "
            f"{ep.symbolic_distance}{pen}{errs}, {ep.seconds:.2f} s")


@cli.command()
@click.argument("problem", type=click.Path(dir_okay=False))
@nvm_options
@seed_option
@json_option
def compare(problem, dtype, device, seed, as_json):
    """Run RVM and NVM on PROBLEM without physics and compare their traces tick by tick."""
    from neurovm.blocks.problem import load_problem
    from neurovm.episode import run_machine
    from neurovm.trace import first_divergence

    prob = load_problem(problem)
    r = run_machine(prob, "rvm", trace=True)
    n = run_machine(prob, "nvm", trace=True, dtype=dtype, device=device, seed=seed)
    div = first_divergence(r.trace, n.trace)
    out = {"rvm_ticks": r.ticks, "nvm_ticks": n.ticks, "traces_equal": div is None,
           "first_divergence": div, "rvm_seconds": r.seconds, "nvm_seconds": n.seconds}
    if as_json:
        emit(out)
    else:
        say(f"RVM {r.ticks} ticks, NVM {n.ticks} ticks: traces "
            + ("equal at every tick" if div is None else f"diverge: {div}"))
    if div is not None:
        sys.exit(1)


@cli.command()
@click.argument("problem", type=click.Path(dir_okay=False))
@click.option("--start", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--ticks", type=click.IntRange(min=1), default=10, show_default=True)
@click.option("--machine", type=MACHINE, default="nvm", show_default=True)
@click.option("--registers", default=None, help="Comma-separated registers to show.")
@nvm_options
@seed_option
@json_option
def trace(problem, start, ticks, machine, registers, dtype, device, seed, as_json):
    """Register symbols and open gates for TICKS ticks from START (paper Figure 7C)."""
    from neurovm.blocks.problem import load_problem
    from neurovm.episode import restack_program, run_machine
    from neurovm.trace import format_table

    prob = load_problem(problem)
    res = run_machine(prob, machine, trace=True, dtype=dtype, device=device, seed=seed)
    tr = res.trace
    if start > tr.ticks:
        raise NeurovmError(f"--start {start} is past the last tick ({tr.ticks})")
    regs = tuple(registers.split(",")) if registers else None
    for r in regs or ():
        if r not in tr.registers:
            raise NeurovmError(f"--registers: unknown register {r!r}; have {', '.join(tr.registers)}")
    if as_json:
        j = tr.to_json()
        j["rows"] = j["rows"][start : start + ticks]
        j["start"] = start
        emit(j)
    else:
        program = restack_program(prob.bases, prob.max_height)
        click.echo(format_table(tr, program, start, ticks, regs))


@cli.command()
@click.argument("problem", type=click.Path(dir_okay=False))
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="PNG file to write.")
@click.option("--width", type=click.IntRange(64, 2048), default=640, show_default=True)
@click.option("--height", type=click.IntRange(48, 2048), default=480, show_default=True)
@seed_option
def render(problem, out, width, height, seed):
    """A still of the world at PROBLEM's start, with start and goal towers drawn below."""
    import imageio.v3 as iio
    import numpy as np

    from neurovm.atomic import atomic_path
    from neurovm.blocks.problem import load_problem
    from neurovm.sim.render import render_still, towers_strip
    from neurovm.sim.world import World

    prob = load_problem(problem)
    if not out.lower().endswith(".png"):
        raise NeurovmError(f"--out {out!r}: write a .png file")
    with World(prob.bases) as w:
        w.reset([list(t) for t in prob.start])
        img = render_still(w, width, height)
    strip = towers_strip([list(t) for t in prob.start], [list(t) for t in prob.goal], width)
    with atomic_path(out, suffix=".png") as tmp:
        iio.imwrite(tmp, np.concatenate([img, strip], axis=0))
    say(f"wrote {out}")


# ---------------------------------------------------------------------------------- programs
@cli.command()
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


@cli.command()
@click.argument("program", type=click.Path(dir_okay=False))
@click.option("--machine", type=MACHINE, default="nvm", show_default=True)
@click.option("--max-ticks", type=click.IntRange(min=1), default=100_000, show_default=True)
@click.option("--trace", "show_trace", is_flag=True, help="Also print the whole trace table.")
@click.option("--program", "start", default=None, help="Which named program (.program) to run.")
@click.option("--input", "inputs", default=None, help="Symbols `in` reads, in order: \"a b c\".")
@nvm_options
@seed_option
@json_option
def run(program, machine, max_ticks, show_trace, start, inputs, dtype, device, seed, as_json):
    """Run a general PROGRAM.nasm and print the final registers."""
    from neurovm.asm import assemble_file
    from neurovm.runner import run_program
    from neurovm.trace import format_table

    p = assemble_file(program)
    res = run_program(p, machine, start=start, inputs=inputs.split() if inputs else None,
                      max_ticks=max_ticks, record=show_trace, seed=seed, dtype=dtype, device=device)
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


# ---------------------------------------------------------------------------------- demo, bench
@cli.command()
@click.option("--blocks", "num_blocks", type=click.IntRange(2, 7), default=4, show_default=True)
@click.option("--bases", type=click.IntRange(2, 10), default=7, show_default=True)
@click.option("--sim", type=SIM, default="pybullet", show_default=True)
@click.option("--record", type=click.Path(dir_okay=False), default=None,
              help="Record the episode (.gif); needs --sim pybullet.")
@seed_option
def demo(num_blocks, bases, sim, record, seed):
    """Sample a problem, solve it on the NVM, show start, goal and outcome."""
    import numpy as np

    from neurovm.blocks.problem import format_problem, format_towers, sample_problem
    from neurovm.episode import run_machine
    from neurovm.episode import solve as solve_episode
    from neurovm.trace import first_divergence

    if num_blocks > bases:
        raise NeurovmError(f"--blocks {num_blocks} needs at least as many --bases")
    if record and sim != "pybullet":
        raise NeurovmError("--record needs --sim pybullet")
    prob = sample_problem(np.random.default_rng(seed), num_blocks, bases)
    click.echo(f"A random {num_blocks}-block problem on {bases} bases (seed {seed}):")
    click.echo(format_problem(prob))
    ep, n = solve_episode(prob, "nvm", sim, seed=seed, record=record, trace=True)
    r = run_machine(prob, "rvm", sim, trace=True)  # the oracle, on the same ik table
    click.echo(f"\nThe neural VM ran {ep.ticks} ticks ({ep.ticks / max(ep.network_seconds, 1e-9):,.0f}"
               f" ticks/s) and sent {ep.motions} joint commands to the "
               + ("simulated Poppy Ergo Jr." if sim == "pybullet" else "symbolic world."))
    click.echo("Final towers:")
    click.echo(format_towers(ep.final))
    click.echo(_summary(ep))
    div = first_divergence(r.trace, n.trace)
    click.echo("NVM trace == RVM trace at every tick: " + ("yes" if div is None else f"no, {div}"))
    if record:
        click.echo(f"recorded {record}")


@cli.command()
@click.option("--quick", is_flag=True, help="Fewer repetitions.")
@click.option("--physics/--no-physics", default=True, show_default=True)
@seed_option
@json_option
def bench(quick, physics, seed, as_json):
    """Performance figures (ticks/s of RVM and NVM, physics steps/s) as JSON."""
    from neurovm.bench import run_bench

    figs = run_bench(quick=quick, physics=physics, seed=seed)
    if as_json:
        emit(figs)
    else:
        for k, v in figs.items():
            click.echo(f"{k:>32s}  {v}")


# ---------------------------------------------------------------------------------- experiments
def _lazy(module: str, name: str):
    import importlib

    return getattr(importlib.import_module(module), name)


def _register_experiment_commands() -> None:
    for module in ("neurovm.experiments.validate", "neurovm.experiments.train",
                   "neurovm.experiments.explain"):
        try:
            mod = __import__(module, fromlist=["CLI_COMMANDS"])
        except ImportError:
            continue
        for cmd in getattr(mod, "CLI_COMMANDS", ()):
            cli.add_command(cmd)


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors -> one line on stderr, exit status 2."""
    _register_experiment_commands()
    import torch

    # the NVM's layers are small: one thread is as fast as two and never fights other work
    torch.set_num_threads(1)
    try:
        cli.main(args=argv, prog_name="neurovm", standalone_mode=False)
    except NeurovmError as e:
        click.echo(f"neurovm: error: {e}", err=True)
        sys.exit(2)
    except click.exceptions.NoArgsIsHelpError as e:
        click.echo(e.ctx.get_help() if e.ctx else str(e), err=True)
        sys.exit(2)
    except click.UsageError as e:
        cmd = e.ctx.command_path if e.ctx else "neurovm"
        click.echo(f"{cmd}: error: {e.format_message()}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as e:
        click.echo(f"neurovm: error: {e.format_message()}", err=True)
        sys.exit(e.exit_code if e.exit_code else 2)
    except click.exceptions.Exit as e:
        sys.exit(e.exit_code)
    except BrokenPipeError:
        sys.exit(0)


if __name__ == "__main__":
    main()
