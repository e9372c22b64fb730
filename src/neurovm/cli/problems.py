"""Commands on one blocks problem: solve, compare, trace, render."""

from __future__ import annotations

import sys

import click

from neurovm import limits
from neurovm.cli.common import (
    MACHINE,
    SIM,
    check_video_path,
    emit,
    file_argument,
    json_option,
    not_the_input,
    nvm_options,
    say,
    seed_option,
    verdict,
)
from neurovm.cli.params import bounded_int
from neurovm.errors import NeurovmError, counted, show, show_path

problem_argument = click.argument("problem", type=click.Path(dir_okay=False),
                                  callback=file_argument("problem"))


@click.command()
@problem_argument
@click.option("--machine", type=MACHINE, default="nvm", show_default=True,
              help="The neural VM, or the symbolic reference VM.")
@click.option("--sim", type=SIM, default="none", show_default=True,
              help="none: the symbolic world; pybullet: the simulated arm.")
@click.option("--record", type=click.Path(dir_okay=False), default=None,
              help="With --sim pybullet: record the episode as .gif or .mp4.")
@click.option("--gui", is_flag=True, help="With --sim pybullet: watch in a PyBullet window.")
@nvm_options
@seed_option
@json_option
def solve(problem, machine, sim, record, gui, dtype, device, seed, as_json):
    """Run the restacking program on one PROBLEM file."""
    from neurovm.blocks.problem import format_problem, format_towers
    from neurovm.episode import solve as solve_episode

    if (record is not None or gui) and sim != "pybullet":  # '' too (fuzz30 A5)
        raise NeurovmError("--record and --gui need --sim pybullet")
    if record is not None:
        check_video_path(record)
        not_the_input(record, problem, "--record")
    prob = solvable_problem(problem)
    if sim == "pybullet":  # (prob30 A1: named the file in render, not here; --gui's World
        fits_pybullet(prob, problem)  # said "num_bases must be ... from 2 to 10" first)
    world = None
    if gui:
        from neurovm.sim.world import World

        world = World(prob.bases, gui=True)
    ep, _ = solve_episode(prob, machine, sim, seed=seed, dtype=dtype, device=device,
                          world=world, record=record)
    if as_json:
        out = ep.to_json()
        out.pop("poses")
        out["record"] = record  # the file written, or None (rec33 X2: it was not named)
        emit(out)
    else:
        say(format_problem(prob))
        say("final:")
        say(format_towers(ep.final))
        say(episode_summary(ep))
    if record:
        say(f"recorded {show_path(record)}")


def episode_summary(ep) -> str:
    pen = "" if ep.movement_penalty is None else f", movement penalty {ep.movement_penalty:.4f}"
    errs = f", {len(ep.world_errors)} world errors" if ep.world_errors else ""
    missing = ""
    if ep.missing_pairs:  # (the towers drawn above show it since metric36 X1, but for a
        # cube across two others, or more chains of cubes than bases)
        more = f" and {len(ep.missing_pairs) - 3} more" if len(ep.missing_pairs) > 3 else ""
        missing = " (not on top: " + ", ".join(
            f"{above} on {below}" for below, above in ep.missing_pairs[:3]) + more + ")"
    return (f"{ep.machine.upper()}: {counted(ep.ticks, 'tick')}, {counted(ep.motions, 'motion')}, symbolic distance "
            f"{ep.symbolic_distance}{missing}{pen}{errs}, {ep.seconds:.2f} s")


@click.command()
@problem_argument
@nvm_options
@seed_option
@json_option
def compare(problem, dtype, device, seed, as_json):
    """Run RVM and NVM on PROBLEM without physics and compare their traces tick by tick."""
    from neurovm.episode import run_machine
    from neurovm.trace import first_divergence, first_memory_divergence

    prob = solvable_problem(problem)
    r = run_machine(prob, "rvm", trace=True)
    n = run_machine(prob, "nvm", trace=True, dtype=dtype, device=device, seed=seed)
    div = first_divergence(r.trace, n.trace)
    # the final plastic memories (obj_at, loc_of) too, as `run --machine both` compares them
    # (trace32 X4: a run whose memories alone parted was "traces equal", exit 0)
    mdiv = first_memory_divergence(r.memories, n.memories)
    out = {"rvm_ticks": r.ticks, "nvm_ticks": n.ticks, "traces_equal": div is None,
           "first_divergence": div, "memories_equal": mdiv is None,
           "first_memory_divergence": mdiv, "rvm_seconds": r.seconds, "nvm_seconds": n.seconds}
    verdict(div is not None or mdiv is not None)
    if as_json:
        emit(out)
    else:
        from neurovm.cli.programs import divergence_text, memory_divergence_text

        # (expl31 X5: the divergence was printed as a Python dict; in words, as `run`'s)
        say(f"RVM {r.ticks} ticks, NVM {n.ticks} ticks: {divergence_text(div)}")
        if mdiv is not None:
            say(memory_divergence_text(mdiv))
    if div is not None or mdiv is not None:
        sys.exit(1)


@click.command()
@problem_argument
@click.option("--start", type=bounded_int(0), default=0, show_default=True,
              help="First tick shown.")
@click.option("--ticks", type=bounded_int(1), default=10, show_default=True,
              help="How many ticks are shown.")
@click.option("--machine", type=MACHINE, default="nvm", show_default=True,
              help="Whose trace: the neural VM's or the reference VM's.")
@click.option("--registers", default=None, help="Comma-separated registers to show.")
@nvm_options
@seed_option
@json_option
def trace(problem, start, ticks, machine, registers, dtype, device, seed, as_json):
    """Register symbols and open gates for TICKS ticks from START (paper Figure 7C)."""
    from neurovm.blocks.machine import restack_program
    from neurovm.episode import run_machine
    from neurovm.trace import format_table

    prob = solvable_problem(problem)
    program = restack_program(prob.bases, prob.max_height)
    names = [r.name for r in program.registers]  # checked before the run, not after it
    # (fuzz21 C6: spaces around the names stripped, as --trainable's; one given twice refused)
    regs = tuple(r.strip() for r in registers.split(",")) if registers is not None else None
    for i, r in enumerate(regs or ()):  # ("": refused)
        if r not in names:
            raise NeurovmError(f"--registers: unknown register {show(r)}; have {', '.join(names)}")
        if r in regs[:i]:
            raise NeurovmError(f"--registers: {show(r)} given twice; name each register once")
    res = run_machine(prob, machine, trace=True, dtype=dtype, device=device, seed=seed)
    tr = res.trace
    if start > tr.ticks:
        raise NeurovmError(f"--start {start} is past the last tick ({tr.ticks})")
    if as_json:
        j = tr.to_json(program)
        j["rows"] = j["rows"][start : start + ticks]
        if regs:  # the columns asked for, as in the table
            cols = [tr.registers.index(r) for r in regs]
            j["registers"] = list(regs)
            for row in j["rows"]:
                row["values"] = [row["values"][i] for i in cols]
        j["start"] = start
        emit(j)
    else:
        click.echo(format_table(tr, program, start, ticks, regs))


@click.command()
@problem_argument
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="PNG file to write.")
@click.option("--width", type=bounded_int(64, limits.MAX_RENDER_SIDE), default=640,
              show_default=True, help="Width of the picture.")
@click.option("--height", type=bounded_int(48, limits.MAX_RENDER_SIDE), default=480, show_default=True,
              help="Height of the world's picture; the strip of start and goal towers is "
                   "added below it.")
@seed_option
def render(problem, out, width, height, seed):
    """A still of the world at PROBLEM's start, with start and goal towers drawn below."""
    import numpy as np

    from neurovm.blocks.problem import load_problem
    from neurovm.out_paths import check_out_file
    from neurovm.sim.render import render_still, towers_strip, write_image
    from neurovm.sim.world import World

    check_out_file(out, (".png",))
    not_the_input(out, problem, "--out")
    prob = load_problem(problem)
    # (valid13 F6: the rule solve --sim pybullet applies; prob30 A3: render has no --sim)
    fits_pybullet(prob, problem, "with `neurovm solve --sim none`")
    try:  # a world the program cannot restack is drawn, with check_solvable's words
        from neurovm.blocks.machine import check_solvable

        check_solvable(prob, show_path(problem))
    except NeurovmError as e:
        import warnings

        from neurovm.errors import ProblemWarning

        warnings.warn(ProblemWarning(f"{e}; drawn as given"), stacklevel=1)
    with World(prob.bases) as w:
        w.reset([list(t) for t in prob.start])
        img = render_still(w, width, height)
    strip = towers_strip([list(t) for t in prob.start], [list(t) for t in prob.goal], width)
    write_image(out, np.concatenate([img, strip], axis=0), ".png")
    say(f"wrote {show_path(out)}")


def fits_pybullet(prob, path, instead: str = "with --sim none") -> None:
    """``prob`` (of the file ``path``) fits the PyBullet world the restacking program drives
    (2 bases or more, max_height 3), or a one-line error naming the file."""
    from neurovm.episode.machine import check_pybullet_problem

    try:
        check_pybullet_problem(prob.bases, prob.max_height, instead=instead)
    except NeurovmError as e:
        raise NeurovmError(f"{show_path(path)}: {e}") from None


def solvable_problem(path):
    """The problem of the file ``path``, one the restacking program can solve, or a one-line
    error that names the file (prob29 F5: "more blocks than bases" did not)."""
    from neurovm.blocks.machine import check_solvable
    from neurovm.blocks.problem import load_problem

    prob = load_problem(path)
    check_solvable(prob, show_path(path))
    return prob


COMMANDS = [solve, compare, trace, render]

