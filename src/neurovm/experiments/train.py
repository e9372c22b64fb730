"""`neurovm train` and `neurovm evaluate`: fine-tuning the compiled NVM by vanilla policy
gradient (paper §3.5, §4.2; reference-facts §4).

One iteration, top to bottom (:func:`train_iteration`):

1. sample P problems from ``default_rng([TRAIN_STREAM, seed, iteration])``;
2. one batched NVM forward pass over the P problems, with autograd: the trainable
   connections Omega are shared leaf tensors, the problems' loc_of/obj_at/goal per-instance
   weights; it yields the mean joint vectors v_jnt at every motion tick of every problem;
3. draw the exploration noise eps * z for the N - 1 noisy episodes of every problem in this
   (parent) process from one seeded generator, so no number depends on workers or backend;
4. run the episodes in PyBullet in parallel (:func:`neurovm.parallel.run_jobs`, one job per
   problem: its noiseless episode, then its N - 1 noisy ones);
5. rewards (eq. 14), rewards-to-go (eq. 16), baseline (eq. 17), and the surrogate loss whose
   gradient is eq. 18 (:mod:`neurovm.experiments.rl`); backprop through every tick; Adam.

``DIR/checkpoint.pt`` (written atomically after every iteration) holds tensors and plain
values only, so it loads with ``torch.load(weights_only=True)``; ``--resume`` continues from
it and gives the same numbers as an uninterrupted run.
"""

from __future__ import annotations

import csv
import io
import json
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import click
import numpy as np
import torch

from neurovm import limits
from neurovm.atomic import atomic_path, write_text
from neurovm.checkpoint_check import FORMAT as CHECKPOINT_FORMAT
from neurovm.checkpoint_check import check_train_values, fingerprint_for
from neurovm.checkpoint_check import load_checkpoint as checked_checkpoint
from neurovm.clitypes import (
    EPSILON,
    LR,
    OUT_DIR,
    SEED,
    SEED_HELP,
    WORKERS,
    backend_callback,
    bounded_int,
)
from neurovm.errors import NeurovmError
from neurovm.experiments import rl

MAX_HEIGHT = 3
SIM = "pybullet"
TRAIN_STREAM = 31_415  # problem streams: training and evaluation never share a problem
EVAL_STREAM = 27_182
CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"
MAX_TICKS = 20_000  # a restacking run takes < 1,300 ticks; a broken one stops here


@dataclass
class TrainConfig:
    iterations: int = 64
    problems: int = 16
    episodes: int = 16
    blocks: tuple[int, ...] = (5,)
    bases: int = 5
    seed: int = 0
    trainable: tuple[str, ...] = ()  # empty: the paper's Omega (blocks.machine.TRAINABLE)
    lr: float = 0.0005
    epsilon: float = 0.0174
    dtype: str = "float32"
    # how the episodes are run: never changes a number, so free to differ on --resume
    workers: int | None = None
    backend: str = "local"
    address: str | None = None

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
        check_train_values(self)

    def fixed(self) -> dict:
        """What must match between a checkpoint and a resumed run."""
        skip = {"iterations", "workers", "backend", "address"}
        return {k: v for k, v in self.as_dict().items() if k not in skip}

    def as_dict(self) -> dict:
        d = asdict(self)
        d["blocks"] = list(self.blocks)
        d["trainable"] = list(self.trainable)
        return d


# --------------------------------------------------------------------------- problems, network


def training_problems(cfg: TrainConfig, iteration: int) -> list:
    """The P problems of ``iteration`` (a function of seed and iteration only)."""
    from neurovm.blocks.problem import sample_problem

    rng = np.random.default_rng([TRAIN_STREAM, cfg.seed, iteration])
    return [sample_problem(rng, int(rng.choice(cfg.blocks)), cfg.bases, MAX_HEIGHT)
            for _ in range(cfg.problems)]


def evaluation_problems(n: int, blocks: tuple[int, ...], bases: int, seed: int) -> list:
    """Held-out problems: a stream no training run draws from."""
    from neurovm.blocks.problem import sample_problem

    rng = np.random.default_rng([EVAL_STREAM, seed])
    return [sample_problem(rng, int(rng.choice(blocks)), bases, MAX_HEIGHT) for _ in range(n)]


def network(cfg_bases: int, dtype: str):
    from neurovm.episode import restack_nvm

    return restack_nvm(cfg_bases, MAX_HEIGHT, SIM, dtype)


def check_trainable(nvm, names: tuple[str, ...]) -> None:
    from neurovm.blocks.machine import PROBLEM_CONNECTIONS

    plastic = {c.name for c in nvm.conns if c.plastic}
    for n in names:
        if n not in nvm.weights or n in PROBLEM_CONNECTIONS or n in plastic:
            raise NeurovmError(
                f"--trainable: {n!r} is not a trainable connection (problem connections and "
                f"plastic ones are not); the paper's are {', '.join(_paper_omega())}")


def _paper_omega() -> tuple[str, ...]:
    from neurovm.blocks.machine import TRAINABLE

    return TRAINABLE


def joint_means(nvm, problems: list, params: dict[str, torch.Tensor]) -> list[torch.Tensor]:
    """One batched NVM run: v_jnt at every motion of every problem, ``[T_p, 6]`` each.

    Runs under autograd when ``params`` require grad: the means then carry the graph back
    through every tick to the trainable weights (gates are detached in the network).
    """
    from neurovm.bench import batched_weights

    w = batched_weights(nvm, problems)  # loc_of, obj_at, goal: [P, N, M] per instance
    run = nvm.run(len(problems), weights={**w, **params}, max_ticks=MAX_TICKS, outputs=("jnt",))
    out = []
    for per in run.outputs["jnt"]:
        if per:
            out.append(torch.stack([v for _, v in per]))
        else:  # a run that never moved (only possible with badly broken weights)
            out.append(torch.zeros(0, 6, dtype=nvm.dtype))
    return out


def physics(problems: list, means: list[np.ndarray], noise: list[np.ndarray], *,
            workers: int | None, backend: str, address: str | None) -> list[dict]:
    """Every problem's episodes (:func:`rl.episode_job`), in problem order."""
    from neurovm.parallel import JobFailed, run_jobs

    jobs = [(p, m, z) for p, m, z in zip(problems, means, noise)]
    results: list = [None] * len(jobs)
    for i, res in run_jobs(rl.episode_job, jobs, workers=workers, backend=backend,
                           address=address):
        if isinstance(res, JobFailed):
            raise JobFailed(f"physics of problem {i}: {res}")
        results[i] = res
    return results


# --------------------------------------------------------------------------- state


@dataclass
class TrainState:
    cfg: TrainConfig
    params: dict[str, torch.Tensor]  # Omega: leaf tensors, requires_grad
    initial: dict[str, torch.Tensor]  # W_C(0)
    optimizer: torch.optim.Adam
    noise_rng: np.random.Generator
    iteration: int = 0  # iterations done
    rows: list[dict] = field(default_factory=list)


def new_state(cfg: TrainConfig, nvm) -> TrainState:
    check_trainable(nvm, cfg.trainable)
    initial = {c: nvm.weights[c].detach().clone() for c in cfg.trainable}
    params = {c: w.clone().requires_grad_(True) for c, w in initial.items()}
    # Adam with the paper's learning rate and default betas / eps
    opt = torch.optim.Adam(list(params.values()), lr=cfg.lr)
    rng = np.random.default_rng([cfg.seed, 1])  # the exploration noise, one stream per run
    return TrainState(cfg, params, initial, opt, rng)


def save_checkpoint(path: Path, state: TrainState) -> None:
    """Tensors and plain values only, written to a temporary file and renamed into place."""
    ckpt = {
        "format": CHECKPOINT_FORMAT,
        "machine": fingerprint_for(state.cfg.bases),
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
    """Loaded with weights_only=True and checked against the machine its config names."""
    return checked_checkpoint(path)


def restore_state(cfg: TrainConfig, nvm, ckpt: dict) -> TrainState:
    saved = dict(ckpt["config"])
    saved["blocks"] = tuple(saved["blocks"])
    saved["trainable"] = tuple(saved["trainable"])
    want = cfg.fixed()
    for k, v in TrainConfig(**saved).fixed().items():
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


# --------------------------------------------------------------------------- one iteration


def train_iteration(state: TrainState, nvm) -> dict:
    """One VPG iteration; updates ``state`` and returns its metrics row."""
    cfg = state.cfg
    i = state.iteration
    K = cfg.episodes - 1  # noisy episodes per problem
    t0 = time.perf_counter()

    # 1-2. the problems, and the policy's means v_jnt with their graph (float32 by default)
    problems = training_problems(cfg, i)
    means = joint_means(nvm, problems, state.params)
    t_nvm = time.perf_counter()

    # 3. exploration, drawn here in problem order: theta = v + eps z at motion ticks only
    noise = [rl.sample_noise(state.noise_rng, K, len(m), cfg.epsilon) for m in means]

    # 4. physics, in parallel; row 0 of every result is the noiseless episode
    plain = [m.detach().double().numpy() for m in means]
    results = physics(problems, plain, noise, workers=cfg.workers, backend=cfg.backend,
                      address=cfg.address)
    t_phys = time.perf_counter()

    # 5. eq. 18. Each problem adds -(1/(P K)) sum_{n,t} (R - b) log phi(theta | v, eps^2 I);
    # the normalisation only rescales the gradient, and Adam is nearly invariant to a
    # constant scale of its gradients (only its tiny eps term is not), so summing over
    # problems (reference-facts §4) or averaging gives practically the same steps.
    scale = 1.0 / (cfg.problems * K)
    loss = torch.zeros((), dtype=torch.float64)
    for m, z, res in zip(means, noise, results):
        if len(m) == 0:
            continue  # no motions: nothing to credit
        pen, dist = res["penalties"][1:], res["distance"][1:]  # the noisy episodes
        loss = loss + rl.surrogate_loss(m, z, rl.advantages(pen, dist), cfg.epsilon, scale)
    state.optimizer.zero_grad()
    if loss.requires_grad:
        loss.backward()
        state.optimizer.step()
    state.iteration = i + 1
    t_back = time.perf_counter()

    # metrics: episode return = sum_t r_t = R_0 (eq. 14), mean over episodes and problems
    noisy_ret = [-(r["penalties"][1:].sum(1) + r["distance"][1:]) for r in results]
    plain_ret = [-(r["penalties"][0].sum() + r["distance"][0]) for r in results]
    row = {
        "iteration": i,
        "mean_reward": float(np.mean(np.concatenate(noisy_ret))),
        "mean_symbolic_distance": float(np.mean([r["distance"][1:].mean() for r in results])),
        "noiseless_symbolic_distance": float(np.mean([r["distance"][0] for r in results])),
        "noiseless_reward": float(np.mean(plain_ret)),
        "mean_movement_penalty": float(np.mean([r["penalties"][1:].sum(1).mean()
                                                for r in results])),
        "motions": float(np.mean([len(m) for m in means])),
    }
    with torch.no_grad():  # ||W_C(i+1) - W_C(0)||_inf, after this iteration's step
        for c, w in state.params.items():
            row[f"max_change_{c}"] = float((w - state.initial[c]).abs().max())
    row["seconds"] = t_back - t0
    row["nvm_seconds"] = t_nvm - t0
    row["physics_seconds"] = t_phys - t_nvm
    row["backward_seconds"] = t_back - t_phys
    return row


def metric_columns(trainable: tuple[str, ...]) -> list[str]:
    return (["iteration", "mean_reward", "mean_symbolic_distance", "noiseless_symbolic_distance",
             "noiseless_reward", "mean_movement_penalty", "motions"]
            + [f"max_change_{c}" for c in trainable]
            + ["seconds", "nvm_seconds", "physics_seconds", "backward_seconds"])


# --------------------------------------------------------------------------- files


def read_metrics(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return [{k: (int(v) if k == "iteration" else float(v)) for k, v in row.items()}
                for row in csv.DictReader(f)]


def write_metrics(path: Path, rows: list[dict], columns: list[str]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: repr(r[k]) if isinstance(r[k], float) else r[k] for k in columns})
    write_text(path, buf.getvalue())


def plot_training(rows: list[dict], trainable: tuple[str, ...], figdir: Path) -> list[Path]:
    """Figures 10A (reward, symbolic distance per iteration) and 10B (max-norm change)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figdir.mkdir(parents=True, exist_ok=True)
    it = [r["iteration"] for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(it, [r["mean_reward"] for r in rows], label="noisy episodes")
    ax[0].plot(it, [r["noiseless_reward"] for r in rows], label="noiseless", alpha=0.7)
    ax[0].set(xlabel="training iteration", ylabel="average reward", title="reward")
    ax[1].plot(it, [r["mean_symbolic_distance"] for r in rows], label="noisy episodes")
    ax[1].plot(it, [r["noiseless_symbolic_distance"] for r in rows], label="noiseless", alpha=0.7)
    ax[1].set(xlabel="training iteration", ylabel="average symbolic distance",
              title="symbolic distance")
    for a in ax:
        a.legend()
    fig.tight_layout()
    a_path = figdir / "fig10a_reward_distance.png"
    fig.savefig(a_path, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.8))
    for c in trainable:
        ax.plot(it, [r[f"max_change_{c}"] for r in rows], label=c)
    ax.set(xlabel="training iteration", ylabel=r"$\|W_C^{(i)} - W_C^{(0)}\|_\infty$",
           title="max-norm weight change")
    ax.legend(ncol=2, fontsize=8)
    fig.tight_layout()
    b_path = figdir / "fig10b_weight_change.png"
    fig.savefig(b_path, dpi=110)
    plt.close(fig)
    return [a_path, b_path]


def plot_repeats(runs: list[list[dict]], path: Path) -> Path:
    """Figure 14: reward and symbolic distance of every independent run together."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for r, rows in enumerate(runs):
        it = [x["iteration"] for x in rows]
        ax[0].plot(it, [x["mean_reward"] for x in rows], label=f"run {r}")
        ax[1].plot(it, [x["mean_symbolic_distance"] for x in rows], label=f"run {r}")
    ax[0].set(xlabel="training iteration", ylabel="average reward")
    ax[1].set(xlabel="training iteration", ylabel="average symbolic distance")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- the run


def train(cfg: TrainConfig, out: Path | str, resume: bool = False, log=None) -> list[dict]:
    """Train to ``cfg.iterations`` iterations in ``out``; returns all metrics rows."""
    from torch.utils.tensorboard import SummaryWriter

    out = Path(out)
    ckpt_path = out / CHECKPOINT
    nvm = network(cfg.bases, cfg.dtype)
    if ckpt_path.exists() and not resume:
        raise NeurovmError(f"{out} already holds a training run: pass --resume to continue it "
                           f"or choose another --out")
    if resume and ckpt_path.exists():
        state = restore_state(cfg, nvm, load_checkpoint(ckpt_path))
    else:
        state = new_state(cfg, nvm)
    out.mkdir(parents=True, exist_ok=True)
    columns = metric_columns(cfg.trainable)
    # rows past the checkpoint (a crash between the two writes) are recomputed
    state.rows = [r for r in read_metrics(out / METRICS) if r["iteration"] < state.iteration]
    write_metrics(out / METRICS, state.rows, columns)
    (out / "config.json").write_text(json.dumps(cfg.as_dict(), indent=1) + "\n")
    tb = SummaryWriter(str(out / "tensorboard"), purge_step=state.iteration or None)
    try:
        while state.iteration < cfg.iterations:
            row = train_iteration(state, nvm)
            state.rows.append(row)
            write_metrics(out / METRICS, state.rows, columns)
            save_checkpoint(ckpt_path, state)
            for k in columns[1:]:
                tb.add_scalar(f"train/{k}", row[k], row["iteration"])
            tb.flush()
            plot_training(state.rows, cfg.trainable, out / "figures")
            if log:
                log(f"iteration {row['iteration'] + 1}/{cfg.iterations}: reward "
                    f"{row['mean_reward']:.4f}, symbolic distance "
                    f"{row['mean_symbolic_distance']:.3f} (noiseless "
                    f"{row['noiseless_symbolic_distance']:.3f}), {row['seconds']:.1f} s "
                    f"(nvm {row['nvm_seconds']:.1f}, physics {row['physics_seconds']:.1f}, "
                    f"backward {row['backward_seconds']:.1f})")
    finally:
        tb.close()
    if state.rows:
        plot_training(state.rows, cfg.trainable, out / "figures")
    return state.rows


def train_repeats(cfg: TrainConfig, out: Path | str, repeats: int, resume: bool = False,
                  log=None) -> list[list[dict]]:
    """``repeats`` independent runs with seeds seed, seed + 1, ... in ``out/repeat-<r>``."""
    out = Path(out)
    runs = []
    for r in range(repeats):
        c = TrainConfig(**{**{f.name: getattr(cfg, f.name) for f in fields(cfg)},
                           "seed": cfg.seed + r})
        if log:
            log(f"repeat {r + 1}/{repeats} (seed {c.seed})")
        runs.append(train(c, out / f"repeat-{r}", resume=resume, log=log))
    plot_repeats(runs, out / "figures" / "fig14_repeats.png")
    return runs


# --------------------------------------------------------------------------- evaluation


def evaluation_noise(seed: int, problem: int, episodes: int, motions: int,
                     epsilon: float) -> np.ndarray:
    """eps * z for held-out episodes [K, T, 6]: motion t of episode n gets the same z
    whatever T is, so compiled and tuned weights face the same noise (common random numbers)."""
    rows = [np.random.default_rng([EVAL_STREAM, seed, problem, n]).standard_normal((motions, 6))
            for n in range(episodes)]
    return epsilon * np.asarray(rows).reshape(episodes, motions, 6)


def evaluate(checkpoint: Path | str, problems: int, blocks: tuple[int, ...] | None = None,
             seed: int = 0, *, noisy: int = 0, workers: int | None = None,
             backend: str = "local", address: str | None = None) -> dict:
    """Compiled W(0) vs tuned weights on the same held-out problems, noiseless, in PyBullet.

    With ``noisy`` > 0 also that many episodes per problem with the training's exploration
    noise (the same noise for both weight sets): the objective the training optimises.
    """
    ckpt = load_checkpoint(checkpoint)
    cfg = ckpt["config"]
    bases = int(cfg["bases"])
    blocks = tuple(blocks) if blocks else tuple(cfg["blocks"])
    if max(blocks) > bases:
        raise NeurovmError(f"--blocks {max(blocks)} does not fit the checkpoint's {bases} bases")
    nvm = network(bases, cfg["dtype"])
    probs = evaluation_problems(problems, blocks, bases, seed)
    out: dict = {"checkpoint": str(checkpoint), "iterations_trained": int(ckpt["iteration"]),
                 "problems": problems, "blocks": list(blocks), "bases": bases, "seed": seed,
                 "noisy_episodes": noisy}
    for name, weights in (("compiled", ckpt["initial"]), ("tuned", ckpt["weights"])):
        with torch.no_grad():
            means = joint_means(nvm, probs, weights)
        plain = [m.double().numpy() for m in means]
        noise = [evaluation_noise(seed, p, noisy, len(m), float(cfg["epsilon"]))
                 for p, m in enumerate(plain)]
        res = physics(probs, plain, noise, workers=workers, backend=backend, address=address)
        dist = [float(r["distance"][0]) for r in res]
        pen = [float(r["penalties"][0].sum()) for r in res]
        out[name] = {"mean_symbolic_distance": float(np.mean(dist)),
                     "mean_movement_penalty": float(np.mean(pen)),
                     "symbolic_distance": dist, "movement_penalty": pen,
                     "motions": [len(m) for m in plain]}
        if noisy:
            nd = np.array([r["distance"][1:] for r in res])  # [P, K]
            npen = np.array([r["penalties"][1:].sum(1) for r in res])
            out[name]["noisy"] = {"mean_symbolic_distance": float(nd.mean()),
                                  "mean_movement_penalty": float(npen.mean()),
                                  "mean_reward": float(-(nd + npen).mean()),
                                  "symbolic_distance": nd.mean(1).tolist(),  # per problem
                                  "movement_penalty": npen.mean(1).tolist()}
    return out


# --------------------------------------------------------------------------- CLI


def _trainable_option(text: str | None) -> tuple[str, ...]:
    if not text:
        return ()
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise NeurovmError("--trainable: name at least one connection")
    return names


@click.command("train")
@click.option("--iterations", type=bounded_int(0, limits.MAX_ITERATIONS), default=64,
              show_default=True)
@click.option("--problems", type=bounded_int(1, limits.MAX_PROBLEMS), default=16,
              show_default=True,
              help="Problems per iteration (P).")
@click.option("--episodes", type=bounded_int(2, limits.MAX_EPISODES), default=16,
              show_default=True,
              help="Episodes per problem (N): one noiseless, N - 1 noisy.")
@click.option("--blocks", default="5", show_default=True,
              help="Blocks per problem (a count, or a range like 3-5 sampled uniformly).")
@click.option("--bases", type=bounded_int(limits.MIN_SIM_BASES, limits.MAX_BASES), default=5,
              show_default=True)
@click.option("--seed", type=SEED, default=0, show_default=True, help=SEED_HELP)
@click.option("--out", type=OUT_DIR, required=True)
@click.option("--resume", is_flag=True, help="Continue the run in --out to --iterations.")
@click.option("--trainable", default=None,
              help="Comma-separated connections to train (default: the paper's Omega).")
@click.option("--lr", type=LR, default=0.0005, show_default=True,
              help=f"Adam learning rate, in (0, {limits.MAX_LR:g}].")
@click.option("--epsilon", type=EPSILON, default=0.0174, show_default=True,
              help="Standard deviation of the joint-command noise (rad).")
@click.option("--workers", type=WORKERS, default=None,
              help="Physics worker processes (default: one per CPU).")
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local",
              show_default=True, callback=backend_callback)
@click.option("--address", default=None, help="Ray cluster address (default: a local Ray).")
@click.option("--repeats", type=bounded_int(1, limits.MAX_REPEATS), default=1,
              show_default=True,
              help="Independent runs (seeds S, S+1, ...) in DIR/repeat-<r>/.")
@click.option("--dtype", type=click.Choice(["float32", "float64"]), default="float32",
              show_default=True)
def train_command(iterations, problems, episodes, blocks, bases, seed, out, resume, trainable,
                  lr, epsilon, workers, backend, address, repeats, dtype):
    """Fine-tune the compiled NVM by vanilla policy gradient (paper §3.5)."""
    from neurovm.cli import block_range, say

    cfg = TrainConfig(iterations=iterations, problems=problems, episodes=episodes,
                      blocks=tuple(block_range(blocks)), bases=bases, seed=seed,
                      trainable=_trainable_option(trainable), lr=lr, epsilon=epsilon,
                      dtype=dtype, workers=workers, backend=backend, address=address)
    t0 = time.perf_counter()
    if repeats == 1:
        rows = train(cfg, out, resume=resume, log=say)
        say(f"{len(rows)} iterations in {out} ({time.perf_counter() - t0:.0f} s)")
    else:
        train_repeats(cfg, out, repeats, resume=resume, log=say)
        say(f"{repeats} runs in {out} ({time.perf_counter() - t0:.0f} s)")


@click.command("evaluate")
@click.argument("checkpoint", type=click.Path(dir_okay=False))
@click.option("--problems", type=bounded_int(1, limits.MAX_PROBLEMS), default=64,
              show_default=True)
@click.option("--blocks", default=None, help="Blocks per problem (default: as trained).")
@click.option("--seed", type=SEED, default=0, show_default=True, help=SEED_HELP)
@click.option("--noisy", type=bounded_int(0, limits.MAX_EPISODES), default=0, show_default=True,
              help="Also this many episodes per problem with the training's exploration noise.")
@click.option("--workers", type=WORKERS, default=None)
@click.option("--backend", type=click.Choice(["local", "ray"]), default="local",
              show_default=True, callback=backend_callback)
@click.option("--address", default=None)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object on stdout.")
def evaluate_command(checkpoint, problems, blocks, seed, noisy, workers, backend, address,
                     as_json):
    """Compiled vs tuned weights of CHECKPOINT on the same seeded held-out problems."""
    from neurovm.cli import block_range, emit, say

    res = evaluate(checkpoint, problems, tuple(block_range(blocks)) if blocks else None, seed,
                   noisy=noisy, workers=workers, backend=backend, address=address)
    if as_json:
        emit(res)
        return
    say(f"{problems} held-out problems, {res['blocks']} blocks on {res['bases']} bases, "
        f"after {res['iterations_trained']} iterations:")
    for name in ("compiled", "tuned"):
        r = res[name]
        say(f"  {name:>8s}: mean symbolic distance {r['mean_symbolic_distance']:.3f}, "
            f"mean movement penalty {r['mean_movement_penalty']:.4f}")
        if noisy:
            q = r["noisy"]
            say(f"  {'':>8s}  with noise ({noisy} episodes each): mean reward "
                f"{q['mean_reward']:.4f}, symbolic distance {q['mean_symbolic_distance']:.3f}, "
                f"movement penalty {q['mean_movement_penalty']:.4f}")


CLI_COMMANDS = [train_command, evaluate_command]
