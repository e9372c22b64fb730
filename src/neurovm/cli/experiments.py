"""The experiments' commands: validate (paper §3.4), train and evaluate (§3.5), explain,
tune-table, survey (§4.2)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import click

from neurovm import limits
from neurovm.cli.common import (
    block_range,
    config_options,
    emit,
    file_argument,
    json_option,
    name_list,
    progress_bar,
    results_written,
    say,
)
from neurovm.cli.params import (
    OUT_DIR,
    SEED,
    SEED_HELP,
    WORKERS,
    NoiseSize,
    backend_callback,
    bounded_int,
    world_callback,
    world_option,
)
from neurovm.errors import NeurovmError, counted, show_path
from neurovm.experiments.train_config import TrainConfig
from neurovm.parallel import BACKENDS


@click.command("validate")
@click.option("--blocks", "blocks_text", default="3-7", show_default=True,
              help="Block counts: a range like 3-7, or a list like 3,5.")
@click.option("--trials", type=bounded_int(1, limits.MAX_TRIALS), default=500, show_default=True,
              help="Trials per block count.")
@click.option("--seed", type=SEED, default=0, show_default=True, help=SEED_HELP)
@click.option("--out", "out_dir", required=True, type=OUT_DIR,
              help="Output folder (trials.jsonl, summary.json, figures/).")
@click.option("--workers", type=WORKERS, default=None,
              help="Worker processes, or jobs in flight on Ray [default: one per CPU this "
                   "process may use; on Ray the cluster's CPUs].")
@click.option("--resume", is_flag=True, help="Continue the run in --out (adds missing trials).")
@click.option("--backend", type=click.Choice(BACKENDS), default="local", show_default=True,
              callback=backend_callback, help="Where the trials run: worker processes here, "
              "or a Ray cluster.")
@click.option("--address", default=None, help="Ray cluster address (default: a local Ray).")
@world_option
@json_option
def validate(blocks_text, trials, seed, out_dir, workers, resume, backend, address, world,
             as_json):
    """Paper §3.4: RVM vs NVM on random problems in PyBullet (Figures 8 and 9)."""
    from neurovm.experiments.validate import human_summary, run_validation

    check_restack_build()
    with progress_bar("trial", "validate", per_call=1) as progress:
        summary = run_validation(Path(out_dir), block_range(blocks_text), trials, seed, workers,
                                 resume, progress=progress, backend=backend, address=address,
                                 world=world, log=say)
        results_written()
    say(human_summary(summary))
    if as_json:
        emit(summary)


def check_restack_build() -> None:
    """The restacking NVM of the experiments' 7 bases fits the build limit
    (NEUROVM_MAX_BUILD_BYTES, if set, must be a number of bytes): checked here, before a
    result folder or a worker exists, not in every worker's job."""
    from neurovm.blocks.machine import restack_program
    from neurovm.blocks.vocabulary import DEFAULT_BASES, MAX_HEIGHT
    from neurovm.nvm.compile import check_build

    check_build(restack_program(DEFAULT_BASES, MAX_HEIGHT))


_TRAIN_TEXT = {"blocks": lambda v: ",".join(str(b) for b in v), "trainable": lambda v: "",
               "lr_per_connection": lambda v: v, "freeze_keys": lambda v: v}


@click.command("train")
@config_options(TrainConfig, text=_TRAIN_TEXT,
                callbacks={"backend": backend_callback, "world": world_callback})
@click.option("--out", type=OUT_DIR, required=True,
              help="Output folder (metrics.csv, checkpoint.pt, config.json, figures/).")
@click.option("--resume", is_flag=True, help="Continue the run in --out to --iterations.")
@click.option("--repeats", type=bounded_int(1, limits.MAX_REPEATS), default=1, show_default=True,
              help="Independent runs (seeds S, S+1, ...) in DIR/repeat-<r>/ (Figure 14).")
def train(out, resume, repeats, **fields):
    """Fine-tune the compiled NVM by vanilla policy gradient (paper §3.5, Figure 10), or
    by PPO (--algo ppo); a held-out compiled-vs-tuned check ends every run (summary.json)."""
    from neurovm.experiments.train import train as train_run
    from neurovm.experiments.train import train_repeats

    fields["blocks"] = tuple(block_range(fields["blocks"]))
    fields["trainable"] = name_list("--trainable")(fields["trainable"])
    # (cli33 X3: an empty value, an unset shell variable, ran the defaults; as --trainable '')
    for name, form in (("lr_per_connection", "CONNECTION=RATE"),
                       ("freeze_keys", "CONNECTION=PATTERN")):
        if fields[name] is not None and not fields[name].strip():
            raise NeurovmError(f"--{name.replace('_', '-')}: name at least one {form}")
    ctx = click.get_current_context()
    for name in ("ppo_epochs", "ppo_clip"):  # (fuzz26 A10: a typed default was let through)
        given = ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE
        if given and fields["algo"] != "ppo":
            raise NeurovmError(f"--{name.replace('_', '-')} is PPO's: it needs --algo ppo "
                               f"(this run's algorithm is {fields['algo']})")
    cfg = TrainConfig(**fields)
    if (ctx.get_parameter_source("heldout_noisy") == click.core.ParameterSource.COMMANDLINE
            and cfg.heldout_problems == 0):  # (tune33 X5: as --heldout-every is)
        raise NeurovmError(f"--heldout-noisy {cfg.heldout_noisy}: with --heldout-problems 0 "
                           "there is no held-out check to run its episodes")
    t0 = time.perf_counter()
    if repeats == 1:
        rows = train_run(cfg, out, resume=resume, log=say)
        results_written()
        say(f"{counted(len(rows), 'iteration')} in {show_path(out)} ({time.perf_counter() - t0:.0f} s)")
    else:
        from neurovm.experiments.tune_table import run_summaries

        train_repeats(cfg, out, repeats, resume=resume, log=say)
        results_written()
        held = len(run_summaries(out))  # (fuzz15 F16: a folder of more repeats than asked)
        more = f"; the folder holds {held}, and its table counts them all" if held != repeats else ""
        say(f"{repeats} runs in {show_path(out)} ({time.perf_counter() - t0:.0f} s){more}")


@click.command("evaluate")
@click.argument("checkpoint", type=click.Path(dir_okay=False),
                callback=file_argument("checkpoint"))
@click.option("--problems", type=bounded_int(1, limits.MAX_PROBLEMS), default=64,
              show_default=True, help="Held-out problems, each run with both weight sets.")
@click.option("--blocks", default=None, help="Blocks per problem (default: as trained).")
@click.option("--seed", type=SEED, default=0, show_default=True, help=SEED_HELP)
@click.option("--noisy", type=bounded_int(0, limits.MAX_EPISODES), default=0, show_default=True,
              help="Also this many episodes per problem with the training's exploration noise.")
@click.option("--workers", type=WORKERS, default=None,
              help="Physics worker processes [default: one per CPU this process may use].")
@click.option("--backend", type=click.Choice(BACKENDS), default="local",
              show_default=True, callback=backend_callback, help="Where the physics runs.")
@click.option("--address", default=None, help="Ray cluster address (default: a local Ray).")
@world_option(default=None, help_text=f"{limits.WORLD_HELP} [default: the checkpoint's, as "
              "trained].")
@json_option
def evaluate(checkpoint, problems, blocks, seed, noisy, workers, backend, address, world,
             as_json):
    """Compiled vs tuned weights of CHECKPOINT on the same seeded held-out problems."""
    from neurovm.experiments.evaluate import evaluate as evaluate_checkpoint

    counts = None if blocks is None else tuple(block_range(blocks))  # (fuzz21 C1: "")
    res = evaluate_checkpoint(checkpoint, problems, counts, seed, noisy=noisy,
                              workers=workers, backend=backend, address=address,
                              world=world)
    if as_json:
        emit(res)
        return
    blocks = ", ".join(map(str, res["blocks"]))  # (expl31 X6: "[3, 5] blocks", a list)
    say(f"{counted(problems, 'held-out problem')}, {blocks} blocks on {res['bases']} bases, "
        f"after {counted(res['iterations_trained'], 'iteration')}:")  # (expl31 X8: 1 ...s)
    ran, trained = res.get("world", "default"), res.get("trained_world", "default")
    if ran != "default" or ran != trained:  # (cmp34 X11)
        said = "the checkpoint's" if ran == trained else f"the checkpoint's is {trained}"
        say(f"  world: {ran} ({said})")
    if seen := res.get("trained_on"):  # (tune33 X4)
        say(f"  {seen} of the {problems} were training problems of the run too: not held out "
            "(a small problem space; train's own held-out check never meets one)")
    for name in ("compiled", "tuned"):
        r = res[name]
        say(f"  {name:>8s}: mean symbolic distance {r['mean_symbolic_distance']:.3f}, "
            f"mean movement penalty {r['mean_movement_penalty']:.4f}")
        if stopped := sum(o != "halt" for o in r["machine_outcomes"]):  # (valid22 B1)
            say(f"  {'':>8s}  its NVM did not halt on {stopped} of {problems} problems (a "
                "fault or the tick limit): those episodes end where it stopped")
        if noisy:
            q = r["noisy"]
            say(f"  {'':>8s}  with noise ({counted(noisy, 'episode')} each): mean reward "
                f"{q['mean_reward']:.4f}, symbolic distance {q['mean_symbolic_distance']:.3f}, "
                f"movement penalty {q['mean_movement_penalty']:.4f}")


@click.command("explain")
@click.argument("checkpoint", type=click.Path(dir_okay=False),
                callback=file_argument("checkpoint"))
@click.option("--top", type=bounded_int(1, 100), default=5, show_default=True,
              help="How many keys to list per symbolic connection (by change) and poses by "
                   "gripper shift.")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Accepted like every command's (0 to 2**63 - 1; negative seeds are rejected); "
                   "explain is deterministic.")
@json_option
def explain(checkpoint, top, seed, as_json):
    """What training changed in CHECKPOINT, read back as symbols, angles and millimetres."""
    from neurovm.experiments.explain import explain_checkpoint
    from neurovm.trace import signed

    rep = explain_checkpoint(checkpoint, top)
    if as_json:
        click.echo(json.dumps(rep))
        return
    # the file's name as every command shows one (cli33 X10: a line break in it split the line)
    click.echo(f"{show_path(checkpoint)}: {counted(rep['iterations'], 'iteration')} of training")
    for name, e in rep["connections"].items():
        click.echo(_explain_line(name, e))
        if "associations" in e:
            _explain_associations(e["associations"], top)
        for m in e.get("largest_gripper_shifts", []):
            # (explain36 X1: a frozen pose's -1e-6 mm of FK rounding read "-0.00", a shift)
            xyz = ", ".join(signed(v) for v in m["gripper_shift_mm_xyz"])
            click.echo(f"             {m['pose']:>8s}: gripper moved ({xyz}) mm")


def _explain_associations(a: dict, top: int) -> None:
    """A symbolic connection's association changes, one line per key (expl31 X2: an
    untouched connection read "0% of the change in directions keys use" and listed
    "away from b0 +0.0000"; a key recalling nothing read "tuned: None")."""
    from neurovm.experiments.explain_symbolic import UNCHANGED

    if a["in_key_span"] is None:
        click.echo("             unchanged by training")
        return
    mean = a["mean_stored_association_change"] or 0.0
    mean = mean if abs(mean) > UNCHANGED else 0.0  # float32's rounding, not a change
    click.echo(f"             {a['in_key_span']:.0%} of the change in directions keys use; "
               f"stored associations changed by {_change(mean)} on average "
               f"(compiled strength 1)")
    for k in a["largest_association_changes"][:top]:
        moves = ", ".join(f"{m['symbol']} unchanged" if m["direction"] == "unchanged" else
                          f"{m['direction']} {m['symbol']} {_change(m['association_change'])}"
                          for m in k["associations"])
        if k["change_outside_symbols"] > UNCHANGED:  # (sym33 X2)
            moves += f"; outside every symbol {_change(k['change_outside_symbols'], '')}"
        tuned = "nothing" if k["tuned"] is None else k["tuned"]
        compiled = "nothing" if k["compiled"] is None else k["compiled"]  # (sym33 X5)
        click.echo(f"             {k['key']:>8s} -> {compiled} (tuned: {tuned}, "
                   f"margin {k['margin_compiled']:.3f} -> {k['margin_tuned']:.3f}): {moves}")


def _change(x: float, sign: str = "+", digits: int = 4) -> str:
    """A change as ``+0.0123``, one too small for ``digits`` decimals in two significant
    digits (sym33 X3: a change of 2e-5 read "away from l0_1 +0.0000", "max |dW| 0.0000");
    0 itself stays ``0.0000`` (``+0.0000`` with a sign); one of a million or more in three
    (sym33 X6: a weight of 1e30 read "+62500000940466638742293053440.0000" per symbol)."""
    from neurovm.trace import signed

    if x != 0 and round(x, digits) == 0:
        return f"{x:{sign}.1e}"
    if abs(x) >= 1e6:
        return f"{x:{sign}.2e}"
    return signed(x, digits) if sign else f"{x:.{digits}f}"


def _explain_line(name: str, e: dict) -> str:
    from neurovm.trace import signed

    line = (f"  {name:>9s}: max |dW| {_change(e['max_abs_change'], '')}, relative "
            f"{_change(100 * e['relative_change'], '', 2)}%")
    if "keys" in e:
        diff = e["keys_decoding_differently"]
        # the first five by name, the rest counted (sym33 X4: 13 of them read as 5 named)
        named = ", ".join(diff[:5]) + (f" and {len(diff) - 5} more" if len(diff) > 5 else "")
        return line + (f"; {e['keys']} keys, {len(diff)} decode differently"
                       f"{' (' + named + ')' if diff else ''}; min margin "
                       f"{e['min_margin_compiled']:.3f} -> {e['min_margin_tuned']:.3f}")
    return line + (f"; joints moved up to {e['max_joint_change_deg']:.2f} deg, gripper by "
                   f"{e['mean_gripper_shift_mm']:.2f} mm on average "
                   f"({signed(e['mean_vertical_shift_mm'])} mm vertically)")


@click.command("tune-table")
@click.argument("folders", nargs=-1, required=True, type=click.Path(file_okay=False))
@click.option("--out", default=None, type=OUT_DIR,
              help="Also write DIR/tune_table.md, DIR/tune_table.json and, per FOLDER, "
                   "Figure 14 of its runs (DIR/fig14_<folder name>.png).")
@click.option("--seed", type=SEED, default=0, show_default=True,
              help="Accepted like every command's (0 to 2**63 - 1; negative seeds are rejected); "
                   "tune-table is deterministic.")
@json_option
def tune_table(folders, out, seed, as_json):
    """The comparison table of training runs: one FOLDER per configuration (a run, or the
    repeat-<r>/ runs of --repeats), held-out differences with 95 % CIs and targets met."""
    from neurovm.atomic import remove_temporaries, write_text
    from neurovm.experiments.run_folders import check_result_folder
    from neurovm.experiments.train_records import plot_repeats
    from neurovm.experiments.tune_table import markdown_table
    from neurovm.experiments.tune_table import tune_table as build
    from neurovm.out_paths import make_out_dir

    figures: dict | None = {} if out else None  # (Figure 14 of each, with --out)
    table = build(list(folders), figures)  # every input read and checked before any write
    text = markdown_table(table)
    if out:
        doc = json.dumps(table, indent=1, allow_nan=False) + "\n"
        names = ["tune_table.md", "tune_table.json", *(f"fig14_{n}.png" for n in figures)]
        # fuzz17 C4, fuzz20 B1: not in (or under) a run's folder, and no run in the table's
        check_result_folder(Path(out), "tune-table", tuple(names))  # (every output writable)
        make_out_dir(out)
        # (fuzz18 C4: what a kill -9 left of this command's own files; no other file)
        remove_temporaries(Path(out), names)
        for (name, runs), c in zip(figures.items(), table["configurations"], strict=True):
            # the figures first, the table last (fuzz18 C4); each run named by its seed, as
            # in the table (fig32 X3: "run 1" was repeat-2 where repeat-1 is missing)
            plot_repeats(runs, Path(out) / f"fig14_{name}.png",
                         [f"seed {r['seed']}" for r in c["runs"]])
        write_text(Path(out) / "tune_table.json", doc)
        write_text(Path(out) / "tune_table.md", text)
    if as_json:
        emit(table)
    else:
        click.echo(text, nl=False)


@click.command("survey")
@click.option("--problems", type=bounded_int(1, limits.MAX_SURVEY_PROBLEMS), default=1000,
              show_default=True, help="Random problems (validate's trials, block counts cycled).")
@click.option("--blocks", "blocks_text", default="5-7", show_default=True,
              help="Block counts: a range like 5-7, or a list like 3,5.")
@click.option("--seed", type=SEED, default=0, show_default=True, help=SEED_HELP)
@click.option("--noise", type=NoiseSize(0.0, limits.MAX_EPSILON, unit="rad"), default=0.0,
              show_default=True, help="Exploration noise eps added to every joint command "
              "(as in training's episodes: train's --epsilon); 0: the noiseless episode.")
@click.option("--checkpoint", type=click.Path(dir_okay=False), default=None,
              callback=file_argument("checkpoint"),
              help="A `neurovm train` checkpoint: also run its tuned weights (Figures 11-13).")
@click.option("--gallery", type=bounded_int(0, limits.MAX_GALLERY), default=12,
              show_default=True, help="A GIF and a still for at most this many failures.")
@click.option("--out", "out_dir", required=True, type=OUT_DIR,
              help="Output folder (survey.json, table.md, gallery/, figures).")
@click.option("--workers", type=WORKERS, default=None,
              help="Worker processes [default: one per CPU this process may use].")
@click.option("--resume", is_flag=True, help="Continue the survey in --out, with the "
              "settings it was started with for every flag not given (one given must match "
              "them; --gallery may change); a rerun that gives them continues without it.")
@world_option(default=None, help_text=f"{limits.WORLD_HELP} [default: the checkpoint's world, "
              "else default].")
@json_option
def survey(problems, blocks_text, seed, noise, checkpoint, gallery, out_dir, workers, resume,
           world, as_json):
    """Where the compiled program fails (paper §4.2): every missing goal pair of N random
    problems classified by what happened physically; with --checkpoint, compiled vs tuned.
    A rerun with the same --out continues."""
    from neurovm.experiments.survey import CONFIG_FILE, SurveyConfig, run_survey
    from neurovm.experiments.survey_records import stored_settings

    blocks = tuple(block_range(blocks_text))
    world = None if world is None else world.spec
    if resume:  # the folder's settings where the command line leaves them out (docs36)
        ctx, stored = click.get_current_context(), stored_settings(Path(out_dir) / CONFIG_FILE)
        given = {name for name in ("problems", "blocks_text", "seed", "noise", "checkpoint",
                                   "gallery", "world")
                 if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE}
        problems = problems if "problems" in given else stored.get("problems", problems)
        blocks = blocks if "blocks_text" in given else tuple(stored.get("blocks", blocks))
        seed = seed if "seed" in given else stored.get("seed", seed)
        noise = noise if "noise" in given else stored.get("noise", noise)
        checkpoint = checkpoint if "checkpoint" in given else stored.get("checkpoint",
                                                                           checkpoint)
        gallery = gallery if "gallery" in given else stored.get("gallery", gallery)
        world = world if "world" in given else stored.get("world", world)
        if not (Path(out_dir) / CONFIG_FILE).exists():
            say(f"{show_path(out_dir)}: no survey to resume there; starting a new one")
    cfg = SurveyConfig(problems=problems, blocks=blocks, seed=seed,
                       noise=noise + 0.0,  # (-0.0 is 0: fuzz20 C6)
                       checkpoint=checkpoint, gallery=gallery,
                       world=world)
    check_restack_build()
    with progress_bar("problem", "survey") as progress:
        summary = run_survey(Path(out_dir), cfg, workers=workers, progress=progress, log=say)
        results_written()
    ran, trained = summary["config"]["world"], summary.get("trained_world")
    if trained is not None and trained != ran:  # (world35 X1: as evaluate says it, cmp34 X11)
        say(f"world: {ran} (the checkpoint's is {trained})")
    for label in summary["runs"]:
        t = summary["totals"][label]
        kinds = ", ".join(f"{k} {n}" for k, n in t["by_type"].items() if n) or "none"
        say(f"{label}: {t['problems_failed']}/{t['problems']} problems failed, "
            f"{t['failures']} failures ({kinds}); mean distance {t['mean_symbolic_distance']:.3f}")
    say(f"written to {show_path(out_dir)}")
    if as_json:
        emit({k: v for k, v in summary.items() if k != "records"})


COMMANDS = [validate, train, evaluate, explain, tune_table, survey]
