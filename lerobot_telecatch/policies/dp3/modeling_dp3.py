"""DP3 baseline policy: LeRobot's diffusion policy + the DP3 point encoder."""
from __future__ import annotations

from ..pointcloud_diffusion import PointCloudDiffusionPolicy
from ..pointcloud_encoder import DP3Encoder
from .configuration_dp3 import DP3Config


class DP3Policy(PointCloudDiffusionPolicy):
    config_class = DP3Config
    name = "dp3"

    @classmethod
    def make_encoder(cls, config: DP3Config) -> DP3Encoder:
        return DP3Encoder(dims=tuple(config.point_mlp_dims), out_dim=config.encoder_out_dim)
