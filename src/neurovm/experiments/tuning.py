"""What makes tuning work in practice, beside the paper's VPG (issue 13), and the diagnostics
that say why: each piece one small function the training loop calls.

- :func:`param_groups`: Adam learning rates per connection (``--lr-per-connection``);
- :func:`exploration_noise`: independent (the paper) or antithetic noise (``--noise``);
- :func:`gradient_step`: one Adam step on a sum of per-problem loss terms, measuring on the
  way the split-half gradient cosine per connection (the gradient's signal-to-noise).

None of them changes what the paper's VPG computes when left at its default: the default
param groups are the one list of the first build, the independent noise is
:func:`~neurovm.experiments.rl.sample_noise`, and :func:`gradient_step` sums and
back-propagates the loss exactly as before (the half-gradient is a separate autograd pass).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fnmatch import fnmatchcase

import numpy as np
import torch

from neurovm.errors import NeurovmError
from neurovm.experiments import rl
from neurovm.experiments.train_config import TrainConfig, frozen_key_patterns, learning_rates


def param_groups(cfg: TrainConfig, params: dict[str, torch.Tensor]) -> list:
    """Adam's parameters: one list at ``cfg.lr`` (the paper), or one group per connection
    when ``--lr-per-connection`` names some (the rest at ``cfg.lr``) or ``--lr-scale fan-in``
    divides each rate by the connection's fan-in.

    Why fan-in: Adam moves every weight by about its rate per step whatever the gradient's
    size, and a recall W x sums N_src such moves. When the signs line up with a key x (one
    pose dominating the gradient), the recalled vector moves by rate x N_src: 5e-4 x 64 =
    0.032 rad for an ``ik`` pose, twice the exploration eps; and when they do not, every other
    key still drifts by about rate x sqrt(N_src). Dividing by N_src makes one step move a
    recall by at most the rate.
    """
    rates = learning_rates(cfg)
    if not rates and cfg.lr_scale == "none":
        return list(params.values())
    groups = []
    for c, w in params.items():
        lr = rates.get(c, cfg.lr)
        if cfg.lr_scale == "fan-in":
            lr /= w.shape[-1]
            if w.dtype == torch.float32 and lr <= 2.0**-150:  # (train31 X4: as fuzz30 A4)
                raise NeurovmError(f"--lr-scale fan-in: {c}'s rate {lr:.3g} (the rate over "
                                   f"its fan-in {w.shape[-1]}) rounds to 0 in float32: no "
                                   "Adam step would move it (a larger rate, or --dtype float64)")
        groups.append({"params": [w], "lr": lr})
    return groups


def exploration_noise(cfg: TrainConfig, rng: np.random.Generator, episodes: int,
                      motions: int) -> np.ndarray:
    """eps * z [K, T, 6] for one problem's noisy episodes, as ``--noise`` says."""
    if cfg.noise == "antithetic":
        return rl.antithetic_noise(rng, episodes, motions, cfg.epsilon)
    return rl.sample_noise(rng, episodes, motions, cfg.epsilon)


def gradient_step(optimizer: torch.optim.Optimizer, params: dict[str, torch.Tensor],
                  terms: list[torch.Tensor | None], diagnose: bool = True,
                  after_step: Callable[[], None] | None = None) -> dict:
    """Minimise sum(terms) by one optimizer step; return the gradient diagnostics.

    ``terms[p]`` is problem p's part of the loss (None: no motions). The gradient of the
    even-numbered problems, g_A, comes from its own autograd pass (the graph kept), the full
    g from ``loss.backward()``; g_B = g - g_A is the odd-numbered problems'. Per connection c
    the row gets ``grad_cosine_c`` = cos(g_A, g_B) (NaN with fewer than two problems) and
    ``grad_norm_c`` = |g| (Frobenius). ``after_step`` runs after the optimizer's step
    (``--freeze-keys``: the frozen keys put back).
    """
    if not isinstance(terms, (list, tuple)) or any(
            t is not None and not (isinstance(t, torch.Tensor) and t.dim() == 0) for t in terms):
        # (grad32 X9: a float was "'float' object has no attribute 'requires_grad'", a
        # vector "grad can be implicitly created only for scalar outputs")
        raise TypeError("terms must be a list of 0-dim loss tensors (None for a problem "
                        "without motions), one per problem")
    loss = torch.zeros((), dtype=torch.float64)
    for t in terms:
        if t is not None:
            loss = loss + t
    names = list(params)
    row = {f"grad_cosine_{c}": math.nan for c in names}
    row.update({f"grad_norm_{c}": 0.0 for c in names})
    half = [t for p, t in enumerate(terms) if p % 2 == 0 and t is not None and t.requires_grad]
    other = [t for p, t in enumerate(terms) if p % 2 == 1 and t is not None and t.requires_grad]
    g_a = None
    if diagnose and half and other:
        g_a = torch.autograd.grad(sum(half), [params[c] for c in names], retain_graph=True,
                                  allow_unused=True)
    optimizer.zero_grad()
    if not loss.requires_grad:
        return row
    loss.backward()  # through every tick of the batched run
    for k, c in enumerate(names):
        g = params[c].grad
        g = torch.zeros_like(params[c]) if g is None else g.detach()
        row[f"grad_norm_{c}"] = float(g.double().norm())
        if g_a is not None:
            a = torch.zeros_like(g) if g_a[k] is None else g_a[k].detach()
            row[f"grad_cosine_{c}"] = rl.split_half_cosine(a, g - a)
    optimizer.step()
    if after_step is not None:
        after_step()
    return row


def update_sizes(before: dict[str, torch.Tensor], params: dict[str, torch.Tensor]) -> dict:
    """The size of this iteration's update per connection: max |W(i+1) - W(i)| and its RMS."""
    row = {}
    with torch.no_grad():
        for c, w in params.items():
            d = (w.detach() - before[c]).double()
            row[f"update_max_{c}"] = float(d.abs().max()) if d.numel() else 0.0
            row[f"update_rms_{c}"] = float(d.pow(2).mean().sqrt()) if d.numel() else 0.0
    return row


def frozen_key_projections(cfg: TrainConfig, nvm) -> dict[str, torch.Tensor]:
    """``--freeze-keys`` as the matrices Q = I - X^T (X X^T)^-1 X, X the frozen keys' codes
    [F, N] of each named connection's source layer (float64)."""
    out, whole = {}, set()
    for name, patterns in frozen_key_patterns(cfg).items():
        codec = nvm.compiled.codecs.get(nvm.compiled.program.connection(name).src)
        if codec is None:
            raise NeurovmError(f"--freeze-keys: {name!r} reads a real-valued layer; it has no keys")
        rows = [i for i, s in enumerate(codec.symbols) if any(fnmatchcase(s, p) for p in patterns)]
        if not rows:
            raise NeurovmError(f"--freeze-keys: no key of {name!r} matches "
                               f"{'+'.join(patterns)} (its keys: {', '.join(codec.symbols[:8])}"
                               f"{', ...' if len(codec.symbols) > 8 else ''})")
        proj = key_projection(codec.patterns, rows)
        out[name] = torch.eye(proj.shape[0], dtype=torch.float64) - proj
        if len(rows) == len(codec.symbols):
            whole.add(name)
    trained = set(getattr(cfg, "trainable", ()))
    if trained and trained <= whole:  # (fuzz26 A17: `--trainable ik --freeze-keys 'ik=*'`)
        raise NeurovmError(f"--freeze-keys freezes every key of {', '.join(sorted(trained))}: "
                           "no recall of a trained connection could change; free some keys, "
                           "or train another connection too")
    return out


def frozen_keys_moved(keep: dict[str, torch.Tensor], weights: dict, initial: dict
                      ) -> tuple[str, float] | None:
    """The first connection whose weights moved its frozen keys' recalls (``keep`` from
    :func:`frozen_key_projections`): (name, largest |(W - W(0)) P|), or None. A run puts them
    back after every step, so only the dtype's rounding is left (fuzz19 A2: a checkpoint
    trained free with freeze_keys written into its config was resumed as if frozen)."""
    for name, q in keep.items():
        if name not in weights:
            continue
        w, w0 = weights[name].double(), initial[name].double()
        moved = float(((w - w0) @ (torch.eye(q.shape[0], dtype=torch.float64) - q)).abs().max())
        scale = float(torch.finfo(weights[name].dtype).eps) * 64 * max(1.0, float(w.abs().max()))
        if moved > scale:
            return name, moved
    return None


def key_projection(patterns, rows: list[int]) -> torch.Tensor:
    """P = X^T (X X^T)^-1 X [N, N] (float64), X the codes ``patterns[rows]`` [F, N]: W P
    keeps what W does to those keys and nothing of what it does to any other code."""
    x = torch.from_numpy(np.asarray(patterns, dtype=np.float64)[rows])
    return x.T @ torch.linalg.solve(x @ x.T, x)
