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
   (keys below, produced by ``lerobot_telecatch.daim.operator_env``), opens the mixing context for
   that one call, and closes it. ``policy.select_action`` also flushes the queued action chunk when the
   reference appears or disappears, so a silent glove falls back to the policy alone at the very next
   control tick (and a reconnected one takes effect at once).

Batch keys (what LeRobot's ``preprocess_observation`` makes of the wrapper's observation keys):
  ``observation.teleop_action``  (B, A) the reference in the *env's* action space ([-1, 1] targets)
  ``observation.teleop_valid``   (B,) or (B, 1) 1 = fresh reference, 0 = none (silent glove)
  ``observation.object_dynamics`` (B, 6) object linear (m/s) and angular (rad/s) velocity, world frame
  ``observation.object_relative`` (B, 4) object-palm distance (m), relative velocity (m/s) (``handover``,
                                  the earned-authority mixers and ``adaptive`` only; all but ``handover`` read it
                                  every control tick in ``select_action``: ``steady`` also advances its reference
                                  filter there, ``adaptive`` judges how the episode is going)
The reference is mapped into the policy's normalised action space by ``action_normalizer`` (built
from the policy's preprocessor stats with ``action_normalizer_from_processor``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable

import torch
from torch import Tensor

from ..core.daim_config import EARNED_AUTHORITY_MIXERS, register_denoise_hook
from ..core.keys import ACTION as ACTION_KEY
from ..core.keys import (OBJECT_DYNAMICS_KEY, OBJECT_RELATIVE_KEY, TELEOP_ACTION_KEY,  # noqa: F401  (re-exported:
                         TELEOP_VALID_KEY)  # the batch keys the hook reads)
from .action_normalizer import (AffineActionNormalizer, action_normalizer_from_processor,  # noqa: F401
                                action_normalizer_from_stats)  # (re-exported: the hook's public names)
from .adaptive_arms import AdaptiveArms
from .earned_authority import EarnedAuthority
from .hook_batch import batch_size, batch_validity, reference, relative_rows, rows
from .schedule import DAIMConfig, dynamics_gains, guarded_alpha, handover_gains, handover_weights, mix, mixer_weights

_log = logging.getLogger(__name__)


@dataclass
class MixContext:
    """What one chunk's mixing needs, for a batch of B elements. The per-element numbers are plain Python
    (a handful of values: see ``DAIMHandle.build_context`` for why they are not tensors)."""

    x_ref: Tensor        # (B, 1, A) reference in the policy's normalised action space (broadcast over the horizon)
    valid: list[bool]    # B: this element has a usable reference
    a_max: list[float]   # B: DAIM's alpha_max (Eq. 13) from this chunk's object dynamics (handover: the fingers')
    u: list[float]       # B: dynamic factor (Eq. 14)
    a_arm: list[float] | None = None  # B: handover only, the arm's alpha_max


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
        self._weights: list[list[float]] | None = None  # B x K: this chunk's weight after each step
        self._step_weights: list = []  # K: what ``after_step`` blends with (a float at B = 1, else (B, 1, 1))
        self._any_weight = False

    def __getattr__(self, name):  # only reached for names this proxy does not define
        return getattr(self.inner, name)

    @property
    def alpha_trace(self) -> list[Tensor]:
        """The weight applied after each step of the current / last chunk so far: k tensors of shape (B,)."""
        if not self._weights:
            return []
        return list(torch.tensor(self._weights, dtype=torch.float32).T[: self.k].unbind(0))

    def set_timesteps(self, num_inference_steps, *args, **kwargs):
        if args or kwargs or getattr(self.inner, "num_inference_steps", None) != num_inference_steps:
            self.inner.set_timesteps(num_inference_steps, *args, **kwargs)  # (the same n: already set)
        self.k = 0
        self.n_steps = len(self.inner.timesteps)
        self._weights = None
        self._step_weights = []
        self._any_weight = False
        ctx = self.context
        if ctx is not None:
            w = self._weights = self.weights()  # every step's weight at once, so each step costs one lerp
            if ctx.a_arm is not None:  # handover: a weight per action dimension
                self._plan_per_dimension(ctx)
            else:
                self._any_weight = self.cfg.mixer != "forward_diffuse" and any(x > 0 for col in w for x in col)
                if self._any_weight:
                    self._step_weights = (w[0] if len(ctx.valid) == 1 else list(
                        ctx.x_ref.new_tensor(w).T[:, :, None, None].unbind(0)))
        self._plan_forward_diffusion()

    def _plan_per_dimension(self, ctx: MixContext) -> None:
        """handover: the K weights as (B, 1, A) tensors (arm and finger dimensions differ), built at once."""
        n_actions = ctx.x_ref.shape[-1]
        w = handover_weights(self.n_steps, ctx.valid, ctx.a_arm, ctx.a_max, self.cfg.arm_dims, n_actions)  # (B, K, A)
        self._any_weight = bool((w > 0).any())
        if self._any_weight:
            self._step_weights = list(w.to(ctx.x_ref).transpose(0, 1)[:, :, None, :].unbind(0))  # K x (B, 1, A)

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

    def weights(self) -> list[list[float]]:
        """B x K weight of the reference after steps k = 1..K for the configured mixer (0 where invalid)."""
        ctx = self.context
        return mixer_weights(self.cfg, self.n_steps, ctx.valid, ctx.u, ctx.a_max)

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
            if self.k == self._inject_after and any(ctx.valid):
                t = torch.full((x_hat.shape[0],), self._inject_t, dtype=torch.long, device=x_hat.device)
                ref = ctx.x_ref.to(x_hat.dtype).expand_as(x_hat)
                noised = self.inner.add_noise(ref, torch.randn_like(ref), t)
                valid = torch.tensor(ctx.valid, device=x_hat.device)
                return torch.where(valid[:, None, None], noised, x_hat)
            return x_hat
        if not self._any_weight:
            return x_hat
        # Eq. 11 (the reference is finite: zeros where invalid)
        return mix(x_hat, ctx.x_ref, self._step_weights[self.k - 1])  # (B, H, A), (B, 1, A), a or (B, 1, 1)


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
        self._orig_reset = policy.reset
        inner = self.model.noise_scheduler
        self.scheduler = inner if isinstance(inner, MixingScheduler) else MixingScheduler(inner, cfg)
        self.adaptive: AdaptiveArms | None = None  # adaptive: the session's arms (the arm's config runs)
        self.cfg = cfg
        self.model.noise_scheduler = self.scheduler
        policy.predict_action_chunk = self.predict_action_chunk
        policy.select_action = self.select_action
        policy.reset = self.reset
        self.earned_state = EarnedAuthority()  # guarded / steady / anchored: what a control tick advances
        self.last_valid: list[bool] | None = None   # B, of the last chunk
        self.last_a_max: list[float] | None = None  # B, of the last chunk
        self.n_chunks = 0
        self.n_flushes = 0
        self._warned_missing = False

    @property
    def cfg(self) -> DAIMConfig:
        """The config that runs: the one set, or for ``adaptive`` the running episode's arm."""
        return self.scheduler.cfg

    @cfg.setter
    def cfg(self, value: DAIMConfig) -> None:
        """A new config; ``adaptive`` starts a new session (priors, first arm) from it."""
        self.adaptive = AdaptiveArms(value) if value.mixer == "adaptive" else None
        self.scheduler.cfg = self.adaptive.config if self.adaptive is not None else value

    @property
    def alpha_trace(self) -> list[Tensor]:
        return self.scheduler.alpha_trace

    @property
    def last_alpha(self) -> Tensor | None:
        """(B,) weight applied at the last denoising step of the last chunk (what the executed action saw)."""
        sched = self.scheduler
        if not sched._weights or not sched.k:
            return None
        return torch.tensor([col[sched.k - 1] for col in sched._weights], dtype=torch.float32)

    def detach(self) -> None:
        self.model.noise_scheduler = self.scheduler.inner
        self.policy.predict_action_chunk = self._orig_predict
        self.policy.select_action = self._orig_select
        self.policy.reset = self._orig_reset

    def build_context(self, batch: dict) -> MixContext | None:
        """Reference, validity and dynamics of this batch; None when the batch carries no reference.

        The per-element bookkeeping (validity, |v|, |w|, Eqs. 13-14) runs in plain Python on ``tolist()``
        values: measured inside the sampling loop, after the encoder and UNet have evicted the caches, each
        torch or numpy operator the UNet does not itself use costs 10-60 us, and the same bookkeeping as
        tensor operators took ~240 us of a 9 ms chunk. Only the reference is normalised with torch."""
        if TELEOP_ACTION_KEY not in batch:
            if not self._warned_missing and self.cfg.mixer != "none":
                _log.warning("DAIM is attached but the batch has no %r: running the policy alone "
                             "(attach an operator to the env)", TELEOP_ACTION_KEY)
                self._warned_missing = True
            return None
        ref, valid = reference(batch)                       # (B, A), B
        if self.cfg.mixer == "steady":
            ref = self.earned_state.steadied_reference(ref, valid)
        x_ref = self.action_normalizer(ref)[:, None, :]       # (B, 1, A)
        if self.cfg.reference_clip is not None:
            x_ref = x_ref.clamp(-self.cfg.reference_clip, self.cfg.reference_clip)
        if OBJECT_DYNAMICS_KEY in batch:
            dyn_rows = rows(batch[OBJECT_DYNAMICS_KEY], len(valid))  # B x 6: v (m/s), w (rad/s); NaN = unknown
        elif self.cfg.mixer in ("daim", "switch", "handover", *EARNED_AUTHORITY_MIXERS):
            raise KeyError(f"the {self.cfg.mixer!r} mixer needs the object's velocity under {OBJECT_DYNAMICS_KEY!r} "
                           "(operator_env.OperatorWrapper adds it; operator_dynamics='estimate' when the state is "
                           "not privileged)")
        else:
            dyn_rows = [(0.0,) * 6] * len(valid)
        gains = [dynamics_gains(row, self.cfg) for row in dyn_rows]  # (u, alpha_max): Eqs. 14, 13
        ctx = MixContext(x_ref=x_ref, valid=valid, a_max=[g[1] for g in gains], u=[g[0] for g in gains])
        if self.cfg.mixer == "handover":
            relative = relative_rows(batch, len(valid), "handover")  # B x 4: distance (m), relative velocity (m/s)
            arm_hand = [handover_gains(d, r, self.cfg) for d, r in zip(dyn_rows, relative)]
            ctx.a_arm, ctx.a_max = [g[0] for g in arm_hand], [g[1] for g in arm_hand]
        elif self.cfg.mixer in EARNED_AUTHORITY_MIXERS:
            ctx.a_max = [guarded_alpha(a, w) for a, w in zip(ctx.a_max, self.earned_state.earned(len(valid)))]
        return ctx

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
        if self.adaptive is not None:
            self.adaptive.tick(relative_rows(batch, batch_size(batch), "adaptive"))
        valid = self.control_tick(batch)
        self._flush_on_validity_change(batch, valid)
        return self._orig_select(batch, noise=noise, **kwargs)

    def control_tick(self, batch: dict) -> list[bool] | None:
        """What ``guarded`` / ``steady`` / ``anchored`` advance once a control tick (``select_action`` calls it:
        ``EarnedAuthority.tick``). Returns the batch's reference validity when it was computed (None otherwise),
        so the caller need not compute it again."""
        if self.cfg.mixer not in EARNED_AUTHORITY_MIXERS or TELEOP_ACTION_KEY not in batch:
            return None
        ref, valid = reference(batch)
        self.earned_state.tick(self.cfg, ref, valid, relative_rows(batch, len(valid), self.cfg.mixer))
        return valid

    def reset(self, *args, **kwargs):
        """``policy.reset()``: a new episode, so the operator's earned weight starts again at 0 (and ``steady``'s
        filter at the next reference, ``anchored``'s anchor at the next secure grasp); ``adaptive`` scores the
        episode that ended and runs the arm it draws next."""
        self.earned_state.reset()
        if self.adaptive is not None:
            self.scheduler.cfg = self.adaptive.next_episode()
        return self._orig_reset(*args, **kwargs)

    @property
    def authority(self) -> list[float] | None:
        """B: the operator's earned weights (None before the first tick of an episode)."""
        return self.earned_state.weights

    @property
    def anchors(self) -> list[float | None] | None:
        return self.earned_state.anchors

    @property
    def steadied(self) -> tuple[Tensor, Tensor, Tensor] | None:
        return self.earned_state.steadied

    def _flush_on_validity_change(self, batch: dict, valid: list[bool] | None = None) -> None:
        """A reference that appears or vanishes invalidates the queued chunk (fallback within one tick).
        ``valid``: the batch's validity when the caller computed it already."""
        queues = getattr(self.policy, "_queues", None)
        if self.cfg.mixer == "none" or not queues or ACTION_KEY not in queues or len(queues[ACTION_KEY]) == 0:
            return  # the policy alone ignores the reference: its chunks stay valid whatever the glove does
        if (valid if valid is not None else batch_validity(batch)) != self.last_valid:
            queues[ACTION_KEY].clear()
            self.n_flushes += 1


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


register_denoise_hook("daim", attach_daim)
