"""The ``repeat-<r>/`` folders of a configuration, as ``neurovm train --repeats R`` writes
them (repeat r runs seed S + r): their numbers, and a warning for those a table leaves out."""

from __future__ import annotations

import hashlib
import json
import os
import re
import warnings
from pathlib import Path

from neurovm.errors import NeurovmError, one_line, show, show_path
from neurovm.out_paths import check_written_files

REPEAT = re.compile(r"repeat-([0-9]+)")  # a run of ``neurovm train --repeats``


class RunFolderWarning(UserWarning):
    """A repeats folder whose table leaves runs out: unfinished or missing repeats."""


def _warn_of_gaps(folder: Path, runs: list[Path]) -> None:
    """Say which repeats the table does not count (check15: a deleted repeat-0 went unsaid)."""

    done = {_repeat(r) for r in runs if r != folder}
    entries = {int(m.group(1)): d.is_dir() for d in folder.glob("repeat-*")
               if (m := REPEAT.fullmatch(d.name)) is not None}
    numbers = {r for r, is_dir in entries.items() if is_dir}
    unfinished = ", ".join(map(str, sorted(numbers - done)))
    missing = ", ".join(str(r) for r in range(max(done, default=-1)) if r not in entries)
    files = ", ".join(f"repeat-{r}" for r in sorted(set(entries) - numbers))  # (fuzz24 C6:
    why = [f"repeat {unfinished} not finished (no summary.json)"] * bool(unfinished)  # unsaid)
    why += [f"repeat {missing} missing"] * bool(missing)
    why += [f"{files} not a folder"] * bool(files)
    if done and why:
        warnings.warn(RunFolderWarning(one_line(f"{show_path(folder)}: {'; '.join(why)}: the "
                                                f"table counts the {len(runs)} finished runs")))


def _repeat(run: Path) -> int:
    m = REPEAT.fullmatch(run.name)
    return int(m.group(1)) if m else 0


#: A file that marks a result folder as one experiment's: (name, what made it, a file that
#: must stand beside it for the mark to count: a project's own metrics.csv is no run).
EXPERIMENT_MARKS = (("trials.jsonl", "validate", None), ("metrics.csv", "train", "config.json"),
                    ("repeat-0", "train --repeats", None),
                    ("survey_config.json", "survey", None),
                    ("tune_table.md", "tune-table", None))  # fuzz20 B1: a table's folder too


def made_by(folder: Path) -> tuple[str, str] | None:
    """(the mark, the command) of the experiment whose results ``folder`` holds, or None."""
    return next(((n, m) for n, m, beside in EXPERIMENT_MARKS if (folder / n).exists()
                 and (beside is None or (folder / beside).exists())), None)


def check_result_folder(out: Path, command: str, files: tuple[str, ...] = (),
                        folders: tuple[str, ...] = ()) -> None:
    """Before ``command`` writes into ``out``: one line (NeurovmError) if it holds another
    experiment's results (or a subfolder of it does), or lies anywhere inside one's folder (fuzz19 B2: RUN/figures;
    fuzz20 B1: RUN/figures/sub; only a `train --repeats` folder holds train runs, as
    repeat-<r>), a folder where it writes one of ``files``, a file where it writes one of
    ``folders``, or a ``folders`` it cannot write."""
    for name, maker, _ in EXPERIMENT_MARKS:
        if maker != command and (out / name).exists():
            raise NeurovmError(f"--out {show_path(out)} holds {name}, a `neurovm {maker}` "
                               f"folder: give `{command}` a folder of its own")
    where = resolved(out)
    for up in where.parents:
        mark = made_by(up)
        if mark is not None and not (mark[1] == "train --repeats" and command == "train"
                                     and up == where.parent and REPEAT.fullmatch(out.name)):
            raise NeurovmError(f"--out {show_path(out)} lies in a `neurovm {mark[1]}` folder "
                               f"({show_path(up)} holds {mark[0]}): give `{command}` a folder "
                               "of its own")
    # (fuzz21 B2: a run in the folder made its subfolders' runs refuse their own --resume;
    # validate32 X6: a run two levels down was not looked for)
    if (found := _run_below(out, command)) is not None:
        raise NeurovmError(f"--out {show_path(out)} holds {show_path(found[0])}, a `neurovm "
                           f"{found[1][1]}` folder: give `{command}` a folder of its own (the "
                           "run inside could not be resumed)")
    check_written_files(out, files, folders)


def _run_below(out: Path, command: str, limit: int = 2_000) -> tuple[Path, tuple] | None:
    """The shallowest folder below ``out`` (at any depth, links not followed, at most
    ``limit`` folders looked at) that holds an experiment's results: its path relative to
    ``out`` and its mark; a ``train --repeats`` folder's own ``repeat-<r>`` runs excepted."""
    todo, seen = [Path()], 0
    while todo and seen < limit:
        here = todo.pop(0)
        try:
            children = sorted(c for c in (out / here).iterdir()
                              if c.is_dir() and not c.is_symlink())
        except OSError:  # (no folder yet, or one this user cannot list)
            continue
        for child in children:
            if not here.parts and command == "train --repeats" and REPEAT.fullmatch(child.name):
                continue
            seen += 1
            if (mark := made_by(child)) is not None:
                return here / child.name, mark
            todo.append(here / child.name)
    return None


#: What the runs of one configuration may differ in: the seed (repeat r runs S + r) and how
#: or where they ran; every other setting (the held-out check's sizes and the iterations
#: among them: the numbers compared) must be one (fuzz21 A3: 2 and 3 bases in one row).
FREE_SETTINGS = ("seed", "workers", "backend", "address", "heldout_every")


def refuse_in_use(run: Path) -> None:
    """A run folder another neurovm run holds (its ``.neurovm.lock`` locked) is being written:
    one line saying so (fuzz26 A15: tune-table on a run `train --resume` was working on said
    its summary and config disagreed, as if the folder were damaged)."""
    import fcntl
    import os
    import stat

    from neurovm.atomic import LOCK_FILE

    try:  # (not blocking: a FIFO there would wait for a writer, fuzz27 D3)
        fd = os.open(run / LOCK_FILE, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_NOFOLLOW", 0))
    except OSError:  # (no lock file: no run holds it)
        return
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # (no lock a run would take)
            return
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise NeurovmError(f"{show_path(run)}: a neurovm run is in progress there (it holds "
                           f"{LOCK_FILE}): wait for it to end") from None
    except OSError:  # (a file system without locks)
        pass
    finally:
        os.close(fd)


def check_one_configuration(folder: Path, runs: list[Path], configs: list[dict]) -> None:
    """One line (NeurovmError) where two runs of ``folder`` differ in a setting but those of
    FREE_SETTINGS: the table would count them as repeats of one configuration. (A config
    of another shape is the table's reading to refuse.)"""
    if not all(isinstance(c, dict) for c in configs):
        return
    configs = [normal_config(c) for c in configs]
    for run, cfg in zip(runs[1:], configs[1:]):
        keys = sorted({*configs[0], *cfg} - set(FREE_SETTINGS))
        diff = next((k for k in keys if configs[0].get(k) != cfg.get(k)), None)
        if diff is not None:
            raise NeurovmError(one_line(
                f"{show_path(folder)}: {show_path(runs[0].name)} ran {diff}="
                f"{show(configs[0].get(diff))} and {show_path(run.name)} {diff}="
                f"{show(cfg.get(diff))}: the runs of one folder are one configuration's "
                "(other settings: another folder)"))


def normal_config(cfg: dict) -> dict:
    """``cfg`` as this version writes it: a setting a run wrote before it existed (missing,
    or None then) is its default (the paper's VPG seed 1 in benchmarks/results:
    penalty_discount null), and the settings of one form in it (:func:`_one_form`)."""
    from dataclasses import MISSING, fields

    from neurovm.experiments.train_config import TrainConfig

    defaults = {f.name: f.default for f in fields(TrainConfig) if f.default is not MISSING}
    return _one_form({**defaults, **{k: v for k, v in cfg.items() if v is not None or
                                     defaults.get(k) is None}})


def refuse_one_run_twice(labels: list[str], entries: list[dict]) -> None:
    """One line where two configurations' folders hold one run: the same settings (but how
    or where it ran) and the same seed, which a deterministic run gives bit for bit (cmp34
    X9: a copied run in a folder of its own was tabled as a second configuration)."""
    seen: dict[str, tuple[str, object]] = {}
    for label, e in zip(labels, entries):
        if not isinstance(e.get("config"), dict):
            continue
        cfg = {k: v for k, v in normal_config(e["config"]).items()
               if k not in FREE_SETTINGS or k == "seed"}
        for r in e["runs"]:
            key = json.dumps({**cfg, "seed": r.get("seed")}, sort_keys=True, default=str)
            if key in seen and seen[key][0] != label:
                raise NeurovmError(one_line(
                    f"{seen[key][0]} and {label} both hold a run of one configuration and seed "
                    f"{show(r.get('seed'))}: one run counted twice (a copy?): give one"))
            seen.setdefault(key, (label, r.get("seed")))


def _one_form(cfg: dict) -> dict:
    """``cfg`` with the settings a run records in one form (the trainable connections'
    order, the per-connection rates and frozen patterns) as this version writes them, so a
    repeat an older version wrote (``tc=1e-3``, ``['ik', 'tc']``) is the same configuration
    as one written now (review of session 20); a config that is not one is left as it is."""
    from neurovm.experiments.train_config import TrainConfig

    try:
        now = TrainConfig.from_dict(cfg).as_dict()
    except Exception:  # (its reading is the table's to refuse)  # noqa: BLE001
        return cfg
    return {**cfg, **{k: now[k] for k in ("trainable", "lr_per_connection", "freeze_keys")}}


def resolved(folder: Path | str) -> Path:
    """``folder`` with its links followed, or one line where they go round in a loop (cli33
    X11: pathlib's RuntimeError "Symlink loop", a traceback of `tune-table LOOP`, before
    Python 3.13)."""
    try:
        return Path(folder).resolve()
    except (RuntimeError, OSError) as e:
        why = getattr(e, "strerror", None) or "its symbolic links go round in a loop"
        raise NeurovmError(f"{show_path(folder)}: cannot follow: {why}") from None


def figure_name(folder: Path | str) -> str:
    """The ``<name>`` of a configuration's ``fig14_<name>.png``: its folder's name, with
    ``_`` for characters other than letters, digits, ``-``, ``_`` and ``.``."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_"
                   for ch in resolved(folder).name)


def table_label(folder: Path | str) -> str:
    """A configuration's label in the table: its folder's name, of the folder as named
    (a link's own name), "." and ".." taken as the folders they are (fig32 X2: `.` was
    labelled with nothing, `runs/vpg/repeat-0/..` as "..", beside fig14_vpg.png)."""
    return Path(os.path.abspath(folder)).name


def check_folders(folders: list[Path | str]) -> list[str]:
    """One line for a folder given twice, or two folders that would share a label in the
    table or a Figure 14 file (each configuration needs a folder name of its own); returns
    their labels (:func:`table_label`)."""
    if isinstance(folders, (str, bytes)) or hasattr(folders, "__fspath__"):  # (fuzz17 B2)
        raise TypeError(f"folders must be a list of folders, got one {type(folders).__name__}")
    for f in folders:  # (fuzz24 C2: None and 5 were pathlib's TypeError)
        if not isinstance(f, (str, Path)):
            raise TypeError(f"folders must be paths, got {f!r:.40}")
    if any(not str(f).strip() for f in folders):  # (fuzz22 C5: '' read the working folder)
        raise NeurovmError("a FOLDER is an empty name: give a training run's folder")
    own = "; give each configuration a folder of its own name"
    seen: dict[tuple[str, object], Path | str] = {}
    for f in folders:
        label, name = table_label(f), figure_name(f)
        for key, why in ((("folder", resolved(f)), "the same folder, given twice"),
                         (("label", label), f"both labelled {label!r} in the table{own}"),
                         (("figure", name), f"both drawn in fig14_{name}.png{own}")):
            if key in seen:
                raise NeurovmError(one_line(f"{show_path(seen[key])} and {show_path(f)}: {why}"))
            seen[key] = f
    where = {resolved(f): f for f in folders}
    for f in folders:  # (fuzz16 B5: `rep rep/repeat-0` counted that run twice)
        inner = next((where[p] for p in resolved(f).parents if p in where), None)
        if inner is not None:
            raise NeurovmError(one_line(f"{show_path(f)} lies inside {show_path(inner)}, whose "
                                        "runs it is: give one of the two"))
    return [table_label(f) for f in folders]


#: what a held-out check's episodes depend on besides the weights: its problems and noise,
#: and the NVM's precision (cmp34 X6: a float64 run's compiled W(0) moves its joints by about
#: 1e-7 rad from a float32 one's, which contacts amplify: its episodes are other episodes)
CHECK_SETTINGS = ("heldout_problems", "heldout_noisy", "blocks", "bases", "world", "epsilon",
                  "dtype")


def warn_of_unpaired(labels: list[str], configs: list[dict]) -> None:
    """A warning where two configurations of one table were checked on different held-out
    episodes (tune33 X3: a check of 3 problems beside one of 64, or --epsilon 0.03 beside
    the paper's 0.0174, were set side by side as paired comparisons without a word)."""
    from dataclasses import fields

    from neurovm.experiments.train_config import TrainConfig

    if not all(isinstance(c, dict) for c in configs):
        return
    default = {f.name: list(f.default) if isinstance(f.default, tuple) else f.default
               for f in fields(TrainConfig)}  # (a setting older runs lack: its default)
    checks = [{k: default[k] if c.get(k) is None else c[k] for k in CHECK_SETTINGS}
              for c in configs]
    for label, check in zip(labels[1:], checks[1:]):
        diff = next((k for k in CHECK_SETTINGS if checks[0][k] != check[k]), None)
        if diff is not None:
            warnings.warn(RunFolderWarning(one_line(
                f"{labels[0]} and {label} were checked on different held-out episodes "
                f"({diff} {show(checks[0][diff])} and {show(check[diff])}): their rows "
                "are not a paired comparison, read them apart")))


def check_record(heldout: dict) -> dict:
    """What a table row keeps of a run's held-out check beside its statistics: how often each
    weight set's NVM did not halt (X6), and a SHA-256 of compiled W(0)'s episodes, which one
    check gives every run bit for bit (X7)."""
    compiled = (heldout.get("episodes") or {}).get("compiled")
    digest = None if compiled is None else hashlib.sha256(
        json.dumps(compiled, sort_keys=True).encode()).hexdigest()
    return {"machine_did_not_halt": heldout.get("machine_did_not_halt", {}),
            "compiled_episodes_sha256": digest}


def _warn_of_other_baselines(labels: list[str], entries: list[dict]) -> None:
    """(tune33 X7) Runs of one held-out check (its settings and the dtype) whose compiled W(0)
    episodes differ were not run on one physics and one W(0): another version's runs (the
    motion changed since some were made) or an edited file; their rows were set side by
    side as one paired comparison."""
    seen: dict = {}
    for label, e in zip(labels, entries):
        c = e["config"] if isinstance(e.get("config"), dict) else {}
        key = json.dumps([c.get(k) for k in CHECK_SETTINGS], default=str)
        for r in e["runs"]:
            if (digest := r.get("compiled_episodes_sha256")) is None:
                continue
            first = seen.setdefault(key, (label, r["seed"], digest))
            if first[2] != digest:
                warnings.warn(RunFolderWarning(one_line(
                    f"{first[0]}, seed {first[1]}, and {label}, seed {r['seed']}: one held-out "
                    "check, but compiled W(0)'s episodes differ (runs of another neurovm "
                    "version, or an edited summary?): their rows are not a paired comparison")))
                return


def table_warnings(labels: list[str], entries: list[dict]) -> None:
    """What a table's rows do not say: configurations checked on other episodes
    (:func:`warn_of_unpaired`), and runs whose NVM did not halt on some held-out problems
    (tune33 X6: a tuned machine that faulted read as a smaller movement penalty, and the
    table, which says nothing of it, counted the noiseless-penalty target met)."""
    warn_of_unpaired(labels, [e["config"] for e in entries])
    _warn_of_other_baselines(labels, entries)
    for label, e in zip(labels, entries):
        for r in e["runs"]:
            stops = r.get("machine_did_not_halt") or {}
            said = " and ".join(f"{n} with the {w} weights" for w, n in stops.items() if n)
            if said:
                warnings.warn(RunFolderWarning(one_line(
                    f"{label}, seed {r['seed']}: the NVM did not halt (a fault or the tick "
                    f"limit) on {said} of its {r['heldout_problems']} held-out problems: those "
                    "episodes end where it stopped, so a smaller penalty there is no better "
                    "motion")))
