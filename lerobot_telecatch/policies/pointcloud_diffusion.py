"""LeRobot's diffusion policy extended with a point-cloud observation: the shared base of ``dp_u3r``
and ``dp3``.

What changes against ``lerobot.policies.diffusion`` (0.6.1), and why:
- the config pins a horizon / observation / action-step setting and a small UNet sized for 60 Hz
  catching on a CPU (LeRobot's defaults moved to horizon 64 upstream), DDIM with 10 steps;
- ``validate_features`` requires ``observation.state`` and ``observation.point_cloud`` of shape
  (num_points, 3) (stock diffusion demands an image or the environment state);
- the model builds the UNet with its own global-conditioning size: [state, env_state (optional),
  point feature] per observation step;
- the encoder reads ``encoder_points`` of each frame's points (``point_subset.py``: random per frame in
  training, evenly strided at inference; the shipped configs: 256 of 1300);
- ``reset`` adds a point-cloud observation queue; ``forward`` returns the loss parts as a dict so
  ``lerobot-train`` logs them.
Everything else (UNet, noise scheduler, DDIM sampling loop, action queues) is LeRobot's.

Inference (eval mode, no autograd; see ``fast_unet.py`` / ``pointcloud_encoder.py``): the sampling loop
runs on the packed UNet, the encoder computes only f^g, and with ``cache_frame_features`` the f^g of
recent frames is kept (keyed by the frame's content and the encoder's weights), so a frame that is still
in the n_obs_steps window is encoded once. ``select_action`` encodes the current frame one control tick
before a new chunk is due, so the chunk tick encodes only its newest frame. Same actions (the same
computation per frame).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from lerobot.configs.types import NormalizationMode
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import (
    DiffusionConditionalUnet1d,
    DiffusionModel,
    DiffusionPolicy,
    _make_noise_scheduler,
)
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.import_utils import require_package

from ..core.daim_config import DAIMConfig, attach_denoise_hook
from ..core.keys import ACTION, ACTION_IS_PAD, OBS_ENV_STATE, OBS_POINT_CLOUD, OBS_STATE
from .cloud_frame import PalmFrame, check_cloud_frame, palm_state_index
from .fast_unet import fast_conditional_sample
from .frame_cache import FrameFeatureCache
from .point_subset import encoder_view
from .pointcloud_encoder import EncoderOutput


# ---------------------------------------------------------------------------------------------------
# Input checks (shared by the config, the processor step and the model)
# ---------------------------------------------------------------------------------------------------
def point_cloud_error(key: str, n_points: int, problem: str) -> ValueError:
    return ValueError(f"`{key}`: {problem}; the point-cloud policies expect `{key}` of shape "
                      f"({n_points}, 3) per frame (batched: (B, {n_points}, 3) or (B, T, {n_points}, 3)), "
                      "finite float xyz in metres")


def check_point_cloud(cloud, key: str = OBS_POINT_CLOUD, n_points: int = 1300, check_finite: bool = True):
    """Raise a clear ValueError unless ``cloud`` is a finite (..., n_points, 3) tensor."""
    if not isinstance(cloud, Tensor):
        raise point_cloud_error(key, n_points, f"got a {type(cloud).__name__}, not a tensor")
    if cloud.dim() < 2 or tuple(cloud.shape[-2:]) != (n_points, 3):
        raise point_cloud_error(key, n_points, f"got shape {tuple(cloud.shape)}")
    # the sum first: one reduction (~25 us inside a sampling loop, where isfinite + all cost ~75 us); NaN or
    # inf make it non-finite, and only then (or on a finite overflow) the exact per-element test runs
    if check_finite and not math.isfinite(float(cloud.sum())) and not bool(torch.isfinite(cloud).all()):
        n_bad = int((~torch.isfinite(cloud)).sum())
        raise point_cloud_error(key, n_points, f"contains {n_bad} NaN/inf values")


# ---------------------------------------------------------------------------------------------------
# Config
# ---------------------------------------------------------------------------------------------------
@dataclass
class PointCloudDiffusionConfig(DiffusionConfig):
    """Diffusion-policy settings shared by dp_u3r and dp3 (and mirrored by configs/policies/diffusion.json).

    60 Hz catching: 2 observation steps (33 ms of history), a 16-step (267 ms) action chunk of which
    8 steps (133 ms) are executed before re-planning.
    """

    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 8
    drop_n_last_frames: int = 7  # horizon - n_action_steps - n_obs_steps + 1
    down_dims: tuple[int, ...] = (48, 96)  # sized for batch-1 CPU latency: BENCHMARKS.md
    noise_scheduler_type: str = "DDIM"
    num_train_timesteps: int = 100
    num_inference_steps: int | None = 10
    # The UNet predicts the clean chunk: on our data epsilon prediction had a denoised-action MSE of 0.77
    # after 1,200 steps where sample prediction reached 0.11 after 300 (BENCHMARKS.md, issue 4).
    prediction_type: str = "sample"
    optimizer_lr: float = 1e-3
    scheduler_warmup_steps: int = 200
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=lambda: {
        "VISUAL": NormalizationMode.MEAN_STD, "STATE": NormalizationMode.MIN_MAX,
        "ENV": NormalizationMode.MIN_MAX, "ACTION": NormalizationMode.MIN_MAX})  # + ENV: object speeds
    pretrained_backbone_weights: str | None = None  # no vision backbone is built (no image inputs)

    point_cloud_key: str = OBS_POINT_CLOUD
    num_points: int = 1300
    # points of each frame the encoder reads (point_subset.py): a random subset per frame in training, an
    # evenly strided one at inference; None = all num_points (the default, so a checkpoint saved before the
    # field existed reads every point, as it was trained). configs/policies/*.json set 256: per-point work was
    # ~95% of a CPU training step at 1300 points (BENCHMARKS.md, issue 13).
    encoder_points: int | None = None
    point_mlp_dims: tuple[int, ...] = (32, 256)
    # the frame the encoder reads the cloud in (cloud_frame.py): "world" as the camera gives it (every checkpoint
    # before the field), or "palm": translated so the palm (proprioception, in environment_state) is the origin
    cloud_frame: str = "world"
    use_env_state: bool = True  # condition also on observation.environment_state when the dataset has it
    fast_inference: bool = True  # no-grad sampling on the packed UNet (fast_unet.py); same actions
    cache_frame_features: bool = True  # inference: reuse f^g of frames still in the observation window
    # Shared autonomy at inference (lerobot-eval --policy.daim.mixer=daim with an operator on the env):
    # the mixer inside the denoising loop; "none" = the policy alone. Never used in training.
    daim: DAIMConfig = field(default_factory=lambda: DAIMConfig(mixer="none"))

    def __post_init__(self):
        super().__post_init__()
        if self.n_action_steps > self.horizon - self.n_obs_steps + 1:
            raise ValueError(f"n_action_steps={self.n_action_steps} must be <= horizon - n_obs_steps + 1 "
                             f"= {self.horizon - self.n_obs_steps + 1}")
        if self.encoder_points is not None and not 0 < self.encoder_points <= self.num_points:
            raise ValueError(f"encoder_points={self.encoder_points}: expected null (all points) or an integer "
                             f"in [1, num_points={self.num_points}]")
        check_cloud_frame(self.cloud_frame)

    @property
    def point_cloud_feature(self):
        return (self.input_features or {}).get(self.point_cloud_key)

    def validate_features(self) -> None:
        if self.robot_state_feature is None:
            raise ValueError(f"{type(self).__name__} needs `{OBS_STATE}` among the input features.")
        ft = self.point_cloud_feature
        if ft is None:
            present = sorted(self.input_features or {})
            raise point_cloud_error(self.point_cloud_key, self.num_points,
                                    f"missing from the dataset / input features (found {present})")
        if tuple(ft.shape) != (self.num_points, 3):
            raise point_cloud_error(self.point_cloud_key, self.num_points, f"the dataset declares shape "
                                    f"{tuple(ft.shape)}")
        if self.image_features:
            raise ValueError(f"{type(self).__name__} does not take image inputs; got {list(self.image_features)}")
        if self.cloud_frame == "palm":
            if self.env_state_feature is None:
                raise ValueError(f"--policy.cloud_frame=palm reads the palm from `{OBS_ENV_STATE}`, which the "
                                 "dataset / input features lack")
            palm_state_index(int(self.env_state_feature.shape[0]))

    @property
    def conditions_on_env_state(self) -> bool:
        return self.use_env_state and self.env_state_feature is not None


# ---------------------------------------------------------------------------------------------------
# Model
# ---------------------------------------------------------------------------------------------------
class PointCloudDiffusionModel(DiffusionModel):
    """LeRobot's DiffusionModel with a point-cloud encoder in the global conditioning.

    Subclasses set ``self.pc_encoder`` (an encoder returning ``EncoderOutput``) via ``make_encoder``,
    and the loss weights via ``lambda_noise`` / ``lambda_recon`` on the config (recon only if > 0).
    """

    def __init__(self, config: PointCloudDiffusionConfig, encoder: nn.Module):
        nn.Module.__init__(self)  # DiffusionModel.__init__ would size the UNet for state/env/images only
        self.config = config
        self.pc_encoder = encoder
        self.palm_frame = (PalmFrame(palm_state_index(int(config.env_state_feature.shape[0])))
                           if config.cloud_frame == "palm" else None)
        cond_dim = config.robot_state_feature.shape[0] + encoder.feature_dim
        if config.conditions_on_env_state:
            cond_dim += config.env_state_feature.shape[0]
        self.unet = DiffusionConditionalUnet1d(config, global_cond_dim=cond_dim * config.n_obs_steps)
        if config.compile_model:
            self.unet = torch.compile(self.unet, mode=config.compile_mode)
        self.noise_scheduler = _make_noise_scheduler(
            config.noise_scheduler_type,
            num_train_timesteps=config.num_train_timesteps,
            beta_start=config.beta_start,
            beta_end=config.beta_end,
            beta_schedule=config.beta_schedule,
            clip_sample=config.clip_sample,
            clip_sample_range=config.clip_sample_range,
            prediction_type=config.prediction_type,
        )
        self.num_inference_steps = config.num_inference_steps or config.num_train_timesteps

    # ---- inference
    def conditional_sample(self, batch_size: int, global_cond: Tensor | None = None,
                           generator: torch.Generator | None = None, noise: Tensor | None = None) -> Tensor:
        """LeRobot's DDIM/DDPM sampling loop; on the fast UNet path when not training (same actions to
        float32 round-off, see fast_unet.py). (B, G) -> (B, horizon, action_dim)."""
        use_fast = (self.config.fast_inference and not self.training and not torch.is_grad_enabled()
                    and not self.config.compile_model)
        if use_fast:
            return fast_conditional_sample(self, batch_size, global_cond, generator=generator, noise=noise)
        return super().conditional_sample(batch_size, global_cond=global_cond, generator=generator, noise=noise)

    # ---- observation encoding
    def _use_frame_cache(self) -> bool:
        return bool(getattr(self.config, "cache_frame_features", False)) and not self.training and (
            not torch.is_grad_enabled())

    def _frame_cache(self) -> FrameFeatureCache:
        cache = self.__dict__.get("_telecatch_frame_cache")
        if cache is None:
            cache = self.__dict__["_telecatch_frame_cache"] = FrameFeatureCache(self.pc_encoder,
                                                                                self.config.n_obs_steps)
        return cache

    def clear_frame_cache(self) -> None:
        self.__dict__.pop("_telecatch_frame_cache", None)

    def point_features(self, cloud: Tensor, env_state: Tensor | None = None) -> Tensor:
        """f^g of each frame, (B, T, N, 3) normalised clouds (and (B, T, D) environment states, read in the
        palm frame) -> (B, T, d); at inference with ``cache_frame_features`` a frame already encoded (same
        content in the encoder's frame, same encoder weights) is reused."""
        cloud = self.in_cloud_frame(self._checked_frames(cloud), env_state)
        if not self._use_frame_cache():
            return self._encode(self.encoder_view(cloud)).global_feature
        return self._frame_cache().features(cloud, lambda c: self._encode(self.encoder_view(c)).global_feature)

    def prefetch_point_features(self, frame: Tensor, env_state: Tensor | None = None) -> None:
        """Encode one (B, N, 3) frame (with its (B, D) environment state) now (inference) so a later chunk
        that still sees it reuses it."""
        if self._use_frame_cache():
            self.point_features(frame.unsqueeze(1), None if env_state is None else env_state.unsqueeze(1))

    def encode_point_cloud(self, cloud: Tensor, with_recon: bool = False,
                           env_state: Tensor | None = None) -> EncoderOutput:
        """(B, T, N, 3) normalised clouds (+ (B, T, D) environment states for the palm frame) ->
        EncoderOutput with global_feature (B, T, d) (and recon (B, T, N, 3) if requested)."""
        cloud = self.in_cloud_frame(self._checked_frames(cloud), env_state)
        return self._encode(self.encoder_view(cloud), with_recon)

    def in_cloud_frame(self, cloud: Tensor, env_state: Tensor | None) -> Tensor:
        """(B, T, N, 3) -> the cloud in the config's ``cloud_frame`` (cloud_frame.py); the world frame as is."""
        if self.palm_frame is None:
            return cloud
        if env_state is None:
            raise KeyError(f"cloud_frame=palm needs `{OBS_ENV_STATE}` (the palm's position) beside the cloud")
        return self.palm_frame(cloud, env_state if env_state.dim() == 3 else env_state.unsqueeze(1))

    def _checked_frames(self, cloud: Tensor) -> Tensor:
        """A checked (B, T, N, 3) cloud ((B, N, 3) -> (B, 1, N, 3)); one clear error otherwise."""
        check_point_cloud(cloud, self.config.point_cloud_key, self.config.num_points)
        return cloud.unsqueeze(1) if cloud.dim() == 3 else cloud

    def encoder_view(self, cloud: Tensor) -> Tensor:
        """(B, T, N, 3) -> (B, T, K, 3): the ``encoder_points`` the encoder reads (point_subset.py)."""
        return encoder_view(cloud, getattr(self.config, "encoder_points", None), self.training)

    def _encode(self, cloud: Tensor, with_recon: bool = False) -> EncoderOutput:
        """``encode_point_cloud`` of a (B, T, N, 3) cloud already checked (one finiteness pass a chunk) and
        already reduced to the encoder's points (``encoder_view``)."""
        b, t = cloud.shape[:2]
        out = self.pc_encoder(cloud.flatten(0, 1), with_recon=with_recon)  # over (B*T, N, 3)
        recon = None if out.recon is None else out.recon.unflatten(0, (b, t))
        index = None if out.recon_index is None else out.recon_index.unflatten(0, (b, t))
        return EncoderOutput(global_feature=out.global_feature.unflatten(0, (b, t)), recon=recon,
                             recon_index=index)

    def global_conditioning(self, batch: dict[str, Tensor], point_feature: Tensor) -> Tensor:
        """[state, env_state?, f^g] per observation step, flattened: (B, T * cond_dim)."""
        feats = [batch[OBS_STATE]]
        if self.config.conditions_on_env_state:
            feats.append(batch[OBS_ENV_STATE])
        feats.append(point_feature)
        return torch.cat(feats, dim=-1).flatten(start_dim=1)

    def _prepare_global_conditioning(self, batch: dict[str, Tensor]) -> Tensor:
        """Used by LeRobot's ``generate_actions`` (inference)."""
        return self.global_conditioning(batch, self.point_features(batch[self.config.point_cloud_key],
                                                                   batch.get(OBS_ENV_STATE)))

    # ---- training
    def noise_prediction_loss(self, batch: dict[str, Tensor], global_cond: Tensor,
                              timesteps: Tensor | None = None, eps: Tensor | None = None) -> Tensor:
        """L_noise (Eq. 9) as LeRobot's diffusion computes it (padding mask optional). Scalar."""
        trajectory = batch[ACTION]  # (B, horizon, action_dim)
        if eps is None:
            eps = torch.randn(trajectory.shape, device=trajectory.device)
        if timesteps is None:
            timesteps = torch.randint(0, self.noise_scheduler.config.num_train_timesteps,
                                      (trajectory.shape[0],), device=trajectory.device).long()
        noisy = self.noise_scheduler.add_noise(trajectory, eps, timesteps)
        pred = self.unet(noisy, timesteps, global_cond=global_cond)
        target = eps if self.config.prediction_type == "epsilon" else trajectory
        loss = F.mse_loss(pred, target, reduction="none")
        if self.config.do_mask_loss_for_padding:
            mask = (~batch[ACTION_IS_PAD]).unsqueeze(-1)  # (B, horizon, 1)
            return (loss * mask).sum() / (mask.sum() * loss.shape[-1]).clamp_min(1)
        return loss.mean()

    def compute_loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        for key in (OBS_STATE, ACTION):
            if key not in batch:
                raise KeyError(f"the training batch lacks `{key}`")
        if batch[ACTION].shape[1] != self.config.horizon or batch[OBS_STATE].shape[1] != self.config.n_obs_steps:
            raise ValueError(f"batch has {batch[OBS_STATE].shape[1]} observation steps and "
                             f"{batch[ACTION].shape[1]} action steps; the config expects n_obs_steps="
                             f"{self.config.n_obs_steps}, horizon={self.config.horizon}")
        lambda_recon = float(getattr(self.config, "lambda_recon", 0.0))
        lambda_noise = float(getattr(self.config, "lambda_noise", 1.0))
        cloud = batch[self.config.point_cloud_key]                           # (B, T, N, 3), normalised
        cloud = self.in_cloud_frame(self._checked_frames(cloud), batch.get(OBS_ENV_STATE))
        cloud = self.encoder_view(cloud)                                     # (B, T, K, 3)
        enc = self._encode(cloud, with_recon=lambda_recon > 0)
        loss_noise = self.noise_prediction_loss(batch, self.global_conditioning(batch, enc.global_feature))
        loss = lambda_noise * loss_noise
        info = {"loss_noise": loss_noise.item()}
        if enc.recon is not None:
            index = None if enc.recon_index is None else enc.recon_index.flatten(0, 1)
            loss_recon = self.pc_encoder.recon_loss(cloud.flatten(0, 1), enc.recon.flatten(0, 1), index).mean()
            loss = loss + lambda_recon * loss_recon
            info["loss_recon"] = loss_recon.item()
        return loss, info


# ---------------------------------------------------------------------------------------------------
# Policy
# ---------------------------------------------------------------------------------------------------
class PointCloudDiffusionPolicy(DiffusionPolicy):
    """DiffusionPolicy with a point-cloud queue; subclasses define ``config_class``, ``name`` and
    ``make_encoder(config)``."""

    def __init__(self, config: PointCloudDiffusionConfig, **kwargs):
        require_package("diffusers", extra="diffusion")
        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        self.config = config
        self._queues = None
        self.diffusion = PointCloudDiffusionModel(config, self.make_encoder(config))
        if self.diffusion.palm_frame is not None and kwargs.get("dataset_stats") is not None:
            self.set_palm_frame_stats(kwargs["dataset_stats"])
        self.reset()

    def set_palm_frame_stats(self, stats: dict) -> None:
        """The palm frame's affine maps from the dataset's statistics (what the preprocessor normalises with)."""
        mode = {ft: m.value if hasattr(m, "value") else str(m) for ft, m in self.config.normalization_mapping.items()}
        cloud_type = self.config.point_cloud_feature.type.value
        self.diffusion.palm_frame.set_stats(stats[self.config.point_cloud_key], mode[cloud_type],
                                            stats[OBS_ENV_STATE], mode[self.config.env_state_feature.type.value])

    @classmethod
    def make_encoder(cls, config: PointCloudDiffusionConfig) -> nn.Module:
        raise NotImplementedError

    @classmethod
    def from_pretrained(cls, pretrained_name_or_path: str | Path, *args, **kwargs):
        """LeRobot's loader; then, when ``config.daim.mixer`` is not ``none``, the mixer is attached with
        the checkpoint's own action normaliser (``policy_preprocessor.json``), so ``lerobot-eval
        --policy.path=... --policy.daim.mixer=daim`` runs Tele-Catch."""
        policy = super().from_pretrained(pretrained_name_or_path, *args, **kwargs)
        if policy.config.daim.mixer != "none":
            from lerobot.policies.factory import make_pre_post_processors

            pre, _ = make_pre_post_processors(policy.config, pretrained_path=str(pretrained_name_or_path))
            attach_denoise_hook(policy, policy.config.daim, preprocessor=pre)
        return policy

    def reset(self):
        super().reset()
        self._queues[self.config.point_cloud_key] = deque(maxlen=self.config.n_obs_steps)
        if getattr(self, "diffusion", None) is not None:
            self.diffusion.clear_frame_cache()

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], noise: Tensor | None = None) -> Tensor:
        """LeRobot's ``select_action``; when the next call will start a new chunk, the current frame's f^g
        is computed now (``cache_frame_features``), so that chunk encodes only its newest frame."""
        action = super().select_action(batch, noise=noise)
        queue = self._queues[self.config.point_cloud_key]
        if len(self._queues[ACTION]) == 0 and queue and self.config.n_obs_steps > 1:
            env_queue = self._queues.get(OBS_ENV_STATE)
            self.diffusion.prefetch_point_features(queue[-1], env_queue[-1] if env_queue else None)
        return action

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Loss for training; the dict (loss_noise, loss_recon) is logged by lerobot-train."""
        return self.diffusion.compute_loss(batch)

