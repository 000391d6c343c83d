"""Pre/post-processors of `dp_u3r`: LeRobot's default pipeline plus the point-cloud check/batch step."""
from __future__ import annotations

from typing import Any

import torch

from lerobot.processor import PolicyAction, PolicyProcessorPipeline

from ..processor_pointcloud import make_point_cloud_pre_post_processors


def make_dp_u3r_pre_post_processors(
    config,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    **kwargs,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Rename -> Batch -> PointCloud check/batch -> Device -> Normalise (per-xyz stats for the cloud);
    Unnormalise -> CPU."""
    return make_point_cloud_pre_post_processors(config, dataset_stats)
