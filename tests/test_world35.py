"""Held-out campaign world35: the world and noise options as every command that takes them
reads them (--world, --blocks against the bases, --noise), their record in a results folder
and their physical outcome (one family per section, X1, X2, ...)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from clihelp import assert_one_line_error, invoke


def world_checkpoint(tmp_path: Path, world: str, bases: int = 3) -> Path:
    """A complete checkpoint of one iteration (compiled weights) trained in ``world``."""
    import torch

    from neurovm.experiments.checkpoint import new_state, save_checkpoint
    from neurovm.experiments.train import TrainConfig, network

    cfg = TrainConfig(iterations=1, problems=1, episodes=3, blocks=(2,), bases=bases,
                      world=world)
    state = new_state(cfg, network(bases, "float32"))
    for p in state.params.values():
        p.grad = torch.zeros_like(p)
    state.optimizer.step()
    state.iteration = 1
    path = tmp_path / f"ck-{bases}.pt"
    save_checkpoint(path, state)
    return path


SURVEY = ["survey", "--problems", "1", "--blocks", "2", "--gallery", "0", "--workers", "1"]
HARD = "servo_bias=0.04,grip_bias=0.025"


# ------------------------------------------------ X1: survey --checkpoint in another world
# `evaluate` of a checkpoint in a world other than its own says so (text, `world` and
# `trained_world`: cmp34 X11); `survey --checkpoint` with another --world said nothing
# anywhere: not in its text, not in survey.json, not in table.md's title, so a hard-world
# checkpoint surveyed in the default world read as one surveyed where it was trained.

@pytest.mark.parametrize("trained,ran", [("hard", "default"), ("default", "hard")])
def test_x1_survey_names_the_checkpoints_world_where_it_runs_in_another(tmp_path, trained,
                                                                        ran):
    from neurovm.sim.perturb import parse_world

    ck = world_checkpoint(tmp_path, trained)
    out = tmp_path / "s"
    code, stdout, err = invoke(*SURVEY, "--checkpoint", str(ck), "--world", ran, "--out",
                               str(out), "--json")
    assert code == 0, err
    t, r = parse_world(trained).spec, parse_world(ran).spec
    assert f"world: {r} (the checkpoint's is {t})" in err
    summary = json.loads((out / "survey.json").read_text())
    assert summary["trained_world"] == t and summary["config"]["world"] == r
    assert json.loads(stdout)["trained_world"] == t
    title = (out / "table.md").read_text().splitlines()[0]
    assert f"the checkpoint was trained in world {t}" in title


def test_x1_survey_in_the_checkpoints_own_world_says_no_more(tmp_path):
    ck = world_checkpoint(tmp_path, "hard")
    out = tmp_path / "s"
    code, _, err = invoke(*SURVEY, "--checkpoint", str(ck), "--out", str(out))  # its own
    assert code == 0, err
    assert "the checkpoint's is" not in err
    summary = json.loads((out / "survey.json").read_text())
    assert summary["trained_world"] == summary["config"]["world"] == HARD
    assert "trained in world" not in (out / "table.md").read_text()


# ------------------------------------------------- X2: more blocks than bases, one wording
# The rule is one (the program puts every block on the ground once: at most one block per
# base), and validate, survey, train, evaluate and demo said it five ways: "block counts must
# be within 2..7 (7 bases: ...)", "--blocks 8 does not fit 7 bases: ... give --blocks 7 or
# fewer", "--blocks 8 needs at least as many --bases" (train, demo: no count of the bases),
# "--blocks 8 does not fit the checkpoint's 3 bases" (evaluate: no way out named).

def _fit_line(blocks: str, bases: int, whose: str = "", more: str = "") -> str:
    fewer = f"--blocks {bases}" + (" or fewer" if bases > 2 else "")
    return (f"neurovm: error: --blocks {blocks} does not fit {bases} bases{whose}: the program "
            f"needs a free ground spot per block; give {fewer}{more}")


@pytest.fixture(scope="module")
def checkpoint3(tmp_path_factory):
    return world_checkpoint(tmp_path_factory.mktemp("ck"), "default", bases=3)


@pytest.mark.parametrize("blocks", ["8", "3,9", "2-8"])
def test_x2_every_command_says_more_blocks_than_bases_in_one_wording(tmp_path, checkpoint3,
                                                                     blocks):
    top = max(int(b) for b in blocks.replace("-", ",").split(","))
    shown = ",".join(map(str, range(2, 9))) if blocks == "2-8" else blocks
    out = str(tmp_path / "o")
    cases = [
        (["validate", "--blocks", blocks, "--trials", "1", "--out", out], _fit_line(shown, 7)),
        (["survey", "--blocks", blocks, "--problems", "1", "--out", out], _fit_line(shown, 7)),
        (["survey", "--blocks", blocks, "--checkpoint", str(checkpoint3), "--problems", "1",
          "--out", out], _fit_line(shown, 3, " (the checkpoint's)")),
        (["evaluate", str(checkpoint3), "--blocks", blocks, "--problems", "1"],
         _fit_line(shown, 3, " (the checkpoint's)")),
        (["train", "--blocks", blocks, "--bases", "3", "--out", out],
         _fit_line(shown, 3, more=f" or --bases {top} or more")),
    ]
    if "," not in blocks and "-" not in blocks:
        cases.append((["demo", "--blocks", blocks, "--bases", "3", "--sim", "none"],
                      _fit_line(shown, 3, more=f" or --bases {top} or more")))
    for args, line in cases:
        assert assert_one_line_error(*_ce(invoke(*args))) == line, args
    assert not Path(out).exists()


def test_x2_two_bases_offer_two_blocks_only():
    from neurovm.blocks.machine import check_blocks_fit
    from neurovm.errors import NeurovmError

    with pytest.raises(NeurovmError) as e:
        check_blocks_fit((3,), 2, bases_flag=True)
    assert "neurovm: error: " + str(e.value) == _fit_line("3", 2, more=" or --bases 3 or more")
    check_blocks_fit((2, 3), 3)  # fits: nothing said


def _ce(result):
    code, _, err = result
    return code, err


# ---------------------------------------- X3: a survey folder's refusal names what it holds
# A rerun of `survey` on a folder made with other settings was refused as "holds a survey with
# other settings (world)": which world the folder holds, and so what to give to continue it,
# was not said, where validate's refusal names the folder's --world and --seed and train's its
# setting (`the run in this folder has world='...'`).

@pytest.fixture(scope="module")
def hard_survey(tmp_path_factory):
    out = tmp_path_factory.mktemp("sv") / "s"
    code, _, err = invoke(*SURVEY, "--world", "hard", "--out", str(out))
    assert code == 0, err
    return out


@pytest.mark.parametrize("args,was,now", [
    (["--world", "default"], f"world {HARD}", "world default"),
    ([], f"world {HARD}", "world default"),
    (["--world", "servo_offset=0.01"], f"world {HARD}", "world servo_offset=0.01"),
    (["--world", "hard", "--noise", "0.01"], "noise 0.0", "noise 0.01"),
    (["--world", "hard", "--seed", "3"], "seed 0", "seed 3"),
    (["--world", "default", "--seed", "3"], f"seed 0, world {HARD}", "seed 3, world default"),
])
def test_x3_a_survey_folder_of_other_settings_says_what_it_holds(hard_survey, args, was, now):
    before = (hard_survey / "survey.json").read_bytes()
    line = assert_one_line_error(*_ce(invoke(*SURVEY, *args, "--out", str(hard_survey))))
    assert f"it was made with {was}, this run asks for {now}; use another --out" in line, line
    assert (hard_survey / "survey.json").read_bytes() == before
    code, _, err = invoke(*SURVEY, "--world", "hard", "--out", str(hard_survey))  # its own
    assert code == 0, err


def test_x3_other_block_counts_are_named_as_the_flag_takes_them(hard_survey):
    line = assert_one_line_error(*_ce(invoke(
        "survey", "--problems", "1", "--blocks", "2,3", "--gallery", "0", "--world", "hard",
        "--out", str(hard_survey))))
    assert "(blocks): it was made with blocks 2, this run asks for blocks 2,3;" in line


# --------------------------------------------------- X4: --noise, two meanings of one flag
# `survey --noise EPS` is the noise's size (rad), which `train` calls --epsilon; `train
# --noise` is its kind (independent, antithetic). Each refused the other's meaning as junk
# ("'0.03' is not one of 'independent', 'antithetic'", "'antithetic' is not a number"), with
# no word that the flag means something else here or which flag to use.

@pytest.mark.parametrize("value", ["0.03", "1e-3", " 0.5"])
def test_x4_a_size_given_to_train_noise_names_epsilon(tmp_path, value):
    line = assert_one_line_error(*_ce(invoke("train", "--noise", value, "--out",
                                             str(tmp_path / "t"))))
    assert f"{value.strip()} is a size: train's --noise is the noise's kind (independent, " \
           "antithetic); its size is --epsilon (rad), which survey calls --noise" in line
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("value", ["antithetic", "independent"])
def test_x4_a_kind_given_to_survey_noise_names_its_meaning(tmp_path, value):
    line = assert_one_line_error(*_ce(invoke(*SURVEY, "--noise", value, "--out",
                                             str(tmp_path / "s"))))
    assert f"'{value}' is a kind of noise (train's --noise); survey's --noise is the noise's " \
           "size eps in rad, as train's --epsilon (0: none)" in line
    assert not (tmp_path / "s").exists()


def test_x4_other_junk_keeps_its_message_and_the_helps_name_each_other(tmp_path):
    line = assert_one_line_error(*_ce(invoke("train", "--noise", "banana", "--out",
                                             str(tmp_path / "t"))))
    assert "'banana' is not one of 'independent', 'antithetic'" in line
    line = assert_one_line_error(*_ce(invoke(*SURVEY, "--noise", "nan", "--out",
                                             str(tmp_path / "s"))))
    assert "'nan' is not a number" in line
    helps = {c: " ".join(invoke(c, "--help")[1].split()) for c in ("train", "survey")}
    assert "its size is --epsilon (survey's --noise)" in helps["train"]
    assert "train's --epsilon" in helps["survey"]


# ------------------------------------------------------ X5: one --world in every --help
# validate's --help listed the setting's keys; evaluate's and survey's said "(as --world of
# validate)", and train's (metavar TEXT, where the others say SETTING) named no key either:
# the keys of the option a command takes were in another command's help.

@pytest.mark.parametrize("command", ["validate", "train", "evaluate", "survey"])
def test_x5_every_world_help_names_the_presets_and_keys(command):
    from neurovm import limits
    from neurovm.sim.perturb import KEYS, PRESETS

    assert limits.WORLD_KEYS == KEYS  # the help's keys are the setting's, in its order
    code, out, _ = invoke(command, "--help")
    assert code == 0
    text = " ".join(out.split())
    assert "--world SETTING Perturbations of the PyBullet world: a preset " \
           f"({', '.join(PRESETS)})" in text
    assert f"keys {', '.join(KEYS)})" in text
    assert "as --world of validate" not in text


# --------------------------------------------- X6: extremes together start a fallen task
# Each WORLD_BOUNDS bound was chosen with the other keys neutral (kin32 X4: past them the start
# stacks fell apart at the reset). Accepted keys at their extremes together still do: cubes
# as slippery as accepted (friction_scale 0.05) on towers as misaligned as accepted slide off
# in the reset's settling, and the episode is scored against a start the world never held.
# No bound of one key can exclude it (each alone holds), so the README says it and names
# what holds and what does not; this checks the measured seeds it quotes.

EXTREMES = "size_spread=0.1,base_jitter=0.004,yaw_jitter=0.785"


@pytest.mark.parametrize("spec,seed,lost", [
    (f"{EXTREMES},friction_scale=0.05", 48, {("b3", "b4"), ("b4", "b5")}),
    (f"{EXTREMES},friction_scale=0.05", 50, {("b4", "b5")}),
    (EXTREMES, 48, set()),
    (EXTREMES, 50, set()),
])
def test_x6_the_readmes_fallen_starts_are_the_worlds(spec, seed, lost):
    from neurovm.blocks.distance import on_top_pairs
    from neurovm.blocks.problem import pairs_of_relation
    from neurovm.sim.perturb import parse_world
    from neurovm.sim.world import World

    start = [["b0", "b1", "b2"], [], ["b3", "b4", "b5"], [], ["b6"], [], []]
    with World(7, setting=parse_world(spec)) as w:
        w.reset(start, seed=seed)
        assert on_top_pairs(start) - set(pairs_of_relation(w.on_top())) == lost
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    assert "several keys at their extremes together can still start a task the world does " \
           "not hold (world35 X6" in readme
    assert "(world seeds 48 and 50: b4 slid off b3, or b5 off b4)" in readme


# ------------------------------------------- X7: a trial line's world is a written setting
# trials.jsonl's `world` was only checked to be text: a line saying "hard" (validate writes the
# setting out: servo_bias=0.04,grip_bias=0.025), "servo_bias=5" (out of range), "banana" or
# "default" (never written) was read as a record, and `validate --resume --world hard` was
# then told the file "was written with --world hard, not servo_bias=...: resume with the same
# --world": the very flag it had given. Now such a line is refused as junk, as every other
# field of a record is.

@pytest.fixture(scope="module")
def hard_validation(tmp_path_factory):
    out = tmp_path_factory.mktemp("va") / "v"
    code, _, err = invoke("validate", "--blocks", "2", "--trials", "1", "--workers", "1",
                          "--world", "hard", "--out", str(out))
    assert code == 0, err
    return out


@pytest.mark.parametrize("world", ["hard", "servo_bias=5", "banana", "default",
                                   f" {HARD}", "grip_bias=0.025,servo_bias=0.04", 5, None])
def test_x7_a_trial_line_whose_world_is_no_written_setting_is_refused(hard_validation,
                                                                       tmp_path, world):
    import shutil

    out = tmp_path / "v"
    shutil.copytree(hard_validation, out)
    path = out / "trials.jsonl"
    rec = json.loads(path.read_text())
    assert rec["world"] == HARD
    rec["world"] = world
    path.write_text(json.dumps(rec) + "\n")
    before = path.read_bytes()
    line = assert_one_line_error(*_ce(invoke(
        "validate", "--blocks", "2", "--trials", "1", "--workers", "1", "--world", "hard",
        "--resume", "--out", str(out))))
    assert "world must be a setting as validate writes one" in line, line
    assert "resume with the same --world" not in line
    assert path.read_bytes() == before


def test_x7_the_written_line_resumes(hard_validation, tmp_path):
    import shutil

    out = tmp_path / "v"
    shutil.copytree(hard_validation, out)
    code, _, err = invoke("validate", "--blocks", "2", "--trials", "1", "--workers", "1",
                          "--world", "hard", "--resume", "--out", str(out))
    assert code == 0, err
    assert f"World: {HARD}." in err


# ------------------------------------------------- X8: antithetic pairs of an odd count
# README: `--noise antithetic` runs the noisy episodes "in pairs (z, -z)"; at the default
# `--episodes 16` there are 15 noisy episodes, and the 15th has no mirror (rl.antithetic_noise
# leaves it out), which the README did not say.

@pytest.mark.parametrize("episodes,pairs,lone", [(16, 7, True), (17, 8, False), (3, 1, False),
                                                 (4, 1, True)])
def test_x8_antithetic_noise_pairs_all_but_an_odd_count_s_last(episodes, pairs, lone):
    import numpy as np

    from neurovm.experiments import tuning
    from neurovm.experiments.train_config import TrainConfig

    cfg = TrainConfig(episodes=episodes, noise="antithetic", blocks=(3,), bases=3)
    z = tuning.exploration_noise(cfg, np.random.default_rng(0), episodes - 1, 5)
    assert z.shape == (episodes - 1, 5, 6)
    for k in range(pairs):
        assert np.array_equal(z[2 * k + 1], -z[2 * k])
    assert (len(z) % 2 == 1) == lone
    if lone:  # its own draw: the mirror of no episode
        assert not any(np.array_equal(z[-1], -z[i]) for i in range(len(z) - 1))
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    assert "default `--episodes 16`'s 15, leaves the last one unpaired" in readme
