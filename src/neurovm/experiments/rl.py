"""The pieces of vanilla policy gradient (paper §3.5, eqs. 13-18) as small pure functions.

Shapes, for one problem p with T motions (ticks where a recall into ``jnt`` happens) and
K = N - 1 noisy episodes:

    means      v        [T, 6]     the NVM's joint vectors v_jnt (with autograd graph)
    noise      eps * z  [K, T, 6]  exploration, so theta = v + eps * z      (eq. 13)
    penalties  rho_hat  [K, T]     movement penalty of each motion          (eq. 12)
    distance   d_sym    [K]        symbolic distance at the episode's end

The episodes themselves (penalties and distances from the joint commands plus noise) come
from the world side of the episode path, :func:`neurovm.episode.rollouts`.

Beside the paper's VPG (eq. 18, :func:`surrogate_loss`), the pieces of PPO (Schulman et al.
2017; reference-facts §8) and of the practical options of :mod:`.tuning`:

    log_prob_old  log phi(theta | v_old, eps^2 I)   [K, T]  at collection time, a constant
    ratio         r = pi_new / pi_old                [K, T]  one per motion (see below)
    grads         g_A, g_B  per connection            [*]    from two halves of the problems

PPO treats each motion as one decision, as eq. 18 does: the policy at motion t is the
Gaussian around that motion's v_jnt, and the per-motion ratio multiplies the per-motion
advantage R - b. No product of ratios over earlier motions is formed (the NVM's means do
not depend on earlier sampled actions: the world never feeds back into the machine).
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import torch

# --------------------------------------------------------------------------- rewards (eqs. 14, 16, 17)


def rewards(penalties: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """Eq. 14: r_t = -rho_hat_t, and at the last motion also -d_sym.  [K, T] -> [K, T]."""
    _check_episodes(penalties, distance)
    r = -_array(penalties, "penalties").copy()
    r[:, -1] -= _array(distance, "distance")
    return r


def _array(value, name: str) -> np.ndarray:
    """``value`` as float64 numbers (api35 X6: a torch tensor that requires grad failed in
    torch's numpy(); text, bools and complex values were numpy's errors or taken)."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu()
    try:
        raw = None if isinstance(value, (str, bytes)) else np.asarray(value)
    except (TypeError, ValueError):
        raw = None
    if raw is None or raw.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be an array of real numbers, got {str(value)[:40]!r}")
    return raw.astype(np.float64)


def _check_episodes(penalties, distance) -> None:
    """(grad32 X8: 1-D penalties failed as "too many indices", a distance per motion as
    numpy's broadcast error; a distance of another length was broadcast.)"""
    shape = np.shape(penalties)
    if len(shape) != 2 or shape[1] < 1:
        raise ValueError(f"penalties must be [K, T] (episodes, motions), T >= 1, got {shape}")
    if np.shape(distance) != (shape[0],):
        raise ValueError(f"distance must be [K] = ({shape[0]},), one per episode, got "
                         f"{np.shape(distance)}")


def _check_discount(discount) -> None:
    if isinstance(discount, bool) or not (isinstance(discount, numbers.Real)
                                          and 0.0 <= discount <= 1.0):
        raise ValueError(f"discount must be a number in [0, 1], got {discount!r:.40}")


def rewards_to_go(r: np.ndarray, discount: float = 1.0) -> np.ndarray:
    """Eq. 16: R_t = sum_{k >= t} discount^(k - t) r_k, per episode.  [K, T].

    ``discount`` 1 (the paper) is a reversed cumulative sum.
    """
    _check_discount(discount)
    r = _array(r, "rewards")
    if r.ndim != 2:
        raise ValueError(f"rewards must be [K, T] (episodes, motions), got {r.shape}")
    if discount == 1.0:
        return np.flip(np.cumsum(np.flip(r, axis=1), axis=1), axis=1).copy()
    R = np.zeros_like(r)
    running = np.zeros(r.shape[0])
    for t in range(r.shape[1] - 1, -1, -1):
        running = r[:, t] + discount * running
        R[:, t] = running
    return R


def baseline(R: np.ndarray) -> np.ndarray:
    """Eq. 17: b_t = mean over the noisy episodes of R_t.  [K, T] -> [T].

    The noiseless episode is not one of the K (reference-facts §4): it is not a sample of
    the policy, so it would bias the baseline.
    """
    R = _array(R, "R")  # (api35 X6: a list was "no attribute 'mean'", [T] its mean taken)
    if R.ndim != 2 or R.shape[0] < 1:
        raise ValueError(f"R must be [K, T] (K >= 1 noisy episodes, motions), got {R.shape}")
    return R.mean(axis=0)


def advantages(penalties: np.ndarray, distance: np.ndarray,
               penalty_discount: float = 1.0) -> np.ndarray:
    """R - b for every noisy episode and motion (eqs. 14, 16, 17).  [K, T].

    ``penalty_discount`` gamma < 1 (``--penalty-discount``; the paper: 1) credits motion t
    with the movement penalties of the motions after it discounted by gamma^(k - t), and with
    the whole symbolic distance at the end as before:
    R_t = -sum_{k >= t} gamma^(k - t) rho_hat_k - d_sym. A motion's noise moves mostly its own
    penalty and the next one's (cubes knocked, a cube settling after release), while the
    later motions' penalties add only their own noise to R_t: a shorter credit horizon cuts
    that variance (and ignores effects further ahead than about 1 / (1 - gamma) motions).
    """
    _check_discount(penalty_discount)
    if penalty_discount == 1.0:
        R = rewards_to_go(rewards(penalties, distance))
    else:
        _check_episodes(penalties, distance)
        pen = -np.asarray(penalties, dtype=np.float64)
        R = rewards_to_go(pen, penalty_discount) - np.asarray(distance, dtype=np.float64)[:, None]
    return R - baseline(R)[None, :]


# --------------------------------------------------------------------------- policy (eqs. 13, 18)


def sample_noise(rng: np.random.Generator, episodes: int, motions: int, epsilon: float,
                 joints: int = 6) -> np.ndarray:
    """eps * z with z ~ N(0, I): the exploration of ``episodes`` episodes.  [K, T, joints]."""
    _check_draw(rng, episodes, motions, epsilon, joints)
    return epsilon * rng.standard_normal((episodes, motions, joints))


def _check_draw(rng, episodes, motions, epsilon, joints) -> None:
    """(api35 X6: rng=5 was "no attribute 'standard_normal'", episodes -1 or 2.5 numpy's
    errors, or for antithetic_noise an empty draw; joints 0 a draw of nothing.)"""
    from neurovm.limits import checked_count

    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
                        f"got {type(rng).__name__}")
    checked_count(episodes, "episodes")
    checked_count(motions, "motions")
    checked_count(joints, "joints", 1)
    _check_epsilon(epsilon)


def gaussian_log_prob(theta: torch.Tensor, mean: torch.Tensor, epsilon: float) -> torch.Tensor:
    """log phi(theta | mean, eps^2 I), summed over the last axis (the joints)."""
    _check_epsilon(epsilon)  # (api35 X6: 0 was "math domain error")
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
    check_policy_shapes(means, np.shape(noise), np.shape(adv), epsilon, "noise")
    noise, adv = _array(noise, "noise"), _array(adv, "adv")
    _check_scale(scale)
    # theta is a sample, a constant: the episodes ran with exactly these commands
    theta = means.detach().double().unsqueeze(0) + torch.as_tensor(noise, dtype=torch.float64)
    logp = gaussian_log_prob(theta, means.double().unsqueeze(0), epsilon)  # [K, T]
    return -scale * (torch.as_tensor(adv, dtype=torch.float64) * logp).sum()


def check_policy_shapes(means: torch.Tensor, samples: tuple, adv: tuple, epsilon: float,
                        what: str) -> None:
    """means [T, J], ``what`` (the noise or the sampled commands) [K, T, J], advantages
    [K, T] and epsilon > 0 (grad32 X7: a [K, 1, J] noise, a [T] advantage or one motion's
    noise for all broadcast into another estimator without a word; epsilon 0 was "math
    domain error")."""
    if not isinstance(means, torch.Tensor) or means.dim() != 2:
        raise ValueError(f"means must be a [T, joints] tensor, got "
                         f"{tuple(means.shape) if isinstance(means, torch.Tensor) else means!r:.40}")
    K = samples[0] if len(samples) == 3 else None
    if K is None or tuple(samples[1:]) != tuple(means.shape):
        raise ValueError(f"{what} must be [K, T, joints] with [T, joints] = "
                         f"{tuple(means.shape)} (one per episode, motion and joint), got "
                         f"{tuple(samples)}")
    if tuple(adv) != (K, means.shape[0]):
        raise ValueError(f"adv must be [K, T] = {(K, means.shape[0])}, one per episode and "
                         f"motion, got {tuple(adv)}")
    _check_epsilon(epsilon)


def _check_scale(scale) -> None:
    """(api35 X6: a NaN or text scale gave a NaN loss or failed in torch.)"""
    if isinstance(scale, bool) or not (isinstance(scale, numbers.Real) and math.isfinite(scale)
                                       and scale > 0):
        raise ValueError(f"scale must be a finite number above 0 (1 / (P K)), got {scale!r:.40}")


def _check_epsilon(epsilon) -> None:
    if isinstance(epsilon, bool) or not (isinstance(epsilon, numbers.Real) and epsilon > 0
                                         and math.isfinite(epsilon)):
        raise ValueError(f"epsilon must be a finite number above 0, got {epsilon!r:.40}")


# --------------------------------------------------------------------------- PPO (reference-facts §8)


def clipped_surrogate_loss(means: torch.Tensor, theta: torch.Tensor, log_prob_old: torch.Tensor,
                           adv: np.ndarray, epsilon: float, clip: float,
                           scale: float) -> tuple[torch.Tensor, torch.Tensor]:
    """-scale * sum_{n,t} min(r A, clip(r, 1 - c, 1 + c) A), r = pi_new(theta) / pi_old(theta).

    At r = 1 (the first epoch, means == the collection's) its gradient equals
    :func:`surrogate_loss`'s: d(r A)/dv = r A (theta - v) / eps^2 and r = 1.

    Args:
        means: v_new [T, 6] from the NVM re-run with the current weights (with graph).
        theta: the sampled commands [K, T, 6] (float64 constants).
        log_prob_old: log phi(theta | v_old, eps^2 I) [K, T] at collection time.
        adv: the advantages [K, T].
        clip: epsilon_c of the clipped objective (0.2 commonly).
        scale: 1 / (P K), as for VPG.

    Returns:
        (loss, ratio [K, T] detached)
    """
    check_policy_shapes(means, tuple(theta.shape), np.shape(adv), epsilon, "theta")
    if tuple(log_prob_old.shape) != tuple(theta.shape[:2]):
        raise ValueError(f"log_prob_old must be [K, T] = {tuple(theta.shape[:2])}, one per "
                         f"episode and motion, got {tuple(log_prob_old.shape)}")
    _check_scale(scale)
    if isinstance(clip, bool) or not (isinstance(clip, numbers.Real) and 0 < clip < 1):
        raise ValueError(f"clip must be a number above 0 and below 1, got {clip!r:.40}")
    adv = _array(adv, "adv")
    logp = gaussian_log_prob(theta, means.double().unsqueeze(0), epsilon)  # [K, T]
    ratio = torch.exp(logp - log_prob_old)
    a = torch.as_tensor(adv, dtype=torch.float64)
    objective = torch.minimum(ratio * a, torch.clamp(ratio, 1 - clip, 1 + clip) * a)
    return -scale * objective.sum(), ratio.detach()


def ppo_statistics(ratio: torch.Tensor, clip: float,
                   log_ratio: torch.Tensor | None = None) -> dict:
    """Fraction of motions whose ratio is outside [1 - c, 1 + c], and the approximate KL
    E[(r - 1) - log r] (>= 0, Schulman's low-variance estimator) of pi_old || pi_new.

    ``log_ratio`` (log pi_new - log pi_old, as the ratio's own log): the KL from it, finite
    where the ratio underflows to 0 (train31 X8: log 0 wrote an infinite ``ppo_approx_kl``,
    and the run's metrics.csv was refused on --resume). It never overflows: log pi_new is
    at most the density's peak, so log r <= |z|^2 / 2."""
    r = ratio.double()
    lr = torch.log(r) if log_ratio is None else log_ratio.double()
    return {"clip_fraction": float(((r - 1).abs() > clip).double().mean()),
            "approx_kl": float((torch.expm1(lr) - lr).mean())}


# --------------------------------------------------------------------------- practical options


def normalise_advantages(adv: list[np.ndarray]) -> list[np.ndarray]:
    """(A - mean) / std over every noisy episode and motion of the batch (all problems)."""
    flat = np.concatenate([a.ravel() for a in adv])
    if flat.size < 2:
        return adv
    mu, sd = flat.mean(), flat.std()
    return [(a - mu) / (sd + 1e-8) for a in adv]


def antithetic_noise(rng: np.random.Generator, episodes: int, motions: int, epsilon: float,
                     joints: int = 6) -> np.ndarray:
    """eps * z for ``episodes`` episodes in pairs (z, -z): episode 2k + 1 mirrors 2k (for an
    odd count the last episode's mirror is left out).

    Each is still a sample of N(0, eps^2 I), but the pair's first-order effects on the
    reward cancel in the baseline-subtracted estimate, lowering its variance.  [K, T, joints].
    """
    _check_draw(rng, episodes, motions, epsilon, joints)
    half = epsilon * rng.standard_normal(((episodes + 1) // 2, motions, joints))
    pairs = np.stack([half, -half], axis=1).reshape(-1, motions, joints)
    return pairs[:episodes]


# --------------------------------------------------------------------------- diagnostics


def split_half_cosine(a: torch.Tensor, b: torch.Tensor) -> float:
    """cos(g_A, g_B) of two gradient estimates from disjoint halves of the problems.

    Both estimate the same expected gradient g plus independent noise, so E[cos] is about
    |g|^2 / (|g|^2 + noise variance): near 1 the step follows a signal, near 0 it is noise.
    NaN when either is zero (nothing to compare).
    """
    a, b = (torch.as_tensor(x).double().ravel() for x in (a, b))  # (api35 X6: numpy's too)
    if a.numel() != b.numel():  # (grad32 X9: torch's "inconsistent tensor size")
        raise ValueError(f"the two gradients must have one size, got {a.numel()} and "
                         f"{b.numel()} entries")
    na, nb = float(a.norm()), float(b.norm())
    if na == 0.0 or nb == 0.0:
        return math.nan
    return float(a @ b) / (na * nb)
