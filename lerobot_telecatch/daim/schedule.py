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
from dataclasses import dataclass

import numpy as np

MIXERS = ("none", "teleop", "daim", "switch", "forward_diffuse")


@dataclass
class DAIMConfig:
    """Every knob of the shared-autonomy mixer. Defaults: the paper's DAIM hyper-parameters.

    mixer: which integration runs inside the denoising loop (one flag for the baselines):
      ``none`` policy only; ``teleop`` the reference only (alpha = 1 at every step);
      ``daim`` Eqs. 11-14; ``switch`` a DexterityGen-style hard threshold (alpha jumps 0 -> 1 once the
      object is slow, u < ``switch_u``, and the step fraction k/K exceeds ``switch_step_fraction``);
      ``forward_diffuse`` Yoneda et al. 2023: diffuse the reference forward to ``forward_ratio`` of
      the noise schedule, then let the policy denoise it (no blending afterwards).
    """

    mixer: str = "daim"
    beta_v: float = 10.0     # weight of the translational term (Eq. 14)
    beta_w: float = 0.1      # weight of the rotational term (Eq. 14)
    u0: float = 1.0          # adjustment coefficient (Eq. 13)
    v0: float = 1.0          # linear-speed normaliser, m/s (Eq. 14)
    w0: float = 10.0         # angular-speed normaliser, rad/s (Eq. 14)
    switch_u: float = 1.0            # switch: teleop takes over when u < switch_u (DAIM's alpha_max = 0.5 point)
    switch_step_fraction: float = 0.5  # switch: ... at steps with k / K > this fraction
    forward_ratio: float = 0.45      # forward_diffuse: fraction of the training noise schedule

    def __post_init__(self) -> None:
        if self.mixer not in MIXERS:
            raise ValueError(f"mixer={self.mixer!r}; expected one of {MIXERS}")
        for name in ("v0", "w0"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)} must be > 0 (a normalisation constant)")
        if not 0.0 < self.forward_ratio <= 1.0:
            raise ValueError(f"forward_ratio={self.forward_ratio}; expected a fraction in (0, 1]")
        if not 0.0 <= self.switch_step_fraction <= 1.0:
            raise ValueError(f"switch_step_fraction={self.switch_step_fraction}; expected a fraction in [0, 1]")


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
