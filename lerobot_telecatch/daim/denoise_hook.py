"""The hook that puts a mixer inside a LeRobot diffusion policy's denoising loop, without editing it.

``attach_daim(policy, DAIMConfig(...))`` works on LeRobot's ``diffusion`` and on any subclass whose
model keeps LeRobot's loop shape (``for t in noise_scheduler.timesteps: ... noise_scheduler.step``),
i.e. our ``dp3`` and ``dp_u3r``. Two things are patched, both on the *instance*:

1. ``model.noise_scheduler`` is replaced by a ``MixingScheduler`` proxy: every call to ``step``
   returns the scheduler's ``x^_k`` blended toward the reference (Eq. 11) with the mixer's weight for
   that step. ``k`` is the number of ``step`` calls since the last ``set_timesteps`` (1 = first,
   noisiest step; K = last), so alpha(k) grows as denoising proceeds whatever order the scheduler
   numbers its own timesteps in. Outside a mixing context the proxy is a pass-through.
2. ``policy.predict_action_chunk`` reads the teleop reference and the object dynamics from the batch
   (keys below, produced by ``lerobot_env_telecatch.operator_wrapper``), opens the mixing context for
   that one call, and closes it. ``policy.select_action`` also flushes the queued action chunk when the
   reference appears or disappears, so a silent glove falls back to the policy alone at the very next
   control tick (and a reconnected one takes effect at once).

Batch keys (what LeRobot's ``preprocess_observation`` makes of the wrapper's observation keys):
  ``observation.teleop_action``  (B, A) the reference in the *env's* action space ([-1, 1] targets)
  ``observation.teleop_valid``   (B,) or (B, 1) 1 = fresh reference, 0 = none (silent glove)
  ``observation.object_dynamics`` (B, 6) object linear (m/s) and angular (rad/s) velocity, world frame
The reference is mapped into the policy's normalised action space by ``action_normalizer`` (built
from the policy's preprocessor stats with ``action_normalizer_from_processor``).
"""
from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import torch
from torch import Tensor

from .schedule import DAIMConfig, alpha_max, cosine_ramp, dynamic_factor  # noqa: F401  (docs/tests)

_log = logging.getLogger(__name__)

TELEOP_ACTION_KEY = "observation.teleop_action"
TELEOP_VALID_KEY = "observation.teleop_valid"
OBJECT_DYNAMICS_KEY = "observation.object_dynamics"
ACTION_KEY = "action"


@dataclass
class MixContext:
    """What one chunk's mixing needs; every tensor has batch size B."""

    x_ref: Tensor        # (B, 1, A) reference in the policy's normalised action space (broadcast over the horizon)
    valid: Tensor        # (B,) bool: this element has a usable reference
    a_max: Tensor        # (B,) DAIM's alpha_max (Eq. 13) from this chunk's object dynamics
    u: Tensor            # (B,) dynamic factor (Eq. 14)


@functools.lru_cache(maxsize=16)
def _cosine_ramps(n_steps: int, dtype: torch.dtype, device: torch.device) -> Tensor:
    """(K,) ``cosine_ramp(k, K)`` for k = 1..K (read-only: shared between chunks)."""
    return torch.tensor([cosine_ramp(k, n_steps) for k in range(1, n_steps + 1)], dtype=dtype, device=device)


class MixingScheduler:
    """Proxy around a diffusers scheduler that blends each step's output toward a reference.

    Every attribute other than ``step`` / ``set_timesteps`` is the wrapped scheduler's, so training
    code (``add_noise``, ``config``) is untouched.
    """

    def __init__(self, inner, cfg: DAIMConfig):
        self.inner = inner
        self.cfg = cfg
        self.context: MixContext | None = None
        self.k = 0                     # denoising steps performed since set_timesteps
        self.n_steps = 0               # K
        self._inject_after: int | None = None
        self._inject_t: int | None = None
        self._weights: Tensor | None = None  # (K, B, 1, 1) this chunk's weight after each step
        self._any_weight = False

    def __getattr__(self, name):  # only reached for names this proxy does not define
        return getattr(self.inner, name)

    @property
    def alpha_trace(self) -> list[Tensor]:
        """The weight applied after each step of the current / last chunk so far: k tensors of shape (B,)."""
        if self._weights is None:
            return []
        return list(self._weights[: self.k, :, 0, 0])

    def set_timesteps(self, num_inference_steps, *args, **kwargs):
        if args or kwargs or getattr(self.inner, "num_inference_steps", None) != num_inference_steps:
            self.inner.set_timesteps(num_inference_steps, *args, **kwargs)  # (the same n: already set)
        self.k = 0
        self.n_steps = len(self.inner.timesteps)
        self._weights = None
        self._any_weight = False
        if self.context is not None:
            w = self.weights()  # every step's weight at once, so each step costs one lerp
            self._weights = w[:, :, None, None]
            self._any_weight = self.cfg.mixer != "forward_diffuse" and bool(w.any())  # weights are >= 0
        self._plan_forward_diffusion()

    def _plan_forward_diffusion(self) -> None:
        """forward_diffuse: after the step that reaches the first timestep <= ratio * T, replace the
        sample of each valid element with its reference diffused forward to that timestep."""
        self._inject_after = self._inject_t = None
        if self.context is None or self.cfg.mixer != "forward_diffuse":
            return
        t_start = self.cfg.forward_ratio * self.inner.config.num_train_timesteps
        ts = [int(t) for t in self.inner.timesteps]
        for i, t in enumerate(ts):
            if t <= t_start and i > 0:
                self._inject_after, self._inject_t = i, t  # after step k = i the sample sits at timestep ts[i]
                return

    def weights(self) -> Tensor:
        """(K, B) weight of the reference after steps k = 1..K for the configured mixer (0 where invalid)."""
        ctx, cfg, n = self.context, self.cfg, self.n_steps
        dtype, device = ctx.a_max.dtype, ctx.a_max.device
        if cfg.mixer in ("none", "forward_diffuse"):
            return torch.zeros(n, ctx.a_max.shape[0], dtype=dtype, device=device)
        on = ctx.valid.to(dtype)                       # (B,) 1 where the reference is usable
        if cfg.mixer == "teleop":
            return on.expand(n, -1).clone()
        if cfg.mixer == "switch":
            late = torch.tensor([float(k / n > cfg.switch_step_fraction) for k in range(1, n + 1)], dtype=dtype)
            return torch.outer(late.to(device), on * (ctx.u < cfg.switch_u).to(dtype))
        return torch.outer(_cosine_ramps(n, dtype, device), on * ctx.a_max)  # daim, Eq. 12

    def step(self, model_output, timestep, sample, *args, **kwargs):
        out = self.inner.step(model_output, timestep, sample, *args, **kwargs)
        if self.context is None:
            return out
        as_tuple = isinstance(out, tuple)
        mixed = self.after_step(out[0] if as_tuple else out.prev_sample)
        if as_tuple:
            return (mixed, *out[1:])
        out.prev_sample = mixed
        return out

    def after_step(self, x_hat: Tensor) -> Tensor:
        """x~_k from the step's x^_k (Eq. 11); a pass-through outside a mixing context. The packed fast
        sampler (``policies/fast_unet.py``) runs the inner scheduler's DDIM steps itself and calls this
        after each one, so DAIM costs the same on either sampling path."""
        if self.context is None:
            return x_hat
        self.k += 1
        ctx = self.context
        if self.cfg.mixer == "forward_diffuse":
            if self.k == self._inject_after and bool(ctx.valid.any()):
                t = torch.full((x_hat.shape[0],), self._inject_t, dtype=torch.long, device=x_hat.device)
                ref = ctx.x_ref.to(x_hat.dtype).expand_as(x_hat)
                noised = self.inner.add_noise(ref, torch.randn_like(ref), t)
                return torch.where(ctx.valid[:, None, None], noised, x_hat)
            return x_hat
        if not self._any_weight:
            return x_hat
        # Eq. 11, x^ + a (x_ref - x^), as a lerp: exactly x^ where a = 0 and exactly x_ref where a = 1
        # (the reference is finite: zeros where invalid)
        return torch.lerp(x_hat, ctx.x_ref, self._weights[self.k - 1])  # (B, H, A), (B, 1, A), (B, 1, 1)


# ---- action normalisation (the reference must live where the policy denoises) ----------------------

def action_normalizer_from_stats(stats: dict, mode: str, eps: float = 1e-8) -> Callable[[Tensor], Tensor]:
    """env action -> policy-normalised action, LeRobot's formulas (``MIN_MAX``, ``MEAN_STD``, ``IDENTITY``)."""
    mode = str(getattr(mode, "value", mode)).upper()
    if mode == "IDENTITY":
        return lambda x: x
    if mode == "MIN_MAX":
        lo, hi = torch.as_tensor(stats["min"]), torch.as_tensor(stats["max"])
        denom = hi - lo
        denom = torch.where(denom == 0, torch.full_like(denom, eps), denom)
        return lambda x: 2.0 * (x - lo.to(x)) / denom.to(x) - 1.0
    if mode == "MEAN_STD":
        mean, std = torch.as_tensor(stats["mean"]), torch.as_tensor(stats["std"])
        return lambda x: (x - mean.to(x)) / (std.to(x) + eps)
    raise ValueError(f"action normalisation {mode!r} is not supported by the DAIM hook (MIN_MAX, MEAN_STD, IDENTITY)")


def action_normalizer_from_processor(preprocessor) -> Callable[[Tensor], Tensor]:
    """Find the normaliser step of a LeRobot policy preprocessor and reuse its action stats/mode."""
    from lerobot.configs.types import FeatureType

    for step in getattr(preprocessor, "steps", []):
        stats, norm_map = getattr(step, "stats", None), getattr(step, "norm_map", None)
        if stats and norm_map is not None and ACTION_KEY in stats:
            mode = norm_map.get(FeatureType.ACTION, "IDENTITY")
            return action_normalizer_from_stats(stats[ACTION_KEY], mode, getattr(step, "eps", 1e-8))
    raise ValueError("no normaliser with action stats in this preprocessor: pass action_normalizer= explicitly")


# ---- attaching to a policy ----------------------------------------------------------------------------

def find_diffusion_model(policy) -> torch.nn.Module:
    """The module that owns ``noise_scheduler`` and runs the denoising loop (``policy.diffusion`` for LeRobot)."""
    model = getattr(policy, "diffusion", None)
    if model is not None and hasattr(model, "noise_scheduler"):
        return model
    for module in policy.modules():
        if hasattr(module, "noise_scheduler") and hasattr(module, "conditional_sample"):
            return module
    raise TypeError(f"{type(policy).__name__} has no diffusion model with a noise_scheduler: DAIM needs a "
                    "diffusion-family policy (diffusion, dp3, dp_u3r)")


class DAIMHandle:
    """What ``attach_daim`` returns: the live config and the last chunk's weights, plus ``detach()``."""

    def __init__(self, policy, cfg: DAIMConfig, action_normalizer: Callable[[Tensor], Tensor] | None):
        self.policy = policy
        self.model = find_diffusion_model(policy)
        self.action_normalizer = action_normalizer or (lambda x: x)
        self._orig_predict = policy.predict_action_chunk
        self._orig_select = policy.select_action
        inner = self.model.noise_scheduler
        self.scheduler = inner if isinstance(inner, MixingScheduler) else MixingScheduler(inner, cfg)
        self.scheduler.cfg = cfg
        self.model.noise_scheduler = self.scheduler
        policy.predict_action_chunk = self.predict_action_chunk
        policy.select_action = self.select_action
        self.last_valid: Tensor | None = None
        self.last_a_max: Tensor | None = None
        self.n_chunks = 0
        self.n_flushes = 0
        self._warned_missing = False

    @property
    def cfg(self) -> DAIMConfig:
        return self.scheduler.cfg

    @cfg.setter
    def cfg(self, value: DAIMConfig) -> None:
        self.scheduler.cfg = value

    @property
    def alpha_trace(self) -> list[Tensor]:
        return self.scheduler.alpha_trace

    @property
    def last_alpha(self) -> Tensor | None:
        """(B,) weight applied at the last denoising step of the last chunk (what the executed action saw)."""
        sched = self.scheduler
        return sched._weights[sched.k - 1, :, 0, 0] if sched._weights is not None and sched.k else None

    def detach(self) -> None:
        self.model.noise_scheduler = self.scheduler.inner
        self.policy.predict_action_chunk = self._orig_predict
        self.policy.select_action = self._orig_select

    def build_context(self, batch: dict) -> MixContext | None:
        """Reference, validity and dynamics of this batch; None when the batch carries no reference."""
        if TELEOP_ACTION_KEY not in batch:
            if not self._warned_missing and self.cfg.mixer != "none":
                _log.warning("DAIM is attached but the batch has no %r: running the policy alone "
                             "(attach an operator to the env)", TELEOP_ACTION_KEY)
                self._warned_missing = True
            return None
        # the per-element bookkeeping in numpy (a handful of values: numpy's per-call cost is a fraction of
        # torch's); only the reference itself is normalised with torch, on the batch's device
        ref, valid, device = _reference(batch)
        x_ref = self.action_normalizer(_to_device(torch.from_numpy(ref), device))[:, None, :]
        if OBJECT_DYNAMICS_KEY in batch:
            dyn = _as_numpy(batch[OBJECT_DYNAMICS_KEY], np.float64).reshape(ref.shape[0], -1)[:, -6:]
            speeds = np.sqrt(np.square(dyn).reshape(-1, 2, 3).sum(axis=-1))  # (B, 2): |v| m/s, |w| rad/s
        elif self.cfg.mixer in ("daim", "switch"):
            raise KeyError(f"the {self.cfg.mixer!r} mixer needs the object's velocity under {OBJECT_DYNAMICS_KEY!r} "
                           "(operator_wrapper adds it; dynamics_source='estimate' when the state is not privileged)")
        else:
            speeds = np.zeros((ref.shape[0], 2))
        cfg = self.cfg
        u = speeds[:, 0] * (cfg.beta_v / cfg.v0) + speeds[:, 1] * (cfg.beta_w / cfg.w0)   # Eq. 14
        a_max = 1.0 / (1.0 + np.exp(np.minimum(u - cfg.u0, 700.0)))     # Eq. 13: sigmoid(u0 - u), no overflow
        a_max = np.where(np.isnan(a_max), 0.0, a_max)                      # unknown dynamics: the policy alone
        return MixContext(x_ref=x_ref, valid=_to_device(torch.from_numpy(valid), device),
                          a_max=_to_device(torch.from_numpy(a_max.astype(np.float32)), device),
                          u=_to_device(torch.from_numpy(u.astype(np.float32)), device))

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict, noise: Tensor | None = None, **kwargs) -> Tensor:
        ctx = None if self.cfg.mixer == "none" else self.build_context(batch)
        self.scheduler.context = ctx
        self.last_valid = None if ctx is None else ctx.valid
        self.last_a_max = None if ctx is None else ctx.a_max
        try:
            return self._orig_predict(batch, noise=noise, **kwargs)
        finally:
            self.scheduler.context = None
            self.n_chunks += 1

    @torch.no_grad()
    def select_action(self, batch: dict, noise: Tensor | None = None, **kwargs) -> Tensor:
        self._flush_on_validity_change(batch)
        return self._orig_select(batch, noise=noise, **kwargs)

    def _flush_on_validity_change(self, batch: dict) -> None:
        """A reference that appears or vanishes invalidates the queued chunk (fallback within one tick)."""
        queues = getattr(self.policy, "_queues", None)
        if self.cfg.mixer == "none" or not queues or ACTION_KEY not in queues or len(queues[ACTION_KEY]) == 0:
            return  # the policy alone ignores the reference: its chunks stay valid whatever the glove does
        now, was = _batch_validity(batch), self.last_valid
        if (was is None) != (now is None) or (now is not None and was is not None
                                              and (now.shape != was.shape or bool((now != was).any()))):
            queues[ACTION_KEY].clear()
            self.n_flushes += 1


def _as_numpy(x, dtype) -> np.ndarray:
    """A batch entry (tensor on any device, array or list) as a numpy array of ``dtype`` (read it only)."""
    if isinstance(x, Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=dtype)


def _to_device(x: Tensor, device: torch.device) -> Tensor:
    return x if device.type == "cpu" else x.to(device)


def _reference(batch: dict) -> tuple[np.ndarray, np.ndarray, torch.device]:
    """The batch's teleop reference (B, A) float32 (zeros where unusable), which elements have a usable
    one (B,) bool (finite and flagged valid), and the device the reference came on."""
    ref_t = torch.as_tensor(batch[TELEOP_ACTION_KEY])
    if ref_t.ndim == 3:  # (B, n_obs_steps, A): the newest
        ref_t = ref_t[:, -1]
    ref = _as_numpy(ref_t, np.float32)
    valid = np.isfinite(ref).all(axis=-1)
    if TELEOP_VALID_KEY in batch:
        valid &= _as_numpy(batch[TELEOP_VALID_KEY], np.float64).reshape(ref.shape[0], -1)[:, -1] > 0.5
    return np.where(valid[:, None], ref, np.float32(0.0)), valid, ref_t.device


def _batch_validity(batch: dict) -> Tensor | None:
    if TELEOP_ACTION_KEY not in batch:
        return None
    _, valid, device = _reference(batch)
    return _to_device(torch.from_numpy(valid), device)


def attach_daim(policy, cfg: DAIMConfig | None = None, action_normalizer: Callable[[Tensor], Tensor] | None = None,
                preprocessor=None) -> DAIMHandle:
    """Wrap a loaded diffusion-family policy so its denoising loop runs ``cfg.mixer``.

    ``action_normalizer`` (or ``preprocessor``, whose normaliser stats are reused) maps the env-space
    reference into the policy's normalised action space; without either the identity is used.
    Calling it again on the same policy replaces the config (the scheduler is wrapped once).
    """
    cfg = cfg or DAIMConfig()
    if action_normalizer is None and preprocessor is not None:
        action_normalizer = action_normalizer_from_processor(preprocessor)
    existing = getattr(policy, "_daim_handle", None)
    if existing is not None:
        existing.cfg = cfg
        if action_normalizer is not None:
            existing.action_normalizer = action_normalizer
        return existing
    handle = DAIMHandle(policy, cfg, action_normalizer)
    policy._daim_handle = handle
    return handle


def expected_final_alpha(lin_speed: float, ang_speed: float, cfg: DAIMConfig) -> float:
    """alpha(K) for one object state: what weight the executed action gives the reference (for logs/docs)."""
    if cfg.mixer == "teleop":
        return 1.0
    if cfg.mixer in ("none", "forward_diffuse"):
        return 0.0
    if cfg.mixer == "switch":
        return float(dynamic_factor(lin_speed, ang_speed, cfg) < cfg.switch_u)
    return float(alpha_max(lin_speed, ang_speed, cfg)) * (1.0 - math.cos(math.pi / 2.0))
