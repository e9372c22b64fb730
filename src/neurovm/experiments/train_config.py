"""The training run's configuration: one dataclass, every field documented once.

``neurovm train`` builds its options from these fields (names, defaults and help), so a
default is written here and nowhere else. The defaults follow the paper (§3.5: 64
iterations of 16 problems x 16 episodes, 5 blocks on 5 bases) and reference-facts §4.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from neurovm.errors import NeurovmError

TRAIN_STREAM = 31_415  # problem streams: training and evaluation never share a problem
EVAL_STREAM = 27_182
#: fields that only say how episodes are run: they never change a number, so they may
#: differ between a checkpoint and the run that resumes it
RUNTIME_FIELDS = ("iterations", "workers", "backend", "address")


def _doc(text: str, **more) -> dict:
    return {"help": text, **more}


@dataclass
class TrainConfig:
    """What a training run does (the paper's §3.5 by default)."""

    iterations: int = field(default=64, metadata=_doc("Training iterations.", min=0))
    problems: int = field(default=16, metadata=_doc("Problems per iteration (P).", min=1))
    episodes: int = field(default=16, metadata=_doc(
        "Episodes per problem (N): one noiseless, N - 1 noisy.", min=2))
    blocks: tuple[int, ...] = field(default=(5,), metadata=_doc(
        "Blocks per problem (a count, or a range like 3-5 sampled uniformly)."))
    bases: int = field(default=5, metadata=_doc("Tower bases.", min=2))
    seed: int = field(default=0, metadata=_doc("Random seed (problems, noise)."))
    trainable: tuple[str, ...] = field(default=(), metadata=_doc(
        "Comma-separated connections to train (default: the paper's Omega, eq. 15)."))
    lr: float = field(default=0.0005, metadata=_doc("Adam learning rate."))
    epsilon: float = field(default=0.0174, metadata=_doc(
        "Standard deviation of the joint-command noise, eq. 13 (rad)."))
    dtype: str = field(default="float32", metadata=_doc(
        "NVM floating-point precision.", choices=("float32", "float64")))
    workers: int | None = field(default=None, metadata=_doc(
        "Physics worker processes (default: one per CPU).", min=1))
    backend: str = field(default="local", metadata=_doc(
        "Where the physics runs.", choices=("local", "ray")))
    address: str | None = field(default=None, metadata=_doc(
        "Ray cluster address (default: a local Ray)."))

    def __post_init__(self) -> None:
        from neurovm.blocks.machine import TRAINABLE

        self.blocks = tuple(int(b) for b in self.blocks)
        self.trainable = tuple(self.trainable) or TRAINABLE
        if self.episodes < 2:
            raise NeurovmError("--episodes must be at least 2 (one noiseless, one or more noisy)")
        if self.problems < 1 or self.iterations < 0:
            raise NeurovmError("--problems must be >= 1 and --iterations >= 0")
        if max(self.blocks) > self.bases:
            raise NeurovmError(f"--blocks {max(self.blocks)} needs at least as many --bases")
        if self.epsilon <= 0:
            raise NeurovmError("--epsilon must be positive")

    def fixed(self) -> dict:
        """What must match between a checkpoint and a resumed run."""
        return {k: v for k, v in self.as_dict().items() if k not in RUNTIME_FIELDS}

    def as_dict(self) -> dict:
        d = asdict(self)
        d["blocks"] = list(self.blocks)
        d["trainable"] = list(self.trainable)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """The inverse of :meth:`as_dict` (a checkpoint's ``config``)."""
        return cls(**{**d, "blocks": tuple(d["blocks"]), "trainable": tuple(d["trainable"])})
