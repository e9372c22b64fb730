"""A training run's state and its checkpoint (``DIR/checkpoint.pt``).

The checkpoint holds tensors and plain values only, so it loads with
``torch.load(weights_only=True)``; it is written atomically after every iteration, and a
run resumed from it gives the same numbers as an uninterrupted one (Adam's moments and both
random streams are in it).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from neurovm.atomic import atomic_path
from neurovm.errors import NeurovmError
from neurovm.experiments.train_config import TrainConfig
from neurovm.experiments.tuning import param_groups

FORMAT = "neurovm-train-1"


@dataclass
class TrainState:
    cfg: TrainConfig
    params: dict[str, torch.Tensor]  # Omega: leaf tensors, requires_grad
    initial: dict[str, torch.Tensor]  # W_C(0)
    optimizer: torch.optim.Adam
    noise_rng: np.random.Generator
    iteration: int = 0  # iterations done
    rows: list[dict] = field(default_factory=list)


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
    return TrainState(cfg, params, initial, opt, rng)


def save_checkpoint(path: Path, state: TrainState) -> None:
    """Tensors and plain values only, written to a temporary file and renamed into place."""
    ckpt = {
        "format": FORMAT,
        "iteration": state.iteration,
        "config": state.cfg.as_dict(),
        "weights": {c: w.detach().clone() for c, w in state.params.items()},
        "initial": state.initial,
        "adam": state.optimizer.state_dict(),
        "rng": {"numpy_noise": state.noise_rng.bit_generator.state,
                "torch": torch.get_rng_state()},
    }
    with atomic_path(path) as tmp:
        torch.save(ckpt, tmp)


def load_checkpoint(path: Path | str) -> dict:
    try:
        return torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise NeurovmError(f"{path}: no such checkpoint") from None
    except Exception as e:  # noqa: BLE001 - a torn or foreign file
        raise NeurovmError(f"{path}: not a neurovm training checkpoint ({e})") from None


def restore_state(cfg: TrainConfig, nvm, ckpt: dict) -> TrainState:
    """The state a checkpoint holds, for a run configured as ``cfg`` (checked against it)."""
    want = cfg.fixed()
    for k, v in TrainConfig.from_dict(ckpt["config"]).fixed().items():
        if want[k] != v:
            raise NeurovmError(f"--resume: the checkpoint was trained with {k}={v!r}, "
                               f"not {want[k]!r}")
    state = new_state(cfg, nvm)
    with torch.no_grad():
        for c, w in ckpt["weights"].items():
            state.params[c].copy_(w)
            state.initial[c] = ckpt["initial"][c]
    state.optimizer.load_state_dict(ckpt["adam"])
    state.noise_rng.bit_generator.state = ckpt["rng"]["numpy_noise"]
    torch.set_rng_state(ckpt["rng"]["torch"])
    state.iteration = int(ckpt["iteration"])
    return state
