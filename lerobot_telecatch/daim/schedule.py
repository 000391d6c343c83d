"""DAIM's integration weight (paper Eqs. 11-14) and the baselines' weights: the functions the denoising hook
(``denoise_hook.py``) runs, and the ones the tests check against hand-computed values.

Everything but ``mix`` and ``handover_weights`` works on plain Python floats: the hook evaluates them once
per action chunk, inside the sampling loop, where each torch/numpy operator costs 10-60 us (see
``DAIMHandle.build_context``); these cost well under a microsecond each. ``handover_weights`` builds its
(B, K, A) weights as one outer product: two small tensor operators instead of K x A Python floats.

Direction of k (read this before touching the mixer): ``k`` counts the denoising steps *performed so
far*, from ``k = 1`` (the first step, applied to pure noise: the noisiest sample) to ``k = K`` (the
last step, which yields the executed action). Eq. 12 makes ``alpha(k)`` grow with ``k``: teleoperation
has the least influence at the first, noisiest step and the most (``alpha_max``) at the final one.
Diffusion schedulers count their own timestep ``t`` the other way (``t`` = T-1 ... 0); the hook
converts by counting calls to ``scheduler.step``, never by reading ``t``.

Equations (the paper's numbering):
  Eq. 11  x~_k = x^_k + alpha(k) (x_ref - x^_k)
  Eq. 12  alpha(k) = alpha_max (1 - cos(pi k / (2K)))
  Eq. 13  alpha_max = sigmoid(u0 - u)
  Eq. 14  u = beta_v ||v|| / v0 + beta_w ||w|| / w0

Unknown dynamics (NaN velocities, e.g. the finite-difference estimate before its second observation) give
u = NaN, alpha_max = 0 and no switch: the policy alone.

``handover`` (ours, ``DAIMConfig``): per action dimension. In flight, Eqs. 12-14 as DAIM for every
dimension; once the object is secure (``is_secure``: near the palm, slow relative to it) the arm's
alpha_max is ``hold_arm_alpha`` and the fingers' is Eq. 13 on u_rel = beta_v |v_obj - v_palm| / v0 +
beta_w |w| / w0; both ramp over k as Eq. 12.

``guarded`` (ours): the operator's weight w is earned tick by tick while the object is secure
(``authority_step``: to 1 over ``authority_rise_s``, back to 0 over ``authority_fall_s`` when it is not);
every dimension's alpha_max is max(DAIM's, w) (``guarded_alpha``), ramped over k as Eq. 12.

``anchored`` (ours): ``guarded`` whose secure test also holds the object to its anchor (``anchored_tick``).

``steady`` (ours): ``guarded`` on the reference after ``steady_step`` (two first-order low-pass stages at
``steady_cutoff_hz``, one update per control tick): tremor out, deliberate motion in.
"""
from __future__ import annotations

import functools
import math
from typing import Sequence

import torch

from ..core.daim_config import MIXERS, DAIMConfig  # noqa: F401  (re-exported: daim.MIXERS, daim.DAIMConfig)


def sigmoid(x: float) -> float:
    """sigmoid(x) without overflow; 0 for NaN (unknown dynamics: the policy alone)."""
    if math.isnan(x):
        return 0.0
    return 1.0 / (1.0 + math.exp(min(-x, 700.0)))


def dynamic_factor(lin_speed: float, ang_speed: float, cfg: DAIMConfig) -> float:
    """Eq. 14: u = beta_v |v| / v0 + beta_w |w| / w0 (speeds are norms: m/s and rad/s)."""
    return lin_speed * (cfg.beta_v / cfg.v0) + ang_speed * (cfg.beta_w / cfg.w0)


def alpha_max_of_u(u: float, cfg: DAIMConfig) -> float:
    """Eq. 13: alpha_max = sigmoid(u0 - u)."""
    return sigmoid(cfg.u0 - u)


def alpha_max(lin_speed: float, ang_speed: float, cfg: DAIMConfig) -> float:
    """Eqs. 13-14 from the two speeds. An object at rest gives sigmoid(u0) = sigmoid(1) ~ 0.731."""
    return alpha_max_of_u(dynamic_factor(lin_speed, ang_speed, cfg), cfg)


def dynamics_gains(dynamics: Sequence[float], cfg: DAIMConfig) -> tuple[float, float]:
    """(u, alpha_max) of one object-dynamics row: its last six values are the linear (m/s) and the angular
    (rad/s) velocity, as in the wrapper's ``object_dynamics`` (6,)."""
    u = dynamic_factor(math.hypot(*dynamics[-6:-3]), math.hypot(*dynamics[-3:]), cfg)
    return u, alpha_max_of_u(u, cfg)


def alpha_from_velocity(lin_vel: Sequence[float], ang_vel: Sequence[float], cfg: DAIMConfig) -> float:
    """alpha_max from the velocity vectors (3,) each: their norms feed Eq. 14."""
    return dynamics_gains([*lin_vel, *ang_vel], cfg)[1]


def cosine_ramp(k: int, n_steps: int) -> float:
    """The step part of Eq. 12: 1 - cos(pi k / (2K)); 0 at k = 0, 1 at k = K, increasing in k."""
    if n_steps < 1 or not 0 <= k <= n_steps:
        raise ValueError(f"need 0 <= k <= K with K >= 1; got k={k}, K={n_steps}")
    return 1.0 - math.cos(math.pi * k / (2.0 * n_steps))


@functools.lru_cache(maxsize=64)
def cosine_ramps(n_steps: int) -> tuple[float, ...]:
    """``cosine_ramp(k, K)`` for k = 1..K (cached: the hook needs them for every chunk)."""
    return tuple(cosine_ramp(k, n_steps) for k in range(1, n_steps + 1))


def alpha_schedule(n_steps: int, a_max: float) -> list[float]:
    """Eq. 12 for k = 1..K: alpha(k) = alpha_max (1 - cos(pi k / (2K))), smallest at the first (noisiest) step."""
    return [a_max * ramp for ramp in cosine_ramps(n_steps)]


def alpha_k(k: int, n_steps: int, a_max: float) -> float:
    """Eq. 12 at one step k = 1 (first, noisiest) .. K (last)."""
    if not 1 <= k <= n_steps:
        raise ValueError(f"need 1 <= k <= K; got k={k}, K={n_steps}")
    return alpha_schedule(n_steps, a_max)[k - 1]


def switch_schedule(n_steps: int, u: float, cfg: DAIMConfig) -> list[float]:
    """Hard-threshold baseline for k = 1..K: 1 where the object is slow (u < switch_u; NaN is not) and
    k/K > switch_step_fraction, else 0."""
    slow = u < cfg.switch_u
    return [1.0 if slow and k / n_steps > cfg.switch_step_fraction else 0.0 for k in range(1, n_steps + 1)]


def switch_alpha(k: int, n_steps: int, u: float, cfg: DAIMConfig) -> float:
    """``switch_schedule`` at one step k (1..K)."""
    if not 1 <= k <= n_steps:
        raise ValueError(f"need 1 <= k <= K; got k={k}, K={n_steps}")
    return switch_schedule(n_steps, u, cfg)[k - 1]


def mixer_weights(cfg: DAIMConfig, n_steps: int, valid: Sequence[bool], u: Sequence[float],
                  a_max: Sequence[float]) -> list[list[float]]:
    """B x K: the weight ``cfg.mixer`` gives each element's reference after denoising steps k = 1..K (0 where
    ``valid`` is False). ``u`` / ``a_max``: each element's Eq. 14 / Eq. 13 values (``dynamics_gains``).
    ``forward_diffuse`` blends nothing inside the loop (its reference enters as a diffused sample)."""
    if cfg.mixer in ("none", "forward_diffuse"):
        return [[0.0] * n_steps for _ in valid]
    if cfg.mixer == "teleop":
        return [[float(v)] * n_steps for v in valid]
    if cfg.mixer == "switch":
        return [switch_schedule(n_steps, x, cfg) if v else [0.0] * n_steps for v, x in zip(valid, u)]
    return [alpha_schedule(n_steps, a) if v else [0.0] * n_steps for v, a in zip(valid, a_max)]  # daim, guarded, steady, anchored


def is_secure(relative: Sequence[float], cfg: DAIMConfig) -> bool:
    """The object is secure in the hand: ``relative`` (4,) = object-palm distance (m) and relative velocity
    (3,) (m/s; the wrapper's ``object_relative``) within ``secure_distance_m`` / ``secure_speed_mps``.
    Unknown (NaN) is not secure."""
    return bool(relative[0] < cfg.secure_distance_m and math.hypot(*relative[1:4]) < cfg.secure_speed_mps)


def handover_gains(dynamics: Sequence[float], relative: Sequence[float], cfg: DAIMConfig) -> tuple[float, float]:
    """(arm alpha_max, finger alpha_max) of ``handover`` for one element: DAIM's alpha_max for both while the
    object is not secure; once it is, ``hold_arm_alpha`` and Eq. 13 on the relative speed (or
    ``hold_hand_alpha`` when set)."""
    a_max = dynamics_gains(dynamics, cfg)[1]
    if not is_secure(relative, cfg):
        return a_max, a_max
    if cfg.hold_hand_alpha is not None:
        return cfg.hold_arm_alpha, cfg.hold_hand_alpha
    u_rel = dynamic_factor(math.hypot(*relative[1:4]), math.hypot(*dynamics[-3:]), cfg)
    return cfg.hold_arm_alpha, alpha_max_of_u(u_rel, cfg)


def handover_weights(n_steps: int, valid: Sequence[bool], a_arm: Sequence[float], a_hand: Sequence[float],
                     arm_dims: int, n_actions: int) -> torch.Tensor:
    """(B, K, A) float64: each element's weight per denoising step k = 1..K (Eq. 12's ramp) and action
    dimension (the first ``arm_dims`` get the arm's alpha_max, the rest the fingers'); 0 where ``valid`` is
    False. One outer product (the ramp times a per-dimension row) instead of K x A Python floats; float64
    products of the same floats, so the float32 weights the hook blends with are the list version's."""
    ramps = torch.tensor(cosine_ramps(n_steps), dtype=torch.float64)             # (K,)
    n_arm = min(arm_dims, n_actions)
    rows = torch.tensor([[arm if v else 0.0] * n_arm + [hand if v else 0.0] * (n_actions - n_arm)
                         for v, arm, hand in zip(valid, a_arm, a_hand)], dtype=torch.float64)  # (B, A)
    return rows[:, None, :] * ramps[None, :, None]                               # (B, K, A)


def authority_step(weight: float, secure: bool, cfg: DAIMConfig) -> float:
    """``guarded``: the operator's earned weight after one control tick: up by 1 / (authority_rise_s *
    control_hz) while the object is secure, down by 1 / (authority_fall_s * control_hz) while it is not,
    within [0, 1] (a duration of 0 jumps)."""
    duration = cfg.authority_rise_s if secure else cfg.authority_fall_s
    change = 1.0 if duration == 0 else 1.0 / (duration * cfg.control_hz)
    return min(1.0, max(0.0, weight + (change if secure else -change)))


def anchored_tick(weight: float, anchor: float | None, relative: Sequence[float], cfg: DAIMConfig,
                  valid: bool = True) -> tuple[float, float | None]:
    """``anchored``: one control tick of (earned weight, anchor). Secure = a usable reference, ``is_secure``,
    and the object-palm distance ``relative[0]`` within ``slip_margin_m`` of the anchor (the closest distance
    seen while secure since the weight was last 0; None: not yet anchored). The weight moves as
    ``authority_step``; the anchor is forgotten when the weight is back at 0 (the policy holds the object
    alone again: the next secure grasp is anchored anew)."""
    distance = relative[0]
    in_place = anchor is None or distance <= anchor + cfg.slip_margin_m
    secure = valid and is_secure(relative, cfg) and in_place
    new_weight = authority_step(weight, secure, cfg)
    if new_weight == 0.0:
        return new_weight, None
    return new_weight, (min(distance, anchor) if anchor is not None else distance) if secure else anchor


def guarded_alpha(a_max: float, authority: float) -> float:
    """``guarded``'s alpha_max for every action dimension: DAIM's (Eq. 13) or the earned weight, the larger."""
    return max(a_max, authority)


def lowpass_coefficient(cutoff_hz: float, rate_hz: float) -> float:
    """The smoothing factor a of a first-order low-pass y += a (x - y) sampled at ``rate_hz`` whose continuous
    counterpart has its -3 dB point at ``cutoff_hz``: a = 1 - exp(-2 pi f_c / f_s)."""
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / rate_hz)


def steady_step(state: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None, ref: torch.Tensor,
                valid: Sequence[bool], a: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``steady``: one control tick of the reference filter, two first-order stages in cascade (a critically
    damped second-order low-pass). ``state``: (stage 1 (B, A), stage 2 (B, A), seen (B, 1) bool), None before
    the first tick; ``ref`` (B, A) this tick's reference. An element without a usable reference keeps its
    state; one with its first usable reference (of the episode: the caller drops the state on a reset)
    starts at it. Returns the new state; stage 2 is the steadied reference."""
    ok = torch.tensor(valid, dtype=torch.bool, device=ref.device)[:, None]          # (B, 1)
    if state is None or state[0].shape != ref.shape:
        return ref.clone(), ref.clone(), ok
    s1, s2, seen = state
    fresh = ok & ~seen                                                              # (B, 1) starts now
    n1 = torch.where(ok, s1 + a * (ref - s1), s1)
    n2 = torch.where(ok, s2 + a * (n1 - s2), s2)
    return torch.where(fresh, ref, n1), torch.where(fresh, ref, n2), seen | ok


def step_weight(k: int, n_steps: int, lin_speed: float, ang_speed: float, cfg: DAIMConfig) -> float:
    """The weight the selected mixer gives one valid reference after denoising step k (1..K): one entry
    of ``mixer_weights``."""
    if not 1 <= k <= n_steps:
        raise ValueError(f"need 1 <= k <= K; got k={k}, K={n_steps}")
    u = dynamic_factor(lin_speed, ang_speed, cfg)
    return mixer_weights(cfg, n_steps, [True], [u], [alpha_max_of_u(u, cfg)])[0][k - 1]


def mix(x_hat: torch.Tensor, x_ref: torch.Tensor, alpha) -> torch.Tensor:
    """Eq. 11: x~ = x^ + alpha (x_ref - x^), as one ``torch.lerp``: exactly x^ where alpha = 0 and exactly
    x_ref where alpha = 1 (x_ref must be finite). ``alpha``: a float or a tensor broadcasting against x^."""
    return torch.lerp(x_hat, x_ref, alpha)
