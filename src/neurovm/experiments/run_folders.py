"""The ``repeat-<r>/`` folders of a configuration, as ``neurovm train --repeats R`` writes
them (repeat r runs seed S + r): their numbers, and a warning for those a table leaves out."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

from neurovm.atomic import check_written_files
from neurovm.errors import NeurovmError, one_line, show_path

REPEAT = re.compile(r"repeat-([0-9]+)")  # a run of ``neurovm train --repeats``


class RunFolderWarning(UserWarning):
    """A repeats folder whose table leaves runs out: unfinished or missing repeats."""


def _warn_of_gaps(folder: Path, runs: list[Path]) -> None:
    """Say which repeats the table does not count (check15: a deleted repeat-0 went unsaid)."""

    done = {_repeat(r) for r in runs if r != folder}
    numbers = {int(m.group(1)) for d in folder.glob("repeat-*")
               if (m := REPEAT.fullmatch(d.name)) is not None and d.is_dir()}
    unfinished = ", ".join(map(str, sorted(numbers - done)))
    missing = ", ".join(str(r) for r in range(max(done, default=-1)) if r not in numbers)
    why = [f"repeat {unfinished} not finished (no summary.json)"] * bool(unfinished)
    why += [f"repeat {missing} missing"] * bool(missing)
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
    experiment's results, or lies anywhere inside one's folder (fuzz19 B2: RUN/figures;
    fuzz20 B1: RUN/figures/sub; only a `train --repeats` folder holds train runs, as
    repeat-<r>), a folder where it writes one of ``files``, a file where it writes one of
    ``folders``, or a ``folders`` it cannot write."""
    for name, maker, _ in EXPERIMENT_MARKS:
        if maker != command and (out / name).exists():
            raise NeurovmError(f"--out {show_path(out)} holds {name}, a `neurovm {maker}` "
                               f"folder: give `{command}` a folder of its own")
    where = out.resolve()
    for up in where.parents:
        mark = made_by(up)
        if mark is not None and not (mark[1] == "train --repeats" and command == "train"
                                     and up == where.parent and REPEAT.fullmatch(out.name)):
            raise NeurovmError(f"--out {show_path(out)} lies in a `neurovm {mark[1]}` folder "
                               f"({show_path(up)} holds {mark[0]}): give `{command}` a folder "
                               "of its own")
    check_written_files(out, files, folders)
