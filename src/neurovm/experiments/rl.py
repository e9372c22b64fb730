"""The pieces of vanilla policy gradient (paper §3.5, eqs. 13-18) as small pure functions.

Shapes, for one problem p with T motions (ticks where a recall into ``jnt`` happens) and
K = N - 1 noisy episodes:

    means      v        [T, 6]     the NVM's joint vectors v_jnt (with autograd graph)
    noise      eps * z  [K, T, 6]  exploration, so theta = v + eps * z      (eq. 13)
    penalties  rho_hat  [K, T]     movement penalty of each motion          (eq. 12)
    distance   d_sym    [K]        symbolic distance at the episode's end

The physics side (:func:`episode_job`) runs in worker processes: it only needs the problem,
the mean joint vectors as plain numbers and the noise, and returns plain numbers.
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


# --------------------------------------------------------------------------- physics (worker side)

_WORLDS: dict = {}  # per process: num_bases -> World (created on first use, in the worker)


def _world(num_bases: int):
    from neurovm.sim.world import World

    w = _WORLDS.get(num_bases)
    if w is None:
        w = _WORLDS[num_bases] = World(num_bases)
    return w


def episode_job(problem, means: np.ndarray, noise: np.ndarray) -> dict:
    """One problem's episodes in PyBullet: first noiseless, then one per noise matrix.

    Args:
        problem: a :class:`neurovm.blocks.problem.Problem`.
        means: joint vectors v [T, 6] (float64).
        noise: eps * z [K, T, 6]; K may be 0 (evaluation).

    Returns:
        ``penalties`` [1 + K, T] (eq. 12 per motion), ``distance`` [1 + K] (symbolic
        distance of the final eq. 10 pairs) and ``steps`` [1 + K] physics steps; row 0 noiseless.
    """
    from neurovm.blocks.problem import symbolic_distance_of_pairs
    from neurovm.episode import Motion, run_physics

    world = _world(problem.bases)
    motions = [Motion(t, "", tuple(float(x) for x in v)) for t, v in enumerate(means)]
    rows = [None, *noise]
    penalties, distance, steps = [], [], []
    for z in rows:
        _, pen, n, pairs = run_physics(problem, motions, world=world, noise=z)
        penalties.append(pen)
        distance.append(symbolic_distance_of_pairs(problem.goal, pairs))  # eq. 10 pairs
        steps.append(n)
    return {"penalties": np.asarray(penalties, dtype=np.float64).reshape(len(rows), len(means)),
            "distance": np.asarray(distance, dtype=np.float64),
            "steps": np.asarray(steps, dtype=np.int64)}
