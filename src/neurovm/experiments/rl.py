"""The pieces of vanilla policy gradient (paper §3.5, eqs. 13-18) as small pure functions.

Shapes, for one problem p with T motions (ticks where a recall into ``jnt`` happens) and
K = N - 1 noisy episodes:

    means      v        [T, 6]     the NVM's joint vectors v_jnt (with autograd graph)
    noise      eps * z  [K, T, 6]  exploration, so theta = v + eps * z      (eq. 13)
    penalties  rho_hat  [K, T]     movement penalty of each motion          (eq. 12)
    distance   d_sym    [K]        symbolic distance at the episode's end

The episodes themselves (penalties and distances from the joint commands plus noise) come
from the world side of the episode path, :func:`neurovm.episode.rollouts`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

# --------------------------------------------------------------------------- rewards (eqs. 14, 16, 17)


def rewards(penalties: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """Eq. 14: r_t = -rho_hat_t, and at the last motion also -d_sym.  [K, T] -> [K, T]."""
    r = -np.asarray(penalties, dtype=np.float64).copy()
    r[:, -1] -= np.asarray(distance, dtype=np.float64)
    return r


def rewards_to_go(r: np.ndarray) -> np.ndarray:
    """Eq. 16: R_t = sum_{k >= t} r_k, per episode (a reversed cumulative sum).  [K, T]."""
    return np.flip(np.cumsum(np.flip(r, axis=1), axis=1), axis=1).copy()


def baseline(R: np.ndarray) -> np.ndarray:
    """Eq. 17: b_t = mean over the noisy episodes of R_t.  [K, T] -> [T].

    The noiseless episode is not one of the K (reference-facts §4): it is not a sample of
    the policy, so it would bias the baseline.
    """
    return R.mean(axis=0)


def advantages(penalties: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """R - b for every noisy episode and motion (eqs. 14, 16, 17).  [K, T]."""
    R = rewards_to_go(rewards(penalties, distance))
    return R - baseline(R)[None, :]


# --------------------------------------------------------------------------- policy (eqs. 13, 18)


def sample_noise(rng: np.random.Generator, episodes: int, motions: int, epsilon: float,
                 joints: int = 6) -> np.ndarray:
    """eps * z with z ~ N(0, I): the exploration of ``episodes`` episodes.  [K, T, joints]."""
    return epsilon * rng.standard_normal((episodes, motions, joints))


def gaussian_log_prob(theta: torch.Tensor, mean: torch.Tensor, epsilon: float) -> torch.Tensor:
    """log phi(theta | mean, eps^2 I), summed over the last axis (the joints)."""
    d = theta.shape[-1]
    sq = ((theta - mean) ** 2).sum(-1)
    return -sq / (2 * epsilon**2) - d * math.log(epsilon * math.sqrt(2 * math.pi))


def surrogate_loss(means: torch.Tensor, noise: np.ndarray, adv: np.ndarray, epsilon: float,
                   scale: float) -> torch.Tensor:
    """-scale * sum_{n,t} (R - b) log phi(theta | v, eps^2 I), one problem's part of eq. 18.

    Its gradient with respect to anything ``means`` depends on is minus ``scale`` times the
    policy-gradient estimate: minimising it with Adam ascends the expected reward. The
    gradient of log phi with respect to v is (theta - v) / eps^2 = z / eps.

    Args:
        means: v [T, 6], carrying the graph back to the trainable weights.
        noise: eps * z [K, T, 6], as the episodes used it.
        adv: R - b [K, T].
        scale: 1 / (P * K) for eq. 18's average over problems and episodes.
    """
    # theta is a sample, a constant: the episodes ran with exactly these commands
    theta = means.detach().double().unsqueeze(0) + torch.as_tensor(noise, dtype=torch.float64)
    logp = gaussian_log_prob(theta, means.double().unsqueeze(0), epsilon)  # [K, T]
    return -scale * (torch.as_tensor(adv, dtype=torch.float64) * logp).sum()
