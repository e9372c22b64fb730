"""PPO's update (Schulman et al. 2017; reference-facts §8) on one batch of episodes, beside
the paper's VPG step: the same episodes, the same Gaussian policy over joint commands
(eq. 13, eps fixed), the same advantages R - b (eqs. 14, 16, 17), but ``ppo_epochs`` Adam
steps on the clipped surrogate instead of one step on eq. 18.

Choices, written down where the code makes them:

- pi_old is the Gaussian around the means v_old the NVM produced at collection time; the
  log-probs of the sampled commands theta = v_old + eps z under it are constants.
- pi_new for an epoch comes from re-running the NVM forward (with autograd) with the
  current weights. Epoch 0 needs no re-run: the weights are still the collection's, r = 1,
  and its gradient equals VPG's (the diagnostics are measured there).
- Each motion is one decision (as eq. 18 treats it): one ratio per motion, no products of
  ratios over earlier motions (the world never feeds back into the machine).
- If a re-run gives a problem a different motion sequence (another tick of some motion:
  the gates decoded differently), its sampled commands no longer belong to its motions;
  that problem sits out the epoch (counted in ``ppo_dropped``).
- No minibatches: one batch is P problems, and the NVM runs them as one batch anyway; so
  nothing random is drawn here and a resumed run stays exact.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch

from neurovm.episode import Commands
from neurovm.experiments import rl
from neurovm.experiments.tuning import gradient_step


def ppo_update(optimizer: torch.optim.Optimizer, params: dict[str, torch.Tensor],
               commands: Sequence[Commands], noise: Sequence[np.ndarray],
               adv: Sequence[np.ndarray], *, epsilon: float, clip: float, epochs: int,
               scale: float, rerun: Callable[[], Sequence[Commands]],
               after_step: Callable[[], None] | None = None) -> dict:
    """``epochs`` Adam steps on the clipped surrogate of one batch; returns the metrics row
    part (epoch 0's gradient diagnostics, the last epoch's ratio statistics).

    Args:
        commands: the collection run's commands per problem, ``means`` with graph.
        noise: eps * z [K, T, 6] per problem, as the episodes used it.
        adv: R - b [K, T] per problem (normalised or not).
        scale: 1 / (P K), as VPG's.
        rerun: the NVM forward with the current weights and autograd: new commands.
        after_step: run after every Adam step (``--freeze-keys``).
    """
    # theta and log pi_old: constants of the batch
    old = [c.means.detach().double() for c in commands]
    theta = [m.unsqueeze(0) + torch.as_tensor(z, dtype=torch.float64) for m, z in zip(old, noise)]
    logp_old = [rl.gaussian_log_prob(th, m.unsqueeze(0), epsilon) for th, m in zip(theta, old)]
    means: list[torch.Tensor | None] = [c.means for c in commands]
    row: dict = {}
    dropped = 0
    for epoch in range(epochs):
        if epoch:
            new = rerun()
            means = [n.means if n.ticks == c.ticks else None for n, c in zip(new, commands)]
            dropped += sum(m is None for m in means)
        terms: list[torch.Tensor | None] = []
        ratios, logs = [], []
        for m, th, lp, a in zip(means, theta, logp_old, adv):
            if m is None or len(m) == 0:
                terms.append(None)
                continue
            loss, r = rl.clipped_surrogate_loss(m, th, lp, a, epsilon, clip, scale)
            terms.append(loss)
            ratios.append(r.ravel())
            with torch.no_grad():  # log r itself: r underflows to 0 far from pi_old (X8)
                logs.append((rl.gaussian_log_prob(th, m.double().unsqueeze(0), epsilon)
                             - lp).ravel())
        diag = gradient_step(optimizer, params, terms, diagnose=epoch == 0,
                             after_step=after_step)
        if epoch == 0:
            row.update(diag)
        if ratios:
            stats = rl.ppo_statistics(torch.cat(ratios), clip, torch.cat(logs))
            row["ppo_clip_fraction"] = stats["clip_fraction"]
            row["ppo_approx_kl"] = stats["approx_kl"]
    row.setdefault("ppo_clip_fraction", 0.0)
    row.setdefault("ppo_approx_kl", 0.0)
    row["ppo_dropped"] = float(dropped)
    return row
