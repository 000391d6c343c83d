"""DAIM's integration weight (paper Eqs. 11-14), as pure functions of numbers or numpy arrays.

Direction of k (read this before touching the mixer): ``k`` counts the denoising steps *performed so
far*, from ``k = 1`` (the first step, applied to pure noise: the noisiest sample) to ``k = K`` (the
last step, which yields the executed action). Eq. 12 makes ``alpha(k)`` grow with ``k``: teleoperation
has the least influence at the first, noisiest step and the most (``alpha_max``) at the final one.
Diffusion schedulers count their own timestep ``t`` the other way (``t`` = T-1 ... 0); the hook
(``denoise_hook.py``) converts by counting calls to ``scheduler.step``, never by reading ``t``.

Equations (the paper's numbering):
  Eq. 11  x~_k = x^_k + alpha(k) (x_ref - x^_k)
  Eq. 12  alpha(k) = alpha_max (1 - cos(pi k / (2K)))
  Eq. 13  alpha_max = sigmoid(u0 - u)
  Eq. 14  u = beta_v ||v|| / v0 + beta_w ||w|| / w0
"""
from __future__ import annotations

import math

import numpy as np

from ..core.daim_config import MIXERS, DAIMConfig  # noqa: F401  (re-exported: daim.MIXERS, daim.DAIMConfig)


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-np.asarray(x, dtype=np.float64)))


def dynamic_factor(lin_speed, ang_speed, cfg: DAIMConfig):
    """Eq. 14: u = beta_v |v| / v0 + beta_w |w| / w0 (speeds are norms: m/s and rad/s)."""
    return cfg.beta_v * np.asarray(lin_speed, dtype=np.float64) / cfg.v0 \
        + cfg.beta_w * np.asarray(ang_speed, dtype=np.float64) / cfg.w0


def alpha_max(lin_speed, ang_speed, cfg: DAIMConfig):
    """Eq. 13: alpha_max = sigmoid(u0 - u). An object at rest gives sigmoid(u0) = sigmoid(1) ~ 0.731."""
    return sigmoid(cfg.u0 - dynamic_factor(lin_speed, ang_speed, cfg))


def alpha_from_velocity(lin_vel, ang_vel, cfg: DAIMConfig):
    """alpha_max from velocity vectors (..., 3) each: the norms feed Eq. 14."""
    return alpha_max(np.linalg.norm(lin_vel, axis=-1), np.linalg.norm(ang_vel, axis=-1), cfg)


def cosine_ramp(k: int, n_steps: int) -> float:
    """The step part of Eq. 12: 1 - cos(pi k / (2K)); 0 at k = 0, 1 at k = K, increasing in k."""
    if n_steps < 1 or not 0 <= k <= n_steps:
        raise ValueError(f"need 0 <= k <= K with K >= 1; got k={k}, K={n_steps}")
    return 1.0 - math.cos(math.pi * k / (2.0 * n_steps))


def alpha_k(k: int, n_steps: int, a_max):
    """Eq. 12: alpha(k) = alpha_max (1 - cos(pi k / (2K))), k = 1 (first, noisiest step) .. K (last)."""
    return np.asarray(a_max, dtype=np.float64) * cosine_ramp(k, n_steps)


def switch_alpha(k: int, n_steps: int, u, cfg: DAIMConfig):
    """Hard-threshold baseline: 1 where the object is slow (u < switch_u) and k/K > switch_step_fraction."""
    late = (k / n_steps) > cfg.switch_step_fraction
    return np.where(np.asarray(u) < cfg.switch_u, 1.0, 0.0) * float(late)


def step_weight(k: int, n_steps: int, lin_speed, ang_speed, cfg: DAIMConfig):
    """The weight the selected mixer gives the reference after denoising step k (1..K).

    ``forward_diffuse`` blends nothing inside the loop (its reference enters as the start sample).
    """
    if cfg.mixer == "none" or cfg.mixer == "forward_diffuse":
        return np.zeros_like(np.asarray(lin_speed, dtype=np.float64))
    if cfg.mixer == "teleop":
        return np.ones_like(np.asarray(lin_speed, dtype=np.float64))
    if cfg.mixer == "switch":
        return switch_alpha(k, n_steps, dynamic_factor(lin_speed, ang_speed, cfg), cfg)
    return alpha_k(k, n_steps, alpha_max(lin_speed, ang_speed, cfg))


def mix(x_hat, x_ref, alpha):
    """Eq. 11: x~ = x^ + alpha (x_ref - x^), written as the equal convex form (1 - alpha) x^ + alpha x_ref
    so that alpha = 0 returns x^ and alpha = 1 returns x_ref bit-for-bit (x_ref must be finite)."""
    return (1.0 - alpha) * x_hat + alpha * x_ref
