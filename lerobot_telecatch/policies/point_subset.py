"""Which points of a frame the point-cloud encoder sees (``encoder_points`` on the policy config).

The dataset and the env keep their full cloud (1300 points); the encoder reads K of them:
- training: a fresh uniform random subset of K points per frame and step (an augmentation, as DP3
  down-samples its clouds), so the encoder learns a feature that does not depend on which K points of the
  surface it got;
- inference: a fixed, evenly strided subset (points ``floor(i * N / K)``): deterministic, and spread over
  the whole cloud whatever order the sensor lists its points in (scan lines, FPS or random).
Every per-point cost of a training step (per-point MLP, LayerNorm, attention, max-pool; ~95% of a CPU step
at 1300 points, BENCHMARKS.md) scales with K.
"""
from __future__ import annotations

import torch
from torch import Tensor


def strided_point_indices(n_points: int, n_keep: int, device=None) -> Tensor:
    """The evenly spread subset ``floor(i * n_points / n_keep)``, i < n_keep: (n_keep,) distinct indices."""
    if not 0 < n_keep <= n_points:
        raise ValueError(f"n_keep={n_keep} must be in [1, n_points={n_points}]")
    return torch.arange(n_keep, device=device) * n_points // n_keep


def random_point_indices(n_clouds: int, n_points: int, n_keep: int, device=None) -> Tensor:
    """``n_keep`` distinct point indices per cloud, uniformly at random: (n_clouds, n_keep)."""
    return torch.rand(n_clouds, n_points, device=device).argsort(dim=1)[:, :n_keep]


def gather_points(x: Tensor, index: Tensor) -> Tensor:
    """Rows ``index`` (B, M) of each (B, N, C) -> (B, M, C)."""
    return x.gather(1, index.unsqueeze(-1).expand(-1, -1, x.shape[-1]))


def encoder_view(cloud: Tensor, n_keep: int | None, training: bool) -> Tensor:
    """(..., N, 3) -> (..., K, 3), the points the encoder reads; ``n_keep`` None or >= N: the cloud itself.
    Random per frame in training, the strided subset otherwise."""
    n_points = cloud.shape[-2]
    if n_keep is None or n_keep >= n_points:
        return cloud
    if not training:
        return cloud.index_select(-2, strided_point_indices(n_points, n_keep, device=cloud.device))
    flat = cloud.reshape(-1, n_points, cloud.shape[-1])                           # (B', N, 3)
    index = random_point_indices(flat.shape[0], n_points, n_keep, device=cloud.device)
    return gather_points(flat, index).reshape(*cloud.shape[:-2], n_keep, cloud.shape[-1])
