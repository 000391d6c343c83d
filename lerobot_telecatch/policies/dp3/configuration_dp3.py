"""``dp3`` policy config: ``lerobot-train --policy.type=dp3``."""
from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from ..pointcloud_diffusion import PointCloudDiffusionConfig


@PreTrainedConfig.register_subclass("dp3")
@dataclass
class DP3Config(PointCloudDiffusionConfig):
    """DP3 baseline: per-point MLP (LayerNorm) -> max-pool -> projection (``encoder_out_dim``, DP3's
    compact 64-d representation) -> LayerNorm. No noise, no reconstruction; the same UNet, schedule and
    horizon as dp_u3r."""

    point_mlp_dims: tuple[int, ...] = (32, 256)  # the same per-point MLP as dp_u3r
    encoder_out_dim: int = 64
