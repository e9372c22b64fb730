"""`neurovm survey`: where the compiled program fails, and what tuning fixes (paper §4.2).

Problem ``j`` of a survey has ``blocks[j % len(blocks)]`` blocks and is validate's trial
``(blocks, j // len(blocks))`` under the same seed (:func:`~neurovm.experiments.validate.
trial_problem`), so it does not depend on the run's size. The compiled NVM (and, given a
``neurovm train`` checkpoint, the tuned weights too) runs every problem in PyBullet with
cube positions recorded, and :mod:`neurovm.experiments.failures` classifies every goal
pair missing at the end.

The NVM runs the problems in fixed chunks of CHUNK consecutive indices in the parent (one batch
per weight set, so a problem's commands never depend on which other problems a run or a
resume asks for); each problem's episodes are then one job on the workers. The parent appends
one JSON line per problem to ``DIR/problems.jsonl`` (flushed and fsynced) as its job ends; a
rerun with the same ``--out`` and settings (but --gallery) runs the problems that file lacks,
then rewrites ``survey.json``, ``table.md`` and the pictures (:mod:`neurovm.experiments.
survey_figures`) from it, atomically. Failed runs keep their commands for the gallery.

Every episode goes through :func:`survey_rollout` with the keywords of :func:`world_args`: the
one place that passes a world setting and per-problem world seeds (:func:`world_seed`) on.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from neurovm.atomic import (
    append_record,
    folder_lock,
    loads_record,
    open_records,
    read_complete_lines,
    write_text,
)
from neurovm.blocks.vocabulary import DEFAULT_BASES
from neurovm.errors import NeurovmError, counted, one_line, show_path
from neurovm.experiments.failures import FAILURE_TYPES, PHASES, failures_of, motion_phases
from neurovm.experiments.run_folders import check_result_folder
from neurovm.experiments.survey_records import read_records, setting_text, trained_world
from neurovm.out_paths import make_out_dir

CHUNK = 25  # problems per NVM batch
CONFIG_FILE = "survey_config.json"
RECORDS_FILE = "problems.jsonl"
SURVEY_FILE = "survey.json"
TABLE_FILE = "table.md"
NOISE_STREAM = 0x5E5  # seed-sequence prefix of the survey's exploration noise
DEFAULT_GALLERY = 12
RECORD_KEYS = ("index", "blocks", "seed", "problem", "world_seed")  # and one per weight set


@dataclass(frozen=True)
class SurveyConfig:
    """What a survey runs; a resumed survey must have the same.

    Attributes:
        problems: how many problems.
        blocks: the block counts, cycled over the problems.
        seed: problems (validate's trial problems), noise and world seeds follow from it.
        bases: tower bases (a checkpoint's own number when one is given).
        noise: exploration noise eps (radians) added to every joint command, as in
            training's episodes (eq. 13); 0: the noiseless episode.
        checkpoint: a ``neurovm train`` checkpoint: also run its tuned weights.
        gallery: pictures for at most this many failures (of the compiled weights).
        world: the world setting's spec (:mod:`neurovm.sim.perturb`); None: the checkpoint's
            world, or the default world without one.
        checkpoint_sha256: the SHA-256 of the checkpoint file's bytes (set by
            :func:`resolve_config`): a survey continues only with the same weights.
    """

    problems: int = 1000
    blocks: tuple[int, ...] = (5, 6, 7)
    seed: int = 0
    bases: int = DEFAULT_BASES
    noise: float = 0.0
    checkpoint: str | None = None
    gallery: int = DEFAULT_GALLERY
    world: str | None = None
    checkpoint_sha256: str | None = None

    def to_json(self) -> dict:
        d = {**asdict(self), "blocks": list(self.blocks)}
        if self.checkpoint is None:  # no weights to identify (and configs as they were)
            del d["checkpoint_sha256"]
        return d


def survey_problem(cfg: SurveyConfig, j: int):
    """Problem ``j`` of the survey (module docstring) and its seed triple."""
    from neurovm.experiments.validate import trial_problem

    blocks = cfg.blocks[j % len(cfg.blocks)]
    index = j // len(cfg.blocks)
    return trial_problem(cfg.seed, blocks, index, cfg.bases), [cfg.seed, blocks, index]


def world_seed(seed: int, j: int, blocks: tuple[int, ...] = (5, 6, 7)) -> int:
    """Problem ``j``'s world seed: validate's for the same trial ``(blocks, index)``
    (:func:`neurovm.sim.perturb.world_seed`), so survey problem j meets the same world as
    that validation trial; a function of the numbers only, whatever the workers."""
    from neurovm.sim.perturb import world_seed as trial_world_seed

    return trial_world_seed(seed, blocks[j % len(blocks)], j // len(blocks))


def survey_noise(cfg: SurveyConfig, j: int, motions: int) -> np.ndarray | None:
    """eps * z for problem ``j`` ``[T, 6]``; motion t gets the same z whatever T is, so
    compiled and tuned weights face the same noise. None when ``cfg.noise`` is 0."""
    if cfg.noise <= 0:
        return None
    z = np.random.default_rng([NOISE_STREAM, cfg.seed, j]).standard_normal((motions, 6))
    return cfg.noise * z


def world_args(cfg: SurveyConfig, j: int) -> dict:
    """The world of problem ``j``'s episodes, as :func:`survey_rollout` keywords: nothing for
    the default world (its episodes stay bit for bit what they were), else the setting and
    the problem's world seed."""
    from neurovm.sim.perturb import parse_world

    setting = parse_world(cfg.world or "default")
    if setting.is_default:
        return {}
    return {"setting": setting, "world_seeds": world_seed(cfg.seed, j, cfg.blocks)}


def survey_rollout(problem, joints: np.ndarray, *, noise: np.ndarray | None = None,
                   recorder: Callable[[Any], Any] | None = None, setting: Any = None,
                   world_seeds: int | None = None):
    """The one rollout call of the survey: cube positions and the gripper path recorded.

    ``recorder(world)`` makes a recorder for the episode (pictures); ``setting`` and
    ``world_seeds`` (this episode's seed) are for perturbed worlds and passed on only when
    given, so the default world's episodes stay what they are.
    """
    from neurovm.episode import process_world, rollout

    world = process_world(problem.bases) if setting is None else process_world(
        problem.bases, setting)
    extra = {} if world_seeds is None else {"world_seed": world_seeds}
    return rollout(world, problem, joints, noise=noise, cubes=True, trajectory=True,
                   recorder=None if recorder is None else recorder(world), **extra)


# --------------------------------------------------------------------------- the worker side


@functools.lru_cache(maxsize=2)
def _checkpoint(path: str, digest: str) -> dict:
    """The checked checkpoint at ``path``, still the file of SHA-256 ``digest`` (every chunk
    of a survey runs the same weights)."""
    from neurovm.experiments.checkpoint import checkpoint_sha256, load_checkpoint

    ckpt = load_checkpoint(path)
    if checkpoint_sha256(path) != digest:
        raise NeurovmError(f"{show_path(path)}: the checkpoint changed while the survey ran")
    return ckpt


def weight_sets(cfg: SurveyConfig) -> dict[str, tuple[Any, str]]:
    """Label -> (weights, dtype): the compiled NVM, and the checkpoint's tuned weights."""
    if cfg.checkpoint is None:
        return {"compiled": (None, "float32")}
    ckpt = _checkpoint(cfg.checkpoint, str(cfg.checkpoint_sha256))
    dtype = str(ckpt["config"]["dtype"])
    return {"compiled": (ckpt["initial"], dtype), "tuned": (ckpt["weights"], dtype)}


def chunk_commands(cfg: SurveyConfig, start: int, stop: int) -> dict[str, list]:
    """Label -> the commands (joints, poses) of problems ``start .. stop - 1``, computed as
    one NVM batch per weight set (so they never depend on which problems a run or a resume
    asks for)."""
    from neurovm.episode import machine_commands
    from neurovm.experiments.train import MAX_TICKS

    probs = [survey_problem(cfg, j)[0] for j in range(start, stop)]
    return {label: [(c.joints, c.poses) for c in machine_commands(
                probs, "nvm", sim="pybullet", weights=weights, dtype=dtype,
                max_ticks=MAX_TICKS).commands]
            for label, (weights, dtype) in weight_sets(cfg).items()}


def survey_episodes(cfg_json: dict, j: int, commands: dict[str, tuple]) -> dict:
    """Problem ``j``'s record: one episode per weight set, from its ``commands``."""
    cfg = config_from_json(cfg_json)
    p, seed = survey_problem(cfg, j)
    rec = {"index": j, "blocks": seed[1], "seed": seed, "problem": p.to_json(),
           "world_seed": world_seed(cfg.seed, j, cfg.blocks)}
    for label, (joints, poses) in commands.items():
        rec[label] = run_record(p, joints, poses, survey_noise(cfg, j, len(poses)),
                                **world_args(cfg, j))
    if not any(rec[label]["distance"] for label in commands):  # kept where either failed
        for label in commands:  # (the gallery replays them)
            rec[label].pop("joints"), rec[label].pop("poses")
    return rec


def survey_jobs(cfg: SurveyConfig, todo: list[int]):
    """One job per problem of ``todo``, its chunk's NVM run when the job is taken (the
    physics of the problems before runs on the workers meanwhile)."""
    cfg_json, chunks = cfg.to_json(), {}
    for j in todo:
        chunks.setdefault(j - j % CHUNK, []).append(j)
    for start, js in sorted(chunks.items()):
        commands = chunk_commands(cfg, start, min(start + CHUNK, cfg.problems))
        for j in js:
            yield cfg_json, j, {label: c[j - start] for label, c in commands.items()}


def run_record(problem, joints: np.ndarray, poses, noise: np.ndarray | None,
               **world: Any) -> dict:
    """One episode: its distance, failures, penalties by phase, and its commands."""
    ro = survey_rollout(problem, joints, noise=noise, **world)
    failures, events = failures_of(problem, poses, ro)
    by_phase = dict.fromkeys(PHASES, 0.0)
    for phase, pen in zip(motion_phases(poses, problem.bases), ro.penalties):
        by_phase[phase] += float(pen)
    return {"distance": ro.symbolic_distance(problem.goal),
            "failures": [f.to_json() for f in failures], "events": len(events),
            "movement_penalty": float(ro.penalties.sum()),
            "phase_penalties": {k: v for k, v in by_phase.items() if v},
            "motions": len(poses), "physics_steps": ro.physics_steps,
            "joints": np.asarray(joints, dtype=np.float64).tolist(), "poses": list(poses)}


# --------------------------------------------------------------------------- the run


def config_from_json(d: dict) -> SurveyConfig:
    return SurveyConfig(**{**d, "blocks": tuple(d["blocks"])})


def check_config(cfg: SurveyConfig, bases: bool = True) -> None:
    """One-line errors for settings no survey can run: the command line's ranges, for
    library callers too (fuzz16 A4: noise=-1 and seed=True were surveyed and written);
    ``bases`` False: the blocks are not checked against ``cfg.bases`` (not yet known)."""
    from neurovm import limits

    for k, lo, hi in (("problems", 1, limits.MAX_SURVEY_PROBLEMS), ("seed", 0, limits.MAX_SEED),
                      ("bases", 2, limits.MAX_BASES), ("gallery", 0, limits.MAX_GALLERY)):
        if type(v := getattr(cfg, k)) is not int or not lo <= v <= hi:
            raise NeurovmError(f"--{k} must be an integer from {lo} to {hi}, got {v!r:.40}")
    if type(cfg.noise) not in (int, float) or not 0 <= cfg.noise <= limits.MAX_EPSILON:
        raise NeurovmError(f"--noise must be a number from 0 to {limits.MAX_EPSILON} rad, got "
                           f"{cfg.noise!r:.40}")
    if not cfg.blocks or not all(type(b) is int for b in cfg.blocks) or min(cfg.blocks) < 2:
        raise NeurovmError(f"--blocks: block counts of at least 2 expected, got {cfg.blocks!r:.60}")
    if bases:  # (fuzz19 C3, fuzz20 C2: the checkpoint's bases named)
        from neurovm.blocks.machine import check_blocks_fit

        check_blocks_fit(cfg.blocks, cfg.bases, " (the checkpoint's)" if cfg.checkpoint else "",
                         cfg.blocks == (5, 6, 7))


def resolve_config(cfg: SurveyConfig) -> SurveyConfig:
    """``cfg`` with a checkpoint's bases (its weights' own), the world's canonical spec (no
    ``--world``: the checkpoint's, else the default) and the checkpoint file's SHA-256."""
    from neurovm.sim.perturb import parse_world

    fields = asdict(cfg)
    if cfg.checkpoint is not None:
        from neurovm.experiments.checkpoint import checkpoint_sha256, load_checkpoint

        load_checkpoint(str(cfg.checkpoint))  # no checkpoint: refused before hashing it all
        fields["checkpoint_sha256"] = checkpoint_sha256(str(cfg.checkpoint))  # (fuzz17 C7)
        ckpt = _checkpoint(str(cfg.checkpoint), fields["checkpoint_sha256"])
        fields["bases"] = int(ckpt["config"]["bases"])
        if cfg.world is None:
            fields["world"] = str(ckpt["config"].get("world", "default"))
    fields["world"] = parse_world(fields["world"] or "default").spec
    return SurveyConfig(**fields)


def run_survey(out: Path | str, cfg: SurveyConfig, *, workers: int | None = None,
               progress: Callable[[int, int], None] | None = None,
               log: Callable[[str], None] | None = None) -> dict:
    """Run (or continue) the survey in ``out``; returns survey.json's content."""
    from neurovm.experiments.survey_figures import (
        picture_names,
        remove_unlisted,
        survey_table,
        write_pictures,
    )
    from neurovm.parallel import JobFailed, checked_workers, run_jobs

    # (ray33 X5: a bad count was refused by the first job's call, the folder started)
    workers = checked_workers(workers)
    # before the checkpoint is read, but for the blocks its bases take; then again with them
    check_config(cfg, bases=cfg.checkpoint is None)  # (fuzz26 A3: checked against 7 bases)
    cfg = resolve_config(cfg)
    check_config(cfg)
    # all before the folder is made; the records: read_records (fuzz26 A15: the pictures too)
    files = (CONFIG_FILE, SURVEY_FILE, TABLE_FILE, *picture_names(Path(out), cfg))
    check_result_folder(Path(out), "survey", files, ("gallery", "figures"))
    out = make_out_dir(out)
    with folder_lock(out):
        _check_resume(out, cfg)
        path = out / RECORDS_FILE
        done = {r["index"] for r in read_records(path, cfg, repair=True)}
        todo = [j for j in range(cfg.problems) if j not in done]
        with open_records(path) as f:
            for i, res in run_jobs(survey_episodes, survey_jobs(cfg, todo), workers=workers):
                if isinstance(res, JobFailed):  # (ray33 X11: a crash, not bad input: exit 1)
                    raise (NeurovmError if res.bad_input else JobFailed)(
                        f"survey problem {todo[i]}: {res}")
                append_record(f, path, (json.dumps(res) + "\n").encode("utf-8"))
                if progress is not None:
                    progress(1, len(todo))
        records = sorted(read_records(path, cfg), key=lambda r: r["index"])
        summary = summarize(cfg, records)
        summary.update(write_pictures(out, cfg, records, log=log))
        write_text(out / SURVEY_FILE, json.dumps(summary, indent=1) + "\n")
        write_text(out / TABLE_FILE, survey_table(summary))
        remove_unlisted(out, summary)  # (after survey.json: a stop before leaves extra ones)
        return summary


def _same(a: object, b: object) -> bool:
    """Equal as JSON writes them: 3.0 is not 3, false is not 0 (fuzz15 F14: == took them)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def _check_resume(out: Path, cfg: SurveyConfig) -> None:
    path, new = out / CONFIG_FILE, cfg.to_json()
    if path.exists():
        try:
            old = loads_record(path.read_text(encoding="utf-8"))  # a key twice: fuzz30 A3
            diff = sorted(k for k in {**old, **new} if not _same(old.get(k), new.get(k)) and (
                k != "gallery" or type(old.get(k)) is not int))  # (fuzz21 C7, fuzz24 A1)
            if "checkpoint_sha256" not in diff and isinstance(old.get("checkpoint"), str) and new.get("checkpoint"):
                diff = [k for k in diff if k != "checkpoint"]  # the same file named another way
        except (ValueError, OSError, TypeError, AttributeError, RecursionError):  # not JSON
            raise NeurovmError(f"{path}: not a survey configuration") from None
        if diff and _no_records(out):  # (resume31 R6: a survey stopped before its first
            diff, old = [], {}  # record was refused to any other settings: none to continue)
        if diff == ["checkpoint_sha256"] and new.get(diff[0]):  # (fuzz24 A2: none now)
            raise NeurovmError(one_line(
                f"{show_path(out)} holds a survey of other weights: {show_path(cfg.checkpoint)} "
                f"has changed since (SHA-256 {str(old.get(diff[0]) or 'unrecorded')[:16]} then, "
                f"{new[diff[0]][:16]} now); use another --out or that checkpoint"))
        if diff == ["problems"] and type(old.get("problems")) is int:  # (prob34 X4: said
            raise NeurovmError(one_line(  # only "other settings", and --resume promised more)
                f"{show_path(out)} holds a survey of {counted(old['problems'], 'problem')}, not "
                f"{new['problems']}: a survey continues to its own --problems only (its NVM "
                f"runs the problems in batches of {CHUNK} up to that count, so a problem's "
                "commands depend on it); use another --out or --problems "
                f"{old['problems']}"))
        if diff:  # what the folder holds and what this run asks for (world35 X3)
            was, now = (", ".join(f"{k} {setting_text(d.get(k))}" for k in diff[:4])
                        for d in (old, new))
            raise NeurovmError(one_line(f"{out} holds a survey with other settings "
                                        f"({', '.join(diff)}): it was made with {was}, this "
                                        f"run asks for {now}; use another --out or the same "
                                        "settings"))
        if not _same(old.get("gallery"), new.get("gallery")):  # (the pictures' count)
            write_text(path, json.dumps(new, indent=1) + "\n")
    elif read_complete_lines(out / RECORDS_FILE, "a survey records file"):
        raise NeurovmError(one_line(
            f"{show_path(out)} holds survey records but no {CONFIG_FILE}: the settings they "
            f"were made with are unknown; use another --out"))
    else:
        write_text(path, json.dumps(new, indent=1) + "\n")


def _no_records(out: Path) -> bool:
    """The survey in ``out`` has opened its records file and holds no record there yet."""
    path = out / RECORDS_FILE
    return path.is_file() and not any(
        line.strip() for line in read_complete_lines(path, "a survey records file"))


# --------------------------------------------------------------------------- the summary


def _totals(records: list[dict], label: str) -> dict:
    by_type = dict.fromkeys(FAILURE_TYPES, 0)
    for r in records:
        for f in r[label]["failures"]:
            by_type[f["type"]] += 1
    dist = [r[label]["distance"] for r in records]
    return {"problems": len(records), "problems_failed": sum(1 for d in dist if d),
            "failures": sum(by_type.values()), "by_type": by_type,
            "mean_symbolic_distance": float(np.mean(dist)) if dist else None,
            "mean_movement_penalty": (float(np.mean([r[label]["movement_penalty"]
                                                     for r in records])) if records else None)}


def summarize(cfg: SurveyConfig, records: list[dict]) -> dict:
    """survey.json without the pictures: per problem, totals, and per block count."""
    labels = list(weight_sets_labels(cfg))
    per = [{k: r[k] for k in ("index", "blocks", "seed", "problem", "world_seed")}
           | {lab: {k: v for k, v in r[lab].items() if k not in ("joints", "poses")}
              for lab in labels} for r in records]
    by_blocks = {str(b): {lab: _totals([r for r in records if r["blocks"] == b], lab)
                          for lab in labels} for b in sorted(set(cfg.blocks))}
    out = {"config": cfg.to_json(), "runs": labels, "failure_types": list(FAILURE_TYPES),
           "totals": {lab: _totals(records, lab) for lab in labels}, "by_blocks": by_blocks,
           "records": per}
    if cfg.checkpoint is not None:  # (world35 X1: as evaluate's, cmp34 X11)
        out["trained_world"] = trained_world(cfg)
    return out


def weight_sets_labels(cfg: SurveyConfig) -> tuple[str, ...]:
    return ("compiled",) if cfg.checkpoint is None else ("compiled", "tuned")
