"""A training run's state and its checkpoint (``DIR/checkpoint.pt``): the one owner of the
format. Written by :func:`save_checkpoint`, read back only through :func:`load_checkpoint`.

A checkpoint holds tensors and plain values only::

    format      "neurovm-train-2" ("neurovm-train-1": the same without "machine")
    iteration   int >= 0: iterations done
    config      the TrainConfig as plain values (its fields)
    machine     fingerprint of the compiled restacking machine it was trained on
    weights     {connection: tensor}, the tuned Omega (keys = config["trainable"])
    initial     {connection: tensor}, W_C(0): equal to the compiled machine's weights
    adam        torch.optim.Adam.state_dict() over the Omega tensors, in trainable order
    rng         {"numpy_noise": a PCG64 state dict, "torch": a uint8 tensor}

It is written atomically after every iteration, and a run resumed from it gives the same
numbers as an uninterrupted one (Adam's moments and both random streams are in it).

:func:`load_checkpoint` reads a file with ``torch.load(weights_only=True)`` (so no code in
it ever runs), then checks every entry above against the machine its config names: types,
keys, shapes, finiteness, the fingerprint, and that ``initial`` *is* that machine's compiled
W(0) (so a checkpoint of a 2-base run relabelled as 3 bases is refused even where the
tensor shapes happen to agree). Whatever is wrong becomes one NeurovmError line.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import math
import os
import pickle
import re
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import SimpleNamespace
from typing import Any, BinaryIO

import numpy as np
import torch

from neurovm import limits
from neurovm.atomic import refuse_special, write_bytes
from neurovm.errors import NeurovmError, show, show_path
from neurovm.experiments.checkpoint_adam import _fail, _int, _is_tensor, check_adam, reorder_adam
from neurovm.experiments.train_config import TrainConfig, field_errors, text_field_errors
from neurovm.experiments.tuning import frozen_key_projections, param_groups

FORMAT = "neurovm-train-2"
FORMATS = ("neurovm-train-1", FORMAT)  # those this version reads
TOP_KEYS = ("format", "iteration", "config", "weights", "initial", "adam", "rng")
CONFIG_KEYS = tuple(f.name for f in fields(TrainConfig))


@dataclass
class TrainState:
    cfg: TrainConfig
    params: dict[str, torch.Tensor]  # Omega: leaf tensors, requires_grad
    initial: dict[str, torch.Tensor]  # W_C(0)
    optimizer: torch.optim.Adam
    noise_rng: np.random.Generator
    iteration: int = 0  # iterations done
    rows: list[dict] = field(default_factory=list)
    #: --freeze-keys: per connection Q = I - P_F [N_src, N_src], P_F the projection onto the
    #: frozen keys' codes; after every optimizer step W <- W(0) + (W - W(0)) Q
    keep: dict[str, torch.Tensor] = field(default_factory=dict)

    def hold_frozen_keys(self) -> None:
        """Put the frozen keys' recalls back to the compiled ones (exactly, for any codes)."""
        with torch.no_grad():
            for c, q in self.keep.items():
                w, w0 = self.params[c], self.initial[c]
                w.copy_((w0.double() + (w.double() - w0.double()) @ q).to(w.dtype))


def check_trainable(nvm, names: tuple[str, ...]) -> None:
    from neurovm.blocks.machine import PROBLEM_CONNECTIONS, TRAINABLE

    plastic = {c.name for c in nvm.conns if c.plastic}
    for n in names:
        if n not in nvm.weights or n in PROBLEM_CONNECTIONS or n in plastic:
            raise NeurovmError(
                f"--trainable: {n!r} is not a trainable connection (problem connections and "
                f"plastic ones are not); the paper's are {', '.join(TRAINABLE)}")


def new_state(cfg: TrainConfig, nvm) -> TrainState:
    check_trainable(nvm, cfg.trainable)
    initial = {c: nvm.weights[c].detach().clone() for c in cfg.trainable}
    params = {c: w.clone().requires_grad_(True) for c, w in initial.items()}
    # Adam with the paper's learning rate and default betas / eps
    opt = torch.optim.Adam(param_groups(cfg, params), lr=cfg.lr)
    rng = np.random.default_rng([cfg.seed, 1])  # the exploration noise, one stream per run
    torch.manual_seed(cfg.seed)  # the torch state saved: the seed's (resume31 R3: the process's)
    return TrainState(cfg, params, initial, opt, rng, keep=frozen_key_projections(cfg, nvm))


def save_checkpoint(path: Path, state: TrainState) -> None:
    """Tensors and plain values only, written to a temporary file and renamed into place."""
    ckpt = {
        "format": FORMAT,
        "machine": fingerprint_for(state.cfg.bases),
        "iteration": state.iteration,
        "config": state.cfg.as_dict(),
        "weights": {c: w.detach().clone() for c, w in state.params.items()},
        "initial": state.initial,
        "adam": state.optimizer.state_dict(),
        "rng": {"numpy_noise": state.noise_rng.bit_generator.state,
                "torch": torch.get_rng_state()},
    }
    if len(state.rows) >= state.iteration:  # each iteration's mean reward, where the rows are
        # known: a resume keeps only metrics rows of this run (fuzz16 A3)
        ckpt["rewards"] = [float(r["mean_reward"]) for r in state.rows[:state.iteration]]
    buffer = io.BytesIO()  # torch reports a full disk as a RuntimeError, not an OSError:
    torch.save(ckpt, buffer)  # serialized in memory, the file is written as any other
    write_bytes(path, buffer.getvalue())


def restore_state(cfg: TrainConfig, nvm, ckpt: dict) -> TrainState:
    """The state a checkpoint holds, for a run configured as ``cfg`` (checked against it)."""
    if diff := cfg.difference(TrainConfig.from_dict(ckpt["config"])):
        raise NeurovmError(f"--resume: the checkpoint was trained with {diff[0]}={diff[1]!r}, "
                           f"not {diff[2]!r}")
    state = new_state(cfg, nvm)
    with torch.no_grad():
        for c, w in ckpt["weights"].items():
            state.params[c].copy_(w)
            state.initial[c] = ckpt["initial"][c]
    state.optimizer.load_state_dict(reorder_adam(ckpt["adam"], tuple(ckpt["config"]["trainable"]),
                                                 cfg.trainable))
    state.noise_rng.bit_generator.state = ckpt["rng"]["numpy_noise"]
    torch.set_rng_state(ckpt["rng"]["torch"])
    state.iteration = int(ckpt["iteration"])
    return state


# --------------------------------------------------------------------------- the machine


def machine_fingerprint(compiled) -> str:
    """A short hash of what a weight means: the program (its listing), every register's
    symbols and layer size, every connection's ends. Not of float values (the IK table is
    solved numerically), so the same machine hashes the same on every computer."""
    compiled = getattr(compiled, "compiled", compiled)  # an NVM or a CompiledNVM
    prog = compiled.program
    desc = {
        "listing": prog.listing(),
        "registers": [[r.name, bool(r.real), r.size, list(r.symbols or ())]
                      for r in prog.registers],
        "connections": [[c.name, c.src, c.dst, bool(c.plastic)] for c in prog.connections],
        "sizes": dict(sorted(compiled.sizes.items())),
    }
    text = json.dumps(desc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:32]


def fingerprint_for(bases: int) -> str:
    """The fingerprint of the machine a training run on ``bases`` bases uses."""
    from neurovm.experiments.train import network  # train imports this module

    return machine_fingerprint(network(bases, "float32"))


# --------------------------------------------------------------------------- loading


def _read_file(path: str | os.PathLike[str], read: Callable[[BinaryIO], Any]) -> Any:
    """``read(f)`` of the checkpoint file opened for reading; one NeurovmError line where it
    cannot be (missing, a folder, a FIFO or device, unreadable, an invalid path)."""
    if not isinstance(path, (str, os.PathLike)):  # (ckpt32 X3: open(3) read descriptor 3,
        # whatever file the process had there, and closed it)
        raise TypeError(f"a checkpoint's path must be a file name, got {type(path).__name__}")
    name = show_path(path)
    refuse_special(path, "a checkpoint file")
    try:
        with open(path, "rb") as f:
            return read(f)
    except FileNotFoundError:
        raise NeurovmError(f"{name}: no such checkpoint") from None
    except IsADirectoryError:
        raise NeurovmError(f"{name}: is a folder, not a checkpoint file") from None
    except OSError as e:
        raise NeurovmError(f"{name}: cannot read: {e.strerror or e}") from None
    except ValueError:
        raise NeurovmError(f"{name}: not a valid path") from None


def checkpoint_sha256(path: str | os.PathLike[str]) -> str:
    """The SHA-256 of a checkpoint file's bytes (what a survey records of its weights)."""
    return _read_file(path, lambda f: hashlib.file_digest(f, "sha256").hexdigest())


def safe_load(path: str | os.PathLike[str]) -> Any:
    """``torch.load(path, weights_only=True)``; a file it refuses is one line saying what
    the file is not, and that nothing in it was executed."""
    name = show_path(path)
    size, head = _read_file(path, lambda f: (os.fstat(f.fileno()).st_size, f.read(8)))
    if os.path.isdir(path):
        raise NeurovmError(f"{name}: is a folder, not a checkpoint file")
    if size == 0:
        raise NeurovmError(f"{name}: not a neurovm checkpoint: the file is empty")
    try:
        with warnings.catch_warnings():  # torch warns over many lines about odd pickles
            warnings.simplefilter("ignore")
            return torch.load(path, weights_only=True, map_location="cpu")
    except (pickle.UnpicklingError, RuntimeError, EOFError, zipfile.BadZipFile, OSError,
            ValueError, TypeError, KeyError, AttributeError, IndexError, UnicodeDecodeError,
            MemoryError, OverflowError) as e:
        # torch.load's own text runs over many lines; say what the file is instead
        refused = (isinstance(e, pickle.UnpicklingError) and "Weights only load" in str(e)
                   and (head.startswith(b"PK") or head[:1] == b"\x80"))
        if head.lstrip()[:1] in (b"{", b"["):
            what = "it is JSON text, not a torch file"
        elif head.startswith(b"PK") and not _torch_zip(path):
            what = "a zip archive without a torch file's data.pkl"
        elif refused:
            what = "it holds Python objects beyond tensors and plain values, refused unread"
        elif head.startswith(b"PK"):
            what = "a damaged or truncated torch file"
        else:
            what = "not a torch file"
        raise NeurovmError(f"{name}: not a neurovm checkpoint: {what} (nothing in it was "
                           "executed)") from None


def _torch_zip(path: str | os.PathLike[str]) -> bool:  # torch.save writes a data.pkl
    with contextlib.suppress(zipfile.BadZipFile, OSError, ValueError), zipfile.ZipFile(path) as z:
        return any(n.endswith("data.pkl") for n in z.namelist())
    return True  # not readable as a zip: the caller's other words apply


def load_checkpoint(path: str | os.PathLike[str]) -> dict:
    """A checked checkpoint: loaded safely and matched against the machine it names."""
    ckpt = safe_load(path)  # (fuzz16 B1: 123 was read as a descriptor; _read_file says so)
    check_checkpoint(ckpt, show_path(path))
    return ckpt


# --------------------------------------------------------------------------- the schema


LATER_KEYS = ("world", "penalty_discount", "freeze_keys")


def config_errors(cfg: dict) -> list[str]:
    """What is wrong with a training config given as plain values (empty: nothing)."""
    from neurovm.blocks.machine import TRAINABLE

    bad: list[str] = []
    if not isinstance(cfg, dict):
        return [f"config must be a mapping, got {show(cfg)}"]
    keys = set(cfg)
    # keys that came later: a checkpoint without one was trained at its default (the default
    # world, the paper's undiscounted reward-to-go, no frozen keys)
    missing = [k for k in CONFIG_KEYS if k not in keys and k not in LATER_KEYS]
    extra = [k for k in cfg if k not in CONFIG_KEYS]
    if missing:
        bad.append(f"config lacks {', '.join(missing)}")
    if extra:
        bad.append(f"config has unknown key {show(extra[0])}")
    if bad:
        return bad
    bad = field_errors(cfg, prefix="config ")
    if not (cfg["address"] is None or isinstance(cfg["address"], str)):
        bad.append(f"config address = {show(cfg['address'])} must be text or None")
    elif cfg["address"] is not None and cfg.get("backend") != "ray":  # as --address wants
        bad.append(f"config address = {show(cfg['address'])} is for backend ray, not "
                   f"{show(cfg.get('backend'))}")
    if not bad and max(cfg["blocks"]) > cfg["bases"]:
        bad.append(f"config blocks = {show(cfg['blocks'])} do not fit on {cfg['bases']} bases")
    bad += text_field_errors(cfg)
    trainable = cfg["trainable"]
    if not (isinstance(trainable, (list, tuple)) and trainable
            and all(isinstance(t, str) for t in trainable)):
        bad.append(f"config trainable = {show(trainable)} must be a list of connection names")
    elif len(set(trainable)) != len(trainable):
        twice = next(t for i, t in enumerate(trainable) if t in trainable[:i])
        bad.append(f"config trainable names {show(twice)} twice")
    elif any(t not in TRAINABLE for t in trainable):
        odd = next(t for t in trainable if t not in TRAINABLE)
        bad.append(f"config trainable names {show(odd)}, not a trainable connection")
    return bad


def check_checkpoint(ckpt: Any, source: str = "<checkpoint>") -> None:
    """Raise one NeurovmError line for the first thing wrong with ``ckpt`` (see the module
    docstring), including a mismatch with the compiled machine its config names."""
    if not isinstance(ckpt, dict):
        raise _fail(source, f"it holds a {type(ckpt).__name__}, not a checkpoint's mapping")
    fmt = ckpt.get("format")
    if fmt not in FORMATS:
        if "format" not in ckpt:
            raise _fail(source, "it has no 'format' entry")
        raise _fail(source, f"format {show(fmt)}, expected {FORMAT}")
    want = set(TOP_KEYS) | ({"machine"} if fmt == FORMAT else set())
    missing = [k for k in TOP_KEYS + ("machine",) if k in want and k not in ckpt]
    if missing:
        raise _fail(source, f"it lacks the {show(missing[0])} entry")
    extra = [k for k in ckpt if k not in want | {"rewards"}]  # (rewards: since fuzz16 A3)
    if extra:
        raise _fail(source, f"unknown entry {show(extra[0])}")
    if not _int(ckpt["iteration"], 0, limits.MAX_ITERATIONS):
        raise _fail(source, f"iteration {show(ckpt['iteration'])} is not a count of iterations")
    errs = config_errors(ckpt["config"])
    if errs:
        raise _fail(source, errs[0])
    cfg = ckpt["config"]
    nvm = _machine(cfg)
    if fmt == FORMAT:
        mine = machine_fingerprint(nvm)
        if ckpt["machine"] != mine:
            raise _fail(source, f"it was trained on another machine (fingerprint "
                                f"{show(ckpt['machine'], 40)}) than its config names "
                                f"({cfg['bases']} bases: {mine[:12]}...)")
    trainable = list(cfg["trainable"])
    for entry in ("weights", "initial"):
        _check_tensors(ckpt[entry], entry, trainable, nvm, source, getattr(torch, cfg["dtype"]))
    _check_initial(ckpt["initial"], nvm, cfg, source)
    if cfg.get("freeze_keys"):  # patterns parse (config_errors); here they must name keys
        from neurovm.experiments.tuning import frozen_key_projections, frozen_keys_moved

        try:
            keep = frozen_key_projections(SimpleNamespace(freeze_keys=cfg["freeze_keys"]), nvm)
        except (NeurovmError, KeyError) as e:
            raise _fail(source, f"config freeze_keys: {e}") from None
        if moved := frozen_keys_moved(keep, ckpt["weights"], ckpt["initial"]):
            raise _fail(source, f"config freeze_keys holds {cfg['freeze_keys']}, but weights."
                                f"{moved[0]} moved those keys' recalls by {moved[1]:.2g}")
    try:  # the run's own checks of its settings, named as the config's fields
        run_cfg = TrainConfig.from_dict(cfg)
    except NeurovmError as e:
        raise _fail(source, "config: " + re.sub(r"--([a-z][a-z-]*)",
                                                lambda m: m.group(1).replace("-", "_"), str(e))
                    ) from None
    if ckpt["iteration"] > run_cfg.iterations:
        raise _fail(source, f"iteration {ckpt['iteration']} exceeds its config's iterations "
                            f"{run_cfg.iterations}")
    check_adam(ckpt["adam"], trainable, nvm, run_cfg, ckpt["iteration"], source)
    # a tensor without moments never got a gradient, so never moved (fuzz26 A2: one that no
    # episode recalls); one that moved without them had its moments dropped
    if moved := next((t for k, t in enumerate(trainable) if k not in ckpt["adam"]["state"]
                      and not torch.equal(ckpt["weights"][t], ckpt["initial"][t])), None):
        raise _fail(source, f"adam keeps no moments of {moved}, whose weights moved (they "
                            "were dropped)")
    _check_rng(ckpt["rng"], source)
    if "rewards" in ckpt and not (isinstance(r := ckpt["rewards"], list) and len(r) == ckpt[
            "iteration"] and all(type(x) is float and math.isfinite(x) for x in r)):
        raise _fail(source, "rewards must be one finite mean reward per iteration done")


def _machine(cfg: dict):
    from neurovm.experiments.train import network  # train imports this module

    return network(int(cfg["bases"]), cfg["dtype"])


def _check_tensors(d: Any, entry: str, trainable: list[str], nvm, source: str,
                   dtype: torch.dtype) -> None:
    if not isinstance(d, dict):
        raise _fail(source, f"{entry} must map connection names to tensors, got {show(d)}")
    extra = [k for k in d if k not in trainable]
    if extra:
        raise _fail(source, f"{entry} holds {show(extra[0])}, not among config trainable")
    for c in trainable:
        if c not in d:
            raise _fail(source, f"{entry} lacks connection {show(c)}")
        w = d[c]
        if not _is_tensor(w) or w.layout != torch.strided or not w.is_floating_point():
            raise _fail(source, f"{entry}[{show(c)}] is not a dense floating-point tensor")
        shape = tuple(nvm.weights[c].shape)
        if tuple(w.shape) != shape:
            raise _fail(source, f"{entry}[{show(c)}] has shape {list(w.shape)}, the machine's "
                                f"{c} is {list(shape)}")
        if not bool(torch.isfinite(w).all()):
            raise _fail(source, f"{entry}[{show(c)}] holds NaN or infinite values")
        if w.dtype != dtype:
            raise _fail(source, f"{entry}[{show(c)}] is {str(w.dtype).removeprefix('torch.')},"
                                f" the config's dtype is {str(dtype).removeprefix('torch.')}")
        if w.requires_grad:
            raise _fail(source, f"{entry}[{show(c)}] carries an autograd flag (requires_grad)")


def _check_initial(initial: dict, nvm, cfg: dict, source: str) -> None:
    """``initial`` must be the compiled W(0) of the config's machine: the symbolic
    connections exactly (to float32 rounding), ``ik`` to 0.05 rad (it is solved numerically,
    so another computer's table may differ in the last digits, never by a base's angle)."""
    for c, w in initial.items():
        w0 = nvm.weights[c].detach().to("cpu").double()
        tol = 0.05 if c == "ik" else 1e-5
        if float((w.double() - w0).abs().max()) > tol:
            raise _fail(source, f"initial[{show(c)}] is not the compiled weights of the "
                                f"machine its config names ({cfg['bases']} bases): trained "
                                "on another machine?")


def _check_rng(rng: Any, source: str) -> None:
    if not isinstance(rng, dict) or set(rng) != {"numpy_noise", "torch"}:
        raise _fail(source, "rng must hold 'numpy_noise' and 'torch' states")
    try:
        np.random.PCG64().state = st = rng["numpy_noise"]
        # numpy takes any integers; a PCG64 it made has an odd increment (2 x stream + 1)
        # and a cached half-word flag of 0 or 1 (fuzz15 F4: an even one changed the noise)
        ok = st["state"]["inc"] % 2 == 1 and st["has_uint32"] in (0, 1) and not isinstance(
            st["has_uint32"], bool)
    except (TypeError, ValueError, KeyError, OverflowError):
        ok = False
    if not ok:
        raise _fail(source, "rng numpy_noise is not a PCG64 state")
    t = rng["torch"]
    if (not _is_tensor(t) or t.dtype != torch.uint8
            or tuple(t.shape) != tuple(torch.get_rng_state().shape)):
        raise _fail(source, "rng torch is not a torch CPU generator state")
    try:
        torch.Generator().set_state(t)
    except (RuntimeError, TypeError, ValueError):
        raise _fail(source, "rng torch is not a torch CPU generator state") from None
