"""The survey's pictures: the failure gallery and Figures 11-13 (paper §4.2); and its
``table.md`` (:func:`survey_table`).

Rendering costs about 60 ms a frame (320x240, PyBullet's software renderer), so only the
failing episodes are replayed, from the commands ``problems.jsonl`` kept (the same
commands and the same world: the same episode, step for step), and only a window of
physics steps around the moment each failure went wrong is filmed, every FRAME_EVERY-th
step. Files already there are not rendered again (a resumed survey).

- ``gallery/P-K-TYPE.gif`` and ``.png``: failure K of problem P (compiled weights): the
  window and the still at the failure's step; with a checkpoint also
  ``gallery/tuned-P-K-TYPE.*`` for the tuned weights' failures.
- with a checkpoint: ``fig13_failure_types.png`` (counts by type, compiled vs tuned),
  ``fig11_fixed_case.gif`` (compiled | tuned, side by side, on a problem tuning fixed),
  ``fig12ab_trajectories.png`` (the gripper in 3-D, RVM and tuned NVM on that problem,
  with a zoom on the failing grasp), ``fig12c_phase_penalties.png`` (mean movement
  penalty per problem by motion phase, compiled vs tuned).
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from neurovm.blocks.problem import Problem
from neurovm.experiments.failures import FAILURE_TYPES, PHASES
from neurovm.experiments.plots import save_figure

FRAME_EVERY = 6  # physics steps between frames (40 frames per simulated second)
WINDOW_STEPS = 240  # filmed steps either side of the failure (1 s)
GALLERY_DIR = "gallery"
FIG11, FIG12AB, FIG12C, FIG13 = ("fig11_fixed_case.gif", "fig12ab_trajectories.png",
                                 "fig12c_phase_penalties.png", "fig13_failure_types.png")
COLOURS = {"compiled": "tab:orange", "tuned": "tab:green", "rvm": "tab:blue"}
#: a picture's name in gallery/ (write_gallery's): [tuned-]P-K-TYPE.gif or .png
GALLERY_FILE = re.compile(rf"(?:tuned-)?[0-9]{{5,}}-[0-9]+-"
                          rf"(?:{'|'.join(map(re.escape, FAILURE_TYPES))})\.(?:gif|png)")


class WindowRecorder:
    """A rollout recorder that films windows of physics steps and stills at given steps.

    ``windows``: ``(first, last, still)`` steps (0-based over the episode); every
    ``every``-th step of each window becomes a frame of ``frames[k]`` and step ``still``
    becomes ``stills[k]``. Frames carry the start/goal strip under the scene.
    """

    def __init__(self, world, windows: list[tuple[int, int, int]], problem: Problem,
                 every: int = FRAME_EVERY, width: int = 320, height: int = 240) -> None:
        from neurovm.sim.render import towers_strip

        self.world, self.windows, self.every = world, windows, every
        self.width, self.height = width, height
        self.frames: list[list[np.ndarray]] = [[] for _ in windows]
        self.stills: list[np.ndarray | None] = [None] * len(windows)
        self._strip = towers_strip(problem.start, problem.goal, width)
        self._step = -1

    def on_step(self, i: int) -> None:
        self._step += 1
        s = self._step
        film = [k for k, (lo, hi, _) in enumerate(self.windows)
                if lo <= s <= hi and (s - lo) % self.every == 0]
        still = [k for k, (_, _, at) in enumerate(self.windows) if at == s]
        if not film and not still:
            return
        from neurovm.sim.render import render_still

        frame = np.concatenate([render_still(self.world, self.width, self.height),
                                self._strip], axis=0)
        for k in film:
            self.frames[k].append(frame)
        for k in still:
            self.stills[k] = frame

    __call__ = on_step

    def finish(self) -> None:
        """A window that no step reached (an episode of no motion: a faulted machine's, or
        one shorter than the window) gets the scene as it ends, as its frame and still
        (valid22 A5: the gallery's GIF had no frame, a traceback)."""
        from neurovm.sim.render import render_still

        if any(not f for f in self.frames) or any(s is None for s in self.stills):
            frame = np.concatenate([render_still(self.world, self.width, self.height),
                                    self._strip], axis=0)
            self.frames = [f or [frame] for f in self.frames]
            self.stills = [frame if s is None else s for s in self.stills]


def save_gif(path: Path, frames: list[np.ndarray], every: int = FRAME_EVERY) -> None:
    from neurovm.sim.render import write_image

    write_image(path, np.stack(frames), ".gif", duration=1000 * every / 240, loop=0)


def save_png(path: Path, image: np.ndarray) -> None:
    from neurovm.sim.render import write_image

    write_image(path, image, ".png")


def _window(step: int | None, steps: int) -> tuple[int, int, int]:
    at = steps - 1 if step is None else int(step)
    return max(0, at - WINDOW_STEPS), min(steps - 1, at + WINDOW_STEPS), at


def replay(rec: dict, label: str, cfg, windows: list[tuple[int, int, int]]):
    """Problem ``rec``'s episode with ``label``'s kept commands, filming ``windows``."""
    from neurovm.experiments.survey import survey_noise, survey_rollout, world_args

    problem = Problem.from_json(rec["problem"])
    joints = np.asarray(rec[label]["joints"], dtype=np.float64)
    made: list[WindowRecorder] = []

    def recorder(world):
        made.append(WindowRecorder(world, windows, problem))
        return made[-1]

    ro = survey_rollout(problem, joints, noise=survey_noise(cfg, rec["index"], len(joints)),
                        recorder=recorder, **world_args(cfg, rec["index"]))
    made[0].finish()
    return ro, made[0]


def write_pictures(out: Path, cfg, records: list[dict],
                   log: Callable[[str], None] | None = None) -> dict:
    """The gallery, and with a checkpoint Figures 11-13; what survey.json says of them."""
    res: dict = {"gallery": write_gallery(out, cfg, records, log)}
    if cfg.checkpoint is None:
        return res
    res["gallery_tuned"] = write_gallery(out, cfg, records, log, "tuned")
    fig13(records, out / FIG13, _note(cfg))
    fig12c(records, out / FIG12C, _note(cfg))
    res["figures"] = {"fig13": FIG13, "fig12c": FIG12C}
    case = fixed_case(records)
    if case is None:
        res["fixed_case"] = None
        res["fixed_case_note"] = ("no problem that the compiled weights fail and the tuned "
                                  "weights solve: Figures 11 and 12A/B are not drawn")
        return res
    rec, failure = case
    res["fixed_case"] = {"index": rec["index"], "failure": failure}
    if not (out / FIG11).is_file() or not (out / FIG12AB).is_file():
        if log:
            log(f"survey: Figures 11 and 12A/B on problem {rec['index']}")
        fig11(rec, failure, cfg, out / FIG11)
        fig12ab(rec, failure, cfg, out / FIG12AB)
    res["figures"].update({"fig11": FIG11, "fig12ab": FIG12AB})
    return res


def _note(cfg) -> str | None:
    """What Figures 12C and 13 say above them of a survey not in the noiseless default
    world (fig32 X7: as its table.md's title does)."""
    parts = ([f"noise {cfg.noise} rad"] if cfg.noise else []) + (
        [] if cfg.world in (None, "default") else [f"world {cfg.world}"])
    return ", ".join(parts) or None


def picture_names(out: Path, cfg) -> tuple[str, ...]:
    """The pictures a survey in ``out`` may write, for the folder's check before its work
    (fuzz26 A15: a folder named as a gallery GIF was listed as the GIF): Figures 11-13 with
    a checkpoint, and what in ``gallery/`` is named as a picture of it (a new one's name
    has nothing in its way)."""
    names = (FIG11, FIG12AB, FIG12C, FIG13) if cfg.checkpoint is not None else ()
    folder = out / GALLERY_DIR
    if folder.is_dir() and not folder.is_symlink():
        names += tuple(f"{GALLERY_DIR}/{f.name}" for f in sorted(folder.iterdir())
                       if GALLERY_FILE.fullmatch(f.name))
    return names


def remove_unlisted(out: Path, summary: dict) -> None:
    """Remove the gallery's pictures that ``summary`` (survey.json, written) no longer lists
    (fuzz26 A6: a rerun with a smaller --gallery left the earlier run's): only files named
    as its pictures, never others a user put there."""
    listed = {e[k].removeprefix(f"{GALLERY_DIR}/") for g in ("gallery", "gallery_tuned")
              for e in summary.get(g, ()) for k in ("gif", "png")}
    folder = out / GALLERY_DIR
    for f in sorted(folder.iterdir()) if folder.is_dir() and not folder.is_symlink() else ():
        if (GALLERY_FILE.fullmatch(f.name) and f.name not in listed and f.is_file()
                and not f.is_symlink()):
            with contextlib.suppress(FileNotFoundError):
                f.unlink()


def write_gallery(out: Path, cfg, records: list[dict], log,
                  label: str = "compiled") -> list[dict]:
    """Per failure of ``label``'s weights (at most ``cfg.gallery``): a GIF and a still
    (the tuned weights' files are named ``tuned-P-K-TYPE``)."""
    chosen: list[tuple[dict, int, dict]] = []
    prefix = "" if label == "compiled" else f"{label}-"
    for rec in records:
        for k, f in enumerate(rec[label]["failures"]):
            if len(chosen) < cfg.gallery:
                chosen.append((rec, k, f))
    entries = []
    folder = out / GALLERY_DIR
    by_problem: dict[int, list[tuple[int, dict]]] = {}
    for rec, k, f in chosen:
        by_problem.setdefault(rec["index"], []).append((k, f))
    for rec in records:
        if rec["index"] not in by_problem:
            continue
        items = by_problem[rec["index"]]
        names = [f"{prefix}{rec['index']:05d}-{k}-{f['type']}" for k, f in items]
        for (k, f), name in zip(items, names):
            entries.append({"index": rec["index"], "failure": k, "type": f["type"],
                            "step": f["step"], "gif": f"{GALLERY_DIR}/{name}.gif",
                            "png": f"{GALLERY_DIR}/{name}.png"})
        if all((folder / f"{n}.gif").is_file() and (folder / f"{n}.png").is_file()
               for n in names):
            continue
        if log:
            log(f"survey: gallery, problem {rec['index']} ({label}, {len(items)} failure(s))")
        folder.mkdir(exist_ok=True)
        steps = rec[label]["physics_steps"]
        _, cam = replay(rec, label, cfg, [_window(f["step"], steps) for _, f in items])
        for j, name in enumerate(names):
            save_gif(folder / f"{name}.gif", cam.frames[j])
            save_png(folder / f"{name}.png", cam.stills[j])
    return entries


def fixed_case(records: list[dict]) -> tuple[dict, dict] | None:
    """The first problem the compiled weights fail and the tuned weights solve, preferring
    a displaced or unstable-release failure (the two the paper saw tuning fix)."""
    fixed = [r for r in records if r["compiled"]["distance"] and not r["tuned"]["distance"]]
    for wanted in (("displaced", "unstable-release"), FAILURE_TYPES):
        for r in fixed:
            for f in r["compiled"]["failures"]:
                if f["type"] in wanted:
                    return r, f
    return None


def fig11(rec: dict, failure: dict, cfg, path: Path) -> None:
    """Figure 11: the compiled (left) and tuned (right) episodes around the failure."""
    window = [_window(failure["step"], rec["compiled"]["physics_steps"])]
    _, left = replay(rec, "compiled", cfg, window)
    _, right = replay(rec, "tuned", cfg, window)
    a, b = left.frames[0], right.frames[0]
    n = max(len(a), len(b))
    a = a + [a[-1]] * (n - len(a))
    b = b + [b[-1]] * (n - len(b))
    gap = np.full((a[0].shape[0], 6, 3), 255, dtype=np.uint8)
    save_gif(path, [np.concatenate([x, gap, y], axis=1) for x, y in zip(a, b)])


def _rvm_joints(rec: dict) -> np.ndarray:
    from neurovm.episode import machine_commands

    problem = Problem.from_json(rec["problem"])
    return machine_commands([problem], "rvm", sim="pybullet").commands[0].joints


def fig12ab(rec: dict, failure: dict, cfg, path: Path) -> None:
    """Figure 12A/B: the gripper point in 3-D, RVM (A) and tuned NVM (B), whole episode
    (top) and the motions around the failing grasp (bottom), cubes where they were then."""
    from neurovm.experiments.survey import survey_noise, survey_rollout, world_args

    problem = Problem.from_json(rec["problem"])
    j = rec["index"]
    runs = {}
    for label, joints in (("rvm", _rvm_joints(rec)),
                          ("tuned", np.asarray(rec["tuned"]["joints"], dtype=np.float64))):
        runs[label] = survey_rollout(problem, joints, noise=survey_noise(cfg, j, len(joints)),
                                     **world_args(cfg, j))
    motions = len(runs["rvm"].penalties)
    fig = Figure(figsize=(9, 8))
    m = int(failure["motion"]) if failure["motion"] is not None else motions - 1
    for col, (label, ro) in enumerate(runs.items()):
        lo = int(ro.motion_steps[max(0, m - 1)])
        hi = int(ro.motion_steps[min(len(ro.motion_steps) - 1, m + 2)])
        name = "A: RVM" if label == "rvm" else "B: tuned NVM"
        dist = ro.symbolic_distance(problem.goal)
        for row, (a, b) in enumerate(((0, ro.physics_steps), (lo, hi))):
            ax = fig.add_subplot(2, 2, 1 + col + 2 * row, projection="3d")
            p = ro.trajectory[a:b] * 1000
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=COLOURS[label], lw=1)
            cubes = ro.cube_path[min(b, len(ro.cube_path) - 1)] * 1000
            if row:
                ax.scatter(cubes[:, 0], cubes[:, 1], cubes[:, 2], marker="s", s=60, c="0.5")
            ax.set_xlabel("x (mm)")
            ax.set_ylabel("y (mm)")
            ax.set_zlabel("z (mm)")
            ax.set_title(f"{name}, distance {dist}" if row == 0 else
                         f"{name}: motions {max(0, m - 1)}-{m + 1} (zoom)", fontsize=9)
    fig.suptitle(f"Problem {rec['index']}: compiled failure {failure['type']} "
                 f"({failure['below']}, {failure['above']}) at step {failure['step']}",
                 fontsize=10)
    save_figure(fig, path)


def fig12c(records: list[dict], path: Path, note: str | None = None) -> None:
    """Figure 12C: mean movement penalty per problem by motion phase, compiled vs tuned."""
    phases = [p for p in PHASES if any(r[lab]["phase_penalties"].get(p) for r in records
                                       for lab in ("compiled", "tuned"))]
    fig = Figure(figsize=(7, 3.6))
    ax = fig.add_subplot()
    x = np.arange(len(phases))
    for k, lab in enumerate(("compiled", "tuned")):
        means = [np.mean([r[lab]["phase_penalties"].get(p, 0.0) for r in records])
                 for p in phases]
        ax.bar(x + (k - 0.5) * 0.4, means, 0.4, label=lab, color=COLOURS[lab])
    ax.set_xticks(x, phases, rotation=30)
    ax.set_ylabel("movement penalty per problem (eq. 12)")
    ax.set_title(f"C: movement penalty by motion, {len(records)} problems", fontsize=10)
    ax.legend()
    save_figure(fig, path, note)


def fig13(records: list[dict], path: Path, note: str | None = None) -> None:
    """Figure 13: failures by type, compiled vs tuned, on the same problems."""
    fig = Figure(figsize=(6.5, 3.6))
    ax = fig.add_subplot()
    x = np.arange(len(FAILURE_TYPES))
    for k, lab in enumerate(("compiled", "tuned")):
        counts = [sum(1 for r in records for f in r[lab]["failures"] if f["type"] == t)
                  for t in FAILURE_TYPES]
        ax.bar(x + (k - 0.5) * 0.4, counts, 0.4, label=f"{lab} ({sum(counts)})",
               color=COLOURS[lab])
    ax.set_xticks(x, FAILURE_TYPES)
    ax.set_ylabel("failures (missing goal pairs)")
    ax.set_title(f"Failures by type, {len(records)} problems", fontsize=10)
    ax.legend()
    save_figure(fig, path, note)


def survey_table(summary: dict) -> str:
    """Failures by type per block count (table.md)."""
    types = summary["failure_types"]
    c = summary["config"]
    title = (f"Failures by type, {c['problems']} problems on {c['bases']} bases "
             f"(seed {c['seed']}, noise {c['noise']} rad"
             + ("" if c.get("world") in (None, "default") else f", world {c['world']}")
             + ")")  # (survey31 S5: a perturbed world's table did not say so)
    if (trained := summary.get("trained_world")) not in (None, c.get("world") or "default"):
        title += f"; the checkpoint was trained in world {trained}"  # (world35 X1)
    lines = [title, "",
             "| weights | blocks | problems | failed | mean distance | " + " | ".join(types)
             + " | all |", "|" + "---|" * (len(types) + 6)]
    rows = [(b, summary["by_blocks"][b]) for b in summary["by_blocks"]]
    rows.append(("all", summary["totals"]))
    for lab in summary["runs"]:
        for b, group in rows:
            t = group[lab]
            dist = "-" if t["mean_symbolic_distance"] is None else \
                f"{t['mean_symbolic_distance']:.3f}"
            lines.append(f"| {lab} | {b} | {t['problems']} | {t['problems_failed']} | {dist} | "
                         + " | ".join(str(t["by_type"][k]) for k in types)
                         + f" | {t['failures']} |")
    return "\n".join(lines) + "\n"
