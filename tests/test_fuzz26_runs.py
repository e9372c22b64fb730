"""fuzz26's findings on training runs and their folders: a run's own checkpoint that no
reader took, a resumed run's missing held-out point, PPO flags typed at their defaults with
VPG, list flags with an empty item, and tune-table on a folder a run is writing."""

from __future__ import annotations

import json

from clihelp import assert_one_line_error, invoke

TINY = ["--problems", "1", "--episodes", "3", "--blocks", "2", "--bases", "2", "--workers", "1"]


def _train(out, *extra: str) -> tuple[int, str, str]:
    return invoke("train", *TINY, "--out", str(out), *extra)


def test_a_connection_no_episode_recalls_leaves_a_checkpoint_every_reader_takes(tmp_path):
    """A2: `--trainable next` on two blocks got no gradient (no episode recalls `next`), so
    Adam kept no moments, and explain, evaluate and `train --resume` refused the run's own
    checkpoint as damaged ("adam's state is empty after 1 iterations")."""
    out = tmp_path / "a2"
    args = ("--heldout-problems", "0", "--trainable", "next")
    code, _, err = _train(out, "--iterations", "1", *args)
    assert code == 0, err
    code, _, err = _train(out, "--iterations", "2", *args, "--resume")
    assert code == 0, err
    assert json.loads((out / "summary.json").read_text())["iterations"] == 2
    code, text, err = invoke("explain", str(out / "checkpoint.pt"))
    assert code == 0 and "next" in text, err


def test_a_finished_run_resumed_further_keeps_its_periodic_held_out_points(tmp_path):
    """A9: a run of 2 iterations with --heldout-every 1 had only the end-of-run check at 2;
    resumed to 3 it never wrote heldout/iteration-2.json, which the run of 3 has. The same
    files now, and the same numbers (a run is deterministic; only timings differ)."""
    held = ("--heldout-problems", "1", "--heldout-noisy", "0", "--heldout-every", "1")
    assert _train(tmp_path / "full", "--iterations", "3", *held)[0] == 0
    assert _train(tmp_path / "res", "--iterations", "2", *held)[0] == 0
    assert _train(tmp_path / "res", "--iterations", "3", *held, "--resume")[0] == 0
    names = sorted(p.name for p in (tmp_path / "full" / "heldout").iterdir())
    assert names == ["iteration-1.json", "iteration-2.json"]
    assert sorted(p.name for p in (tmp_path / "res" / "heldout").iterdir()) == names

    def numbers(path):
        check = json.loads(path.read_text())
        return {k: v for k, v in check.items() if "seconds" not in k}

    for name in names:
        assert numbers(tmp_path / "full" / "heldout" / name) == numbers(
            tmp_path / "res" / "heldout" / name)


def test_ppo_flags_at_their_defaults_and_empty_list_items_are_refused(tmp_path):
    """A10: `--algo vpg --ppo-clip 0.2 --ppo-epochs 4` was taken (the defaults), 0.3 refused;
    A17: `--lr-per-connection ,`, a trailing `ik=0.001,` and `--freeze-keys 'ik=tc*,'` were
    taken, while `--trainable 'ik,'` is refused."""
    base = ["--iterations", "1", "--heldout-problems", "0"]
    for extra, needle in ((["--ppo-clip", "0.2"], "--ppo-clip is PPO's: it needs --algo ppo"),
                          (["--ppo-epochs", "4"], "--ppo-epochs is PPO's"),
                          (["--lr-per-connection", ","], "--lr-per-connection: an empty item"),
                          (["--lr-per-connection", "ik=0.001,"], "an empty item in 'ik=0.001,'"),
                          (["--freeze-keys", "ik=tc*,"], "--freeze-keys: an empty item")):
        out = tmp_path / "x"
        assert_one_line_error(*_train(out, *base, *extra)[::2], needle)
        assert not out.exists()  # (refused before the folder is made)
    code, _, err = _train(tmp_path / "ppo", *base, "--algo", "ppo", "--ppo-clip", "0.2")
    assert code == 0, err
    # A17: a run that freezes every key of every trained connection can change no recall
    out = tmp_path / "frozen"
    assert_one_line_error(*_train(out, *base, "--trainable", "ik", "--freeze-keys", "ik=*")[::2],
                          "--freeze-keys freezes every key of ik")
    assert not out.exists()
    code, _, err = _train(out, *base, "--trainable", "ik,next", "--freeze-keys", "ik=*")
    assert code == 0, err


def test_tune_table_on_a_run_in_progress_says_so(tmp_path):
    """A15: tune-table on a folder `train --resume` was writing said "config.iterations 1 is
    not its run's config.json (15)", as if the folder were damaged. A held lock now says a
    run is in progress; released, the table is made."""
    from neurovm.atomic import folder_lock

    out = tmp_path / "run"
    assert _train(out, "--iterations", "1", "--heldout-problems", "0")[0] == 0
    with folder_lock(out):  # (a second open file description: as another process's lock)
        assert_one_line_error(*invoke("tune-table", str(out))[::2],
                              "a neurovm run is in progress there")
    code, text, err = invoke("tune-table", str(out))
    assert code == 0 and "run" in text, err
