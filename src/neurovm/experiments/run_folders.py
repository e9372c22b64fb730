"""The ``repeat-<r>/`` folders of a configuration, as ``neurovm train --repeats R`` writes
them (repeat r runs seed S + r): their numbers, and a warning for those a table leaves out."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

from neurovm.errors import one_line, show_path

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
