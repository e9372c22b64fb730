"""The demo and the benchmark figures."""

from __future__ import annotations

import sys

import click

from neurovm import limits
from neurovm.cli.common import SIM, check_video_path, emit, json_option, seed_option, verdict
from neurovm.cli.params import bounded_int
from neurovm.cli.problems import episode_summary
from neurovm.errors import NeurovmError, show_path


@click.command()
@click.option("--blocks", "num_blocks", type=bounded_int(2, limits.MAX_BLOCKS), default=4,
              show_default=True, help="Blocks, at most --bases.")
@click.option("--bases", type=bounded_int(2, limits.MAX_BASES), default=7, show_default=True,
              help="Tower bases of the random problem.")
@click.option("--sim", type=SIM, default="pybullet", show_default=True,
              help="pybullet: the simulated arm; none: the symbolic world.")
@click.option("--record", type=click.Path(dir_okay=False), default=None,
              help="Record the episode as .gif or .mp4; needs --sim pybullet.")
@seed_option
@json_option
def demo(num_blocks, bases, sim, record, seed, as_json):
    """Sample a problem, solve it on the NVM, show start, goal and outcome."""
    import functools

    import numpy as np

    from neurovm.blocks.machine import check_blocks_fit
    from neurovm.blocks.problem import format_problem, format_towers, sample_problem
    from neurovm.episode import run_machine
    from neurovm.episode import solve as solve_episode
    from neurovm.trace import first_divergence

    check_blocks_fit([num_blocks], bases, bases_flag=True)  # (world35 X2)
    if record is not None and sim != "pybullet":  # '' too (fuzz30 A5: a traceback)
        raise NeurovmError("--record needs --sim pybullet")
    if record is not None:
        check_video_path(record)
    say = functools.partial(click.echo, err=as_json)  # --json: the text to stderr (valid16 C2)
    prob = sample_problem(np.random.default_rng(seed), num_blocks, bases)
    say(f"A random {num_blocks}-block problem on {bases} bases (seed {seed}):")
    say(format_problem(prob))
    ep, n = solve_episode(prob, "nvm", sim, seed=seed, record=record, trace=True)
    r = run_machine(prob, "rvm", sim, trace=True)  # the oracle, on the same ik table
    say(f"\nThe neural VM ran {ep.ticks} ticks ({ep.ticks / max(ep.network_seconds, 1e-9):,.0f}"
               f" ticks/s) and sent {ep.motions} joint commands to the "
               + ("simulated Poppy Ergo Jr." if sim == "pybullet" else "symbolic world."))
    say("Final towers:")
    say(format_towers(ep.final))
    say(episode_summary(ep))
    div = first_divergence(r.trace, n.trace)
    verdict(div is not None)  # exit 1 where they part, as compare and run do (cli33 X15)
    from neurovm.cli.programs import divergence_text

    say("NVM trace == RVM trace at every tick: "  # (expl31 X5: not a Python dict)
        + ("yes" if div is None else f"no, {divergence_text(div)}"))
    if record:
        say(f"recorded {show_path(record)}")
    if as_json:
        emit({"problem": prob.to_json(), "machine": "nvm", "sim": sim, "ticks": ep.ticks,
              "motions": ep.motions, "final": ep.final, "symbolic_distance": ep.symbolic_distance,
              "missing_pairs": ep.missing_pairs, "movement_penalty": ep.movement_penalty,
              "traces_equal": div is None, "first_divergence": div,
              "record": record})  # the file written, or None (rec33 X2)
    if div is not None:
        sys.exit(1)


@click.command()
@click.option("--quick", is_flag=True, help="Fewer repetitions.")
@click.option("--physics/--no-physics", default=True, show_default=True,
              help="Also the physics figures (steps/s, episode steps by block count).")
@seed_option
@json_option
def bench(quick, physics, seed, as_json):
    """Performance figures (ticks/s of RVM and NVM, physics steps/s), one per line (--json: one
    JSON object)."""
    from neurovm.bench import run_bench

    figs = run_bench(quick=quick, physics=physics, seed=seed)
    if as_json:
        emit(figs)
    else:
        for k, v in figs.items():  # (expl31 X3: the compile figures were a Python list)
            for i, e in enumerate(v if isinstance(v, list) else [v]):
                name = f"{k}[{i}]" if isinstance(v, list) else k
                text = ", ".join(f"{a} {b}" for a, b in e.items()) if isinstance(e, dict) else e
                click.echo(f"{name:>32s}  {text}")


COMMANDS = [demo, bench]
