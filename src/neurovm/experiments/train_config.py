"""The training run's configuration: one dataclass, every field documented once.

``neurovm train`` builds its options from these fields (names, defaults and help), so a
default is written here and nowhere else. The defaults follow the paper (§3.5: 64
iterations of 16 problems x 16 episodes, 5 blocks on 5 bases) and reference-facts §4.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from neurovm import limits
from neurovm.atomic import loads_record, refuse_special
from neurovm.errors import NeurovmError, show, show_path
from neurovm.parallel import BACKENDS

TRAIN_STREAM = 31_415  # problem streams (a training draw that is a held-out problem: redrawn)
EVAL_STREAM = 27_182
#: fields that only say how episodes are run: they never change a number, so they may
#: differ between a checkpoint and the run that resumes it
RUNTIME_FIELDS = ("iterations", "workers", "backend", "address",
                  # the held-out check reads the weights, it never changes them
                  "heldout_problems", "heldout_noisy", "heldout_every")
ALGOS = ("vpg", "ppo")


def _doc(text: str, **more) -> dict:
    """A field's help and bounds: ``min`` / ``max`` (closed), ``above`` (an open lower bound),
    ``choices``; ``why`` and ``unit`` go into the messages. The CLI's types are built from
    these, and :func:`field_errors` checks them: each bound is written here once."""
    return {"help": text, **more}


@dataclass
class TrainConfig:
    """What a training run does (the paper's §3.5 by default)."""

    iterations: int = field(default=64, metadata=_doc(
        "Training iterations.", min=1, max=limits.MAX_ITERATIONS,
        why="a run with none would train nothing and leave no checkpoint"))
    problems: int = field(default=16, metadata=_doc(
        "Problems per iteration (P).", min=1, max=limits.MAX_PROBLEMS))
    episodes: int = field(default=16, metadata=_doc(
        "Episodes per problem (N): one noiseless, N - 1 noisy.", min=3, max=limits.MAX_EPISODES,
        why="one noiseless and two or more noisy: the baseline is the noisy episodes' mean, so "
            "with one every advantage would be 0 and nothing would train"))
    blocks: tuple[int, ...] = field(default=(5,), metadata=_doc(
        "Blocks per problem (a count, or a range like 3-5 sampled uniformly)."))
    bases: int = field(default=5, metadata=_doc(
        "Tower bases.", min=limits.MIN_SIM_BASES, max=limits.MAX_BASES))
    seed: int = field(default=0, metadata=_doc(
        "Random seed (problems, noise): 0 to 2**63 - 1 (negative seeds are rejected).",
        min=0, max=limits.MAX_SEED, why=limits.SEED_WHY))
    trainable: tuple[str, ...] = field(default=(), metadata=_doc(
        "Comma-separated connections to train (default: the paper's Omega, eq. 15)."))
    lr: float = field(default=0.0005, metadata=_doc(
        f"Adam learning rate, in (0, {limits.MAX_LR:g}].", above=0.0, max=limits.MAX_LR))
    epsilon: float = field(default=0.0174, metadata=_doc(
        "Standard deviation of the joint-command noise, eq. 13 (rad).", min=limits.MIN_EPSILON,
        max=limits.MAX_EPSILON, unit="rad",
        why="below a microradian the noise is under float32's resolution of an angle"))
    dtype: str = field(default="float32", metadata=_doc(
        "NVM floating-point precision.", choices=("float32", "float64")))
    workers: int | None = field(default=None, metadata=_doc(
        "Physics worker processes [default: one per CPU this process may use].", min=1,
        max=limits.MAX_WORKERS))
    backend: str = field(default="local", metadata=_doc(
        "Where the physics runs.", choices=BACKENDS))
    address: str | None = field(default=None, metadata=_doc(
        "Ray cluster address (default: a local Ray)."))
    # beside the paper's VPG (the default, unchanged): what makes tuning work in practice
    # (experiments/tuning.py); each option leaves the episodes (the physics budget) as they are
    algo: str = field(default="vpg", metadata=_doc(
        "Policy-gradient algorithm: the paper's vanilla policy gradient, or PPO's clipped "
        "surrogate over several epochs per batch.", choices=ALGOS))
    ppo_epochs: int = field(default=4, metadata=_doc(
        "PPO: optimisation epochs (Adam steps) over each batch of episodes.", min=1, max=100))
    ppo_clip: float = field(default=0.2, metadata=_doc(
        "PPO: clip range epsilon_c of the ratio pi_new / pi_old.", above=0.0, max=0.99))
    advantage_norm: str = field(default="none", metadata=_doc(
        "Normalise the advantages R - b over each batch (mean 0, std 1).",
        choices=("none", "batch")))
    noise: str = field(default="independent", metadata=_doc(
        "Exploration noise: independent per episode (the paper) or antithetic pairs (z, -z); "
        "its size is --epsilon (survey's --noise).",
        choices=("independent", "antithetic")))
    lr_per_connection: str = field(default="", metadata=_doc(
        "Adam learning rates for some connections, e.g. ik=0.0001,tc=0.0002 (others: --lr)."))
    lr_scale: str = field(default="none", metadata=_doc(
        "fan-in: divide each connection's learning rate by its source layer's size, so one "
        "Adam step moves a recalled vector by about the rate, not rate x size.",
        choices=("none", "fan-in")))
    heldout_problems: int = field(default=64, metadata=_doc(
        "Held-out problems for the compiled-vs-tuned check at the end (0: none).", min=0,
        max=limits.MAX_PROBLEMS))
    heldout_noisy: int = field(default=15, metadata=_doc(
        "Noisy episodes per held-out problem (besides the noiseless one).", min=0,
        max=limits.MAX_EPISODES))
    heldout_every: int = field(default=0, metadata=_doc(
        "Also run the held-out check every this many iterations (0: only at the end).", min=0,
        max=limits.MAX_ITERATIONS))
    # after every other field, so the order of the others (and their options) is unchanged
    world: str = field(default="default", metadata=_doc(
        f"{limits.WORLD_HELP}; recorded as the canonical spec.", world=True))
    penalty_discount: float = field(default=1.0, metadata=_doc(
        "Credit each motion with the later motions' movement penalties discounted by this "
        "per motion (the symbolic distance undiscounted); 1: the paper's reward-to-go.",
        above=0.0, max=1.0))
    freeze_keys: str = field(default="", metadata=_doc(
        "Keep some keys of a trained connection at their compiled recall, e.g. ik=tc* (the "
        "closed-gripper poses) or ik=tc*+rest: CONNECTION=PATTERN[+PATTERN...], comma-"
        "separated; shell-style patterns over the connection's key symbols."))

    def __post_init__(self) -> None:
        from neurovm.blocks.machine import TRAINABLE
        from neurovm.sim.perturb import parse_world

        for name in ("blocks", "trainable"):  # (fuzz24 C1: blocks=5 and trainable=None were
            value = getattr(self, name)  # raw TypeErrors, and "ik" was split into letters)
            if type(value).__name__ == "ndarray":  # (numpy's, fuzz25 C1)
                value = value.tolist()
                setattr(self, name, value)
            if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):  # (a range
                raise NeurovmError(f"--{name} must be a list, got {show(value)}")  # is one)
        self.blocks = tuple(self.blocks)
        self.trainable = tuple(self.trainable) or TRAINABLE
        # the rule a checkpoint's config is held to (checkpoint.config_errors), applied here
        # so that a run never finishes with a checkpoint its own loader refuses
        odd = [t for t in self.trainable if t not in TRAINABLE]
        if odd:
            raise NeurovmError(f"--trainable: {odd[0]!r} is not a trainable connection; the "
                               f"paper's are {', '.join(TRAINABLE)}")
        if len(set(self.trainable)) != len(self.trainable):
            twice = next(t for t in self.trainable if self.trainable.count(t) > 1)
            raise NeurovmError(f"--trainable: {twice!r} named twice")
        # one order however typed (fuzz22 B4: a reordered set was another configuration)
        self.trainable = tuple(t for t in TRAINABLE if t in self.trainable)
        for name in ("lr_per_connection", "freeze_keys"):  # (the CLI's "not given": None)
            if getattr(self, name) is None:
                setattr(self, name, "")
        # the CLI's types bound every flag already; library callers are checked here
        errors = field_errors(asdict(self))
        if errors:
            raise NeurovmError(errors[0])
        for f in fields(self):  # plain numbers (train31 X5: numpy's failed config.json mid-run)
            if (v := getattr(self, f.name)) is not None and f.type in ("int", "int | None"):
                setattr(self, f.name, int(v))
            elif f.type == "float":
                setattr(self, f.name, float(v))
        if self.address is not None and self.backend != "ray":  # (fuzz24 C1: as the CLI)
            raise NeurovmError("--address names a Ray cluster: it needs --backend ray")
        ppo_set = [f.name for f in fields(self) if f.name.startswith("ppo_")
                   and getattr(self, f.name) != f.default]
        if ppo_set and self.algo != "ppo":
            raise NeurovmError(f"--{ppo_set[0].replace('_', '-')} is PPO's: it needs --algo "
                               f"ppo (this run's algorithm is {self.algo})")
        if self.heldout_every and not self.heldout_problems:  # (fuzz15 F13)
            raise NeurovmError(f"--heldout-every {self.heldout_every}: with --heldout-problems "
                               "0 there is no held-out check to repeat")
        self.blocks = tuple(int(b) for b in self.blocks)
        self.world = parse_world(self.world).spec  # "hard" is recorded as what it means
        from neurovm.blocks.machine import check_blocks_fit

        check_blocks_fit(self.blocks, self.bases, bases_flag=True)  # (world35 X2)
        unknown = set(learning_rates(self)) - set(self.trainable)
        if unknown:
            raise NeurovmError(f"--lr-per-connection: {', '.join(sorted(unknown))} not among "
                               f"the trained connections ({', '.join(self.trainable)})")
        rates = {"--lr": self.lr, **{f"--lr-per-connection {c}": r
                                    for c, r in learning_rates(self).items()}}
        for flag, r in rates.items():  # float32 rounds a step of 2**-150 or less to 0 (fuzz30 A4)
            if self.dtype == "float32" and r <= 2.0**-150:
                raise NeurovmError(f"{flag} {r!r} rounds to 0 in float32: no Adam step would "
                                   "move a weight (a larger rate, or --dtype float64)")
        unknown = set(frozen_key_patterns(self)) - set(self.trainable)
        if unknown:
            raise NeurovmError(f"--freeze-keys: {', '.join(sorted(unknown))} not among "
                               f"the trained connections ({', '.join(self.trainable)})")
        # one text per meaning, as --trainable's order (fuzz25 B2: "ik=1e-3" did not resume
        # a run of "ik=0.001", nor "ik=rest+tc*" one of "ik=tc*+rest")
        rates, frozen = learning_rates(self), frozen_key_patterns(self)
        self.lr_per_connection = ",".join(f"{c}={rates[c]!r}" for c in TRAINABLE if c in rates)
        self.freeze_keys = ",".join(f"{c}={'+'.join(sorted(set(frozen[c])))}"
                                    for c in TRAINABLE if c in frozen)

    def fixed(self) -> dict:
        """What must match between a checkpoint and a resumed run."""
        return {k: v for k, v in self.as_dict().items() if k not in RUNTIME_FIELDS}

    def difference(self, old: TrainConfig) -> tuple[str, object, object] | None:
        """The first setting :meth:`fixed` keeps where the run ``old`` differs from this one:
        ``(name, old's value, this one's)``, or None (a resume's check, of a checkpoint or of a
        folder's config.json)."""
        theirs, want = old.fixed(), self.fixed()
        return next(((k, theirs.get(k), v) for k, v in want.items() if theirs.get(k) != v), None)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["blocks"] = list(self.blocks)
        d["trainable"] = list(self.trainable)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """The inverse of :meth:`as_dict` (a checkpoint's ``config``)."""
        return cls(**{**d, "blocks": tuple(d["blocks"]), "trainable": tuple(d["trainable"])})


def _bound_error(flag: str, value: Any, meta: dict) -> str | None:
    """What is wrong with one field's ``value`` against its bounds (None: nothing)."""
    if meta.get("world"):
        from neurovm.sim.perturb import parse_world

        try:
            parse_world(value)
        except NeurovmError as e:
            return f"{flag}: {str(e).removeprefix('--world: ')}"
        return None
    if "choices" in meta:
        if value not in meta["choices"]:
            return f"{flag} must be one of {', '.join(meta['choices'])}, got {show(value)}"
        return None
    if "above" in meta:  # a float in (above, max]
        ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
              and math.isfinite(value) and meta["above"] < value <= meta["max"])
        if not ok:
            unit = f" {meta['unit']}" if "unit" in meta else ""
            return (f"{flag} must be a finite number in ({meta['above']:g}, {meta['max']:g}]"
                    f"{unit}, got {show(value)}")
        return None
    if isinstance(meta.get("min"), float):  # a float in [min, max]
        ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
              and math.isfinite(value) and meta["min"] <= value <= meta["max"])
        if not ok:
            unit = f" {meta['unit']}" if "unit" in meta else ""
            why = f" ({meta['why']})" if "why" in meta else ""
            return (f"{flag} must be a finite number in [{meta['min']:g}, {meta['max']:g}]"
                    f"{unit}{why}, got {show(value)}")
        return None
    if "min" in meta:  # an integer in [min, max]
        ok = (isinstance(value, numbers.Integral) and not isinstance(value, bool)
              and meta["min"] <= value <= meta["max"])
        if not ok:
            why = f" ({meta['why']})" if "why" in meta else ""
            return f"{flag} must be an integer in {meta['min']}..{meta['max']}{why}, got {show(value)}"
    return None


def field_errors(values: Mapping[str, Any], prefix: str = "--") -> list[str]:
    """What is out of bounds or of the wrong type among ``values`` (a TrainConfig's fields as
    plain values: the config of a run or of a checkpoint), one line each naming the field
    after ``prefix`` (``--lr``: the flag). Optional fields may be None; ``blocks`` must be
    block counts the world can hold."""
    errors = []
    for fld in fields(TrainConfig):
        if fld.name not in values:
            continue
        value, flag = values[fld.name], f"{prefix}{fld.name}"
        if value is None and fld.default is None:
            continue
        error = _bound_error(flag, value, dict(fld.metadata))
        if error:
            errors.append(error)
    blocks = values.get("blocks", (2,))
    if not (isinstance(blocks, (list, tuple)) and blocks
            and all(isinstance(b, numbers.Integral) and not isinstance(b, bool)
                    and 2 <= b <= limits.MAX_BLOCKS for b in blocks)):
        errors.append(f"{prefix}blocks must be block counts in 2..{limits.MAX_BLOCKS}, "
                      f"got {show(blocks)}")
    for name in ("lr_per_connection", "freeze_keys", "address"):  # (fuzz24 C1: 5 was an
        value = values.get(name, "")  # AttributeError deep inside)
        if not (isinstance(value, str) or (name == "address" and value is None)):
            errors.append(f"{prefix}{name} must be text, got {show(value)}")
    return errors


def learning_rates(cfg: TrainConfig) -> dict[str, float]:
    """``--lr-per-connection`` as {connection: learning rate} (connections not named: --lr)."""
    out: dict[str, float] = {}
    _no_empty_item("--lr-per-connection", cfg.lr_per_connection, "CONNECTION=RATE")
    for part in filter(None, (p.strip() for p in cfg.lr_per_connection.split(","))):
        name, _, value = part.partition("=")
        lr = limits.decimal(value) if value == value.strip() else None  # as --lr (fuzz16 C1)
        lr = -1.0 if lr is None else lr
        if not name.strip() or not (math.isfinite(lr) and 0 < lr <= limits.MAX_LR):
            raise NeurovmError(f"--lr-per-connection: expected CONNECTION=RATE (a finite "
                               f"number in (0, {limits.MAX_LR:g}]), got {show(part)}")
        if name.strip() in out:
            raise NeurovmError(f"--lr-per-connection: {name.strip()!r} named twice")
        out[name.strip()] = lr
    return out


def _no_empty_item(flag: str, text: str, form: str) -> None:
    """An empty item between commas refused, as ``--trainable`` refuses one (fuzz26 A17:
    ``,`` and a trailing ``ik=0.001,`` were taken)."""
    if text.strip() and any(not p.strip() for p in text.split(",")):
        raise NeurovmError(f"--{flag.lstrip('-')}: an empty item in {show(text)}: give "
                           f"{form}[,{form}...]")


def frozen_key_patterns(cfg: TrainConfig) -> dict[str, tuple[str, ...]]:
    """``--freeze-keys`` as {connection: (pattern, ...)}."""
    out: dict[str, tuple[str, ...]] = {}
    if cfg.freeze_keys.strip() and not cfg.freeze_keys.strip(", "):  # (fuzz16 C2: ",")
        raise NeurovmError("--freeze-keys: name at least one CONNECTION=PATTERN")
    _no_empty_item("--freeze-keys", cfg.freeze_keys, "CONNECTION=PATTERN")
    for part in filter(None, (p.strip() for p in cfg.freeze_keys.split(","))):
        name, eq, pats = part.partition("=")
        patterns = tuple(q.strip() for q in pats.split("+"))
        if not eq or not name.strip() or not all(patterns):
            raise NeurovmError(f"--freeze-keys: expected CONNECTION=PATTERN[+PATTERN...], "
                               f"got {show(part)}")
        if name.strip() in out:
            raise NeurovmError(f"--freeze-keys: {name.strip()!r} named twice")
        out[name.strip()] = patterns
    return out


def text_field_errors(cfg: Mapping[str, Any]) -> list[str]:
    """What is wrong with a config's text fields (``lr_per_connection``, ``freeze_keys``)
    given as plain values: not text, or text that does not parse."""
    from types import SimpleNamespace

    bad = []
    for key, parse in (("lr_per_connection", learning_rates), ("freeze_keys", frozen_key_patterns)):
        if key not in cfg:
            continue
        if not isinstance(cfg[key], str):
            bad.append(f"config {key} = {show(cfg[key])} must be text")
            continue
        try:
            parse(SimpleNamespace(**{key: cfg[key]}))
        except NeurovmError as e:
            bad.append(f"config {key}: {e}")
    return bad


def check_config_file(path: Path, cfg: TrainConfig, repeat: int | None = None) -> None:
    """A resumed run's config.json (if there) says the run that ``cfg`` continues: fuzz15
    F19, a checkpoint of seed 1 dropped into a folder of seed 0 was resumed with --seed 1,
    config.json rewritten and two runs' rows mixed in metrics.csv. With ``repeat`` r, the
    config.json of repeat 0 beside repeat r: the same settings, seed S + r."""
    if not path.exists():
        return
    refuse_special(path, "a training run's configuration")  # (fuzz17 A4: a FIFO waited on)
    try:
        doc = loads_record(path.read_text(encoding="utf-8"))  # a key twice (fuzz30 A3)
        if path.name == "summary.json":  # (check15 K6: the summary's config)
            if not isinstance(doc, dict) or not isinstance(doc.get("config"), dict):
                return  # a damaged summary is rewritten (write_summary)
            doc = doc["config"]
        old = TrainConfig.from_dict(doc)
    except (OSError, ValueError, TypeError, KeyError, AttributeError, NeurovmError,
            RecursionError):  # (fuzz17 A1: JSON nested too deeply)
        raise NeurovmError(f"{show_path(path)}: not a training run's configuration; choose "
                           "another --out") from None
    if repeat is None:
        if diff := cfg.difference(old):
            raise NeurovmError(f"{show_path(path)}: the run in this folder has {diff[0]}="
                               f"{diff[1]!r}, not {diff[2]!r}: resume it with its own "
                               "settings, or choose another --out")
        return
    old = replace(old, seed=old.seed + repeat)  # (and what the table compares: fuzz22 B2)
    diff = cfg.difference(old) or next(((k, getattr(old, k), getattr(cfg, k)) for k in (
        "iterations", "heldout_problems", "heldout_noisy") if getattr(old, k) != getattr(cfg, k)),
        None)
    if diff:
        raise NeurovmError(f"{show_path(path)}: the runs of this --repeats folder have "
                           f"{diff[0]}={diff[1]!r}, not {diff[2]!r} (repeat r runs seed S + r): "
                           "give another configuration a folder of its own")


def check_run_call(cfg: object, out: object, resume: object, log: object = None,
                   memo: object = None, repeats: object = 1) -> None:
    """The arguments of a public ``train`` / ``train_repeats`` call, before any file is made
    (train31 X1: resume="no" resumed, repeats=0 left a figure of no run, a log or memo of the
    wrong type failed after the iterations, with the checkpoint written and no summary)."""
    from neurovm.trace import checked_bool, checked_count

    if not isinstance(cfg, TrainConfig):
        raise TypeError(f"cfg must be a TrainConfig, got {type(cfg).__name__}")
    if not isinstance(out, (str, Path)) and not hasattr(out, "__fspath__"):
        raise TypeError(f"out must be a folder path, got {show(out)}")
    if isinstance(out, str) and not out:  # as --out '' (the current folder, unasked)
        raise ValueError("out must name a folder: an empty name would write into the current one")
    checked_bool(resume, "resume")
    if log is not None and not callable(log):
        raise TypeError(f"log must be a function of one line of text or None, got {show(log)}")
    if memo is not None and not isinstance(memo, dict):
        raise TypeError(f"memo must be a dict (or None), got {type(memo).__name__}")
    if checked_count(repeats, "repeats", 1) > limits.MAX_REPEATS:
        raise ValueError(f"repeats must be at most {limits.MAX_REPEATS}, got {repeats}")
