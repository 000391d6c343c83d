"""DP-U3R policy: LeRobot's diffusion policy + the U3R point-cloud encoder (noise, per-point MLP,
max-pooled f^g, attention -> z, reconstruction head); loss = lambda_recon L_recon + lambda_noise L_noise."""
from __future__ import annotations

from ..pointcloud_diffusion import PointCloudDiffusionPolicy
from ..pointcloud_encoder import U3REncoder
from .configuration_dp_u3r import DPU3RConfig


class DPU3RPolicy(PointCloudDiffusionPolicy):
    config_class = DPU3RConfig
    name = "dp_u3r"

    @classmethod
    def make_encoder(cls, config: DPU3RConfig) -> U3REncoder:
        return U3REncoder(dims=tuple(config.point_mlp_dims), noise_std=config.point_noise_std,
                          n_heads=config.attention_heads, recon_hidden=config.recon_hidden,
                          recon_points=config.recon_points, reconstruction=config.reconstruction,
                          projection_dim=config.global_projection)
