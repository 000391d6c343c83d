"""``dp_u3r`` policy config: ``lerobot-train --policy.type=dp_u3r``."""
from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from ..point_reconstruction import RECONSTRUCTIONS
from ..pointcloud_diffusion import PointCloudDiffusionConfig


@PreTrainedConfig.register_subclass("dp_u3r")
@dataclass
class DPU3RConfig(PointCloudDiffusionConfig):
    """DP-U3R (paper: global feature 256, lambda_recon = lambda_noise = 1.0, 10 denoising steps).

    point_noise_std: sigma of the Gaussian perturbation of the cloud (Eq. 6), training mode only, in
        normalised units (the cloud is min-max normalised per xyz to [-1, 1] before the encoder).
    point_mlp_dims: per-point MLP widths; the last one is the global feature dim (256). Two layers
        (32, 256) by default: the per-point MLP over 2 x 1300 points is the largest cost of a chunk after
        the UNet (BENCHMARKS.md); the paper's feature size is kept.
    attention_heads: heads of the attention module A({f_i}, f^g) -> z (Eq. 7).
    recon_hidden: width of the reconstruction head p^ = R(f_i, z).
    reconstruction: the reconstruction task (point_reconstruction.py): ``per_point`` (the present reading of
        Eq. 8: each point from its own feature and z; the default, as every checkpoint before it) or
        ``chamfer`` (a decoder from z alone to ``recon_points`` points, Chamfer loss to the clean cloud: it
        cannot be solved by copying; configs/policies/dp_u3r_chamfer.json).
    recon_points: points per cloud the reconstruction head predicts in a training step, drawn uniformly
        at random each step among the ``encoder_points`` the encoder read (Eq. 8 as an unbiased Monte-Carlo
        mean); None = all of them. 256 by default (the head over all 2 x 1300 points per sample was a third
        of a CPU training step); configs/policies/dp_u3r.json sets 128 with 256 encoder points, where the
        head is the largest part of a step after the UNet (BENCHMARKS.md, issue 13). With ``chamfer``: the
        number of points the decoder outputs (None: 128).
    global_projection: None (the paper) conditions the UNet on f^g itself (256-d); an int conditions it on
        Linear -> LayerNorm of f^g to that size, as DP3 does with its pooled feature (beyond the paper; the
        attention and reconstruction still read f^g).
    """

    point_mlp_dims: tuple[int, ...] = (32, 256)
    point_noise_std: float = 0.01
    attention_heads: int = 4
    recon_hidden: int = 128
    recon_points: int | None = 256
    reconstruction: str = "per_point"
    lambda_recon: float = 1.0
    lambda_noise: float = 1.0
    global_projection: int | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.reconstruction not in RECONSTRUCTIONS:
            raise ValueError(f"--policy.reconstruction={self.reconstruction!r}; expected one of {RECONSTRUCTIONS}")
        if self.global_projection is not None and self.global_projection < 1:
            raise ValueError(f"--policy.global_projection={self.global_projection}; expected null (f^g as it is) "
                             "or a feature size >= 1")
