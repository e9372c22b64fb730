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
RUNTIME_FIELDS = ("iterations", "workers", "backend", "address",
                  # the held-out check reads the weights, it never changes them
                  "heldout_problems", "heldout_noisy", "heldout_every")
ALGOS = ("vpg", "ppo")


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
    # beside the paper's VPG (the default, unchanged): what makes tuning work in practice
    # (experiments/tuning.py); each option leaves the episodes (the physics budget) as they are
    algo: str = field(default="vpg", metadata=_doc(
        "Policy-gradient algorithm: the paper's vanilla policy gradient, or PPO's clipped "
        "surrogate over several epochs per batch.", choices=ALGOS))
    ppo_epochs: int = field(default=4, metadata=_doc(
        "PPO: optimisation epochs (Adam steps) over each batch of episodes.", min=1))
    ppo_clip: float = field(default=0.2, metadata=_doc(
        "PPO: clip range epsilon_c of the ratio pi_new / pi_old."))
    advantage_norm: str = field(default="none", metadata=_doc(
        "Normalise the advantages R - b over each batch (mean 0, std 1).",
        choices=("none", "batch")))
    noise: str = field(default="independent", metadata=_doc(
        "Exploration noise: independent per episode (the paper) or antithetic pairs (z, -z).",
        choices=("independent", "antithetic")))
    lr_per_connection: str = field(default="", metadata=_doc(
        "Adam learning rates for some connections, e.g. ik=0.0001,tc=0.0002 (others: --lr)."))
    lr_scale: str = field(default="none", metadata=_doc(
        "fan-in: divide each connection's learning rate by its source layer's size, so one "
        "Adam step moves a recalled vector by about the rate, not rate x size.",
        choices=("none", "fan-in")))
    heldout_problems: int = field(default=64, metadata=_doc(
        "Held-out problems for the compiled-vs-tuned check at the end (0: none).", min=0))
    heldout_noisy: int = field(default=15, metadata=_doc(
        "Noisy episodes per held-out problem (besides the noiseless one).", min=0))
    heldout_every: int = field(default=0, metadata=_doc(
        "Also run the held-out check every this many iterations (0: only at the end).", min=0))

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
        self.lr_per_connection = self.lr_per_connection or ""
        unknown = set(learning_rates(self)) - set(self.trainable)
        if unknown:
            raise NeurovmError(f"--lr-per-connection: {', '.join(sorted(unknown))} not among "
                               f"the trained connections ({', '.join(self.trainable)})")
        if not 0 < self.ppo_clip < 1:
            raise NeurovmError("--ppo-clip must be between 0 and 1")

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


def learning_rates(cfg: TrainConfig) -> dict[str, float]:
    """``--lr-per-connection`` as {connection: learning rate} (connections not named: --lr)."""
    out: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in cfg.lr_per_connection.split(","))):
        name, _, value = part.partition("=")
        try:
            lr = float(value)
        except ValueError:
            lr = -1.0
        if not name.strip() or lr <= 0:
            raise NeurovmError(f"--lr-per-connection: expected CONNECTION=RATE (a positive "
                               f"number), got {part!r}")
        out[name.strip()] = lr
    return out
