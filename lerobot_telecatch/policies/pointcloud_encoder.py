"""Point-cloud encoders shared by the ``dp_u3r`` and ``dp3`` policies.

Shapes: B = batch (times observation steps), N = points, C = channels, d = feature dim.

- ``PointMLP``: the shared per-point MLP (Linear -> LayerNorm -> ReLU per layer), (B, N, 3) -> (B, N, C).
- ``U3REncoder`` (DP-U3R, paper Eqs. 6-8): Gaussian perturbation in training mode only, per-point
  features f_i, max-pooled global feature f^g (d = 256), an attention module A({f_i}, f^g) -> z, and a
  reconstruction head predicting the clean cloud from z and f_i. Only f^g conditions the policy.
- ``DP3Encoder`` (DP3 baseline): per-point MLP with LayerNorm, max-pool, projection + LayerNorm; no
  noise, no reconstruction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn


class PointMLP(nn.Module):
    """Shared per-point MLP: (B, N, 3) -> (B, N, dims[-1]); each layer Linear -> LayerNorm -> ReLU."""

    def __init__(self, in_dim: int, dims: tuple[int, ...]):
        super().__init__()
        layers: list[nn.Module] = []
        for d_in, d_out in zip((in_dim, *dims[:-1]), dims, strict=True):
            layers += [nn.Linear(d_in, d_out), nn.LayerNorm(d_out), nn.ReLU()]
        self.net = nn.Sequential(*layers)

    def forward(self, points: Tensor) -> Tensor:
        return self.net(points)


def max_pool_points(features: Tensor) -> Tensor:
    """Symmetric pooling over the point axis: (B, N, C) -> (B, C); invariant to point order."""
    return features.amax(dim=-2)


class GlobalLocalAttention(nn.Module):
    """A({f_i}, f^g) -> z: the global feature queries the per-point features (multi-head dot-product
    attention; keys and values are the per-point features themselves, so the cost is O(N d)), then a
    residual connection and LayerNorm. (B, N, d), (B, d) -> (B, d)."""

    def __init__(self, dim: int, n_heads: int = 4):
        super().__init__()
        if dim % n_heads:
            raise ValueError(f"attention dim {dim} must be divisible by n_heads={n_heads}")
        self.n_heads = n_heads
        self.query = nn.Linear(dim, dim)
        self.out = nn.Linear(dim, dim)
        self.norm = nn.LayerNorm(dim)

    def forward(self, point_features: Tensor, global_feature: Tensor) -> Tensor:
        b, n, d = point_features.shape
        h = self.n_heads
        # Per-head queries as a block-diagonal (d, h) matrix, so both products below are plain batched
        # GEMMs over the (B, N, d) features (no transposed copy of the large tensor).
        q = self.query(global_feature).view(b, h, d // h)                         # (B, h, d/h)
        eye = torch.eye(h, dtype=q.dtype, device=q.device)
        q_block = (q.unsqueeze(-1) * eye.view(1, h, 1, h)).reshape(b, d, h)      # (B, d, h)
        scores = point_features @ q_block / math.sqrt(d // h)                    # (B, N, h)
        attn = torch.softmax(scores, dim=1)                                      # over points
        mixed = attn.transpose(1, 2) @ point_features                            # (B, h, d)
        fused = (mixed.view(b, h, h, d // h) * eye.view(1, h, h, 1)).sum(2)      # (B, h, d/h) own head
        return self.norm(global_feature + self.out(fused.reshape(b, d)))


class ReconstructionHead(nn.Module):
    """p^_i = MLP([f_i, z]): (B, N, d), (B, d) -> (B, N, 3). The first layer is a linear map of the
    concatenation, written as W_f f_i + W_z z so the z term is computed once per cloud."""

    def __init__(self, dim: int, hidden: int = 128):
        super().__init__()
        self.from_points = nn.Linear(dim, hidden)
        self.from_z = nn.Linear(dim, hidden, bias=False)
        self.out = nn.Sequential(nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 3))

    def forward(self, point_features: Tensor, z: Tensor) -> Tensor:
        h = self.from_points(point_features) + self.from_z(z).unsqueeze(-2)  # (B, N, hidden)
        return self.out(h)


def reconstruction_loss(points: Tensor, recon: Tensor) -> Tensor:
    """Eq. 8 per cloud: (1/M) sum_i ||p_i - p^_i||^2. (..., N, 3), (..., N, 3) -> (...)."""
    return (points - recon).pow(2).sum(dim=-1).mean(dim=-1)


@dataclass
class EncoderOutput:
    global_feature: Tensor          # (B, d) f^g: the only part that conditions the diffusion model
    recon: Tensor | None = None     # (B, N, 3) p^ (training / with_recon only)
    z: Tensor | None = None         # (B, d)


class U3REncoder(nn.Module):
    """DP-U3R's unsupervised 3D representation encoder."""

    def __init__(self, dims: tuple[int, ...] = (64, 128, 256), noise_std: float = 0.01, n_heads: int = 4,
                 recon_hidden: int = 128):
        super().__init__()
        self.noise_std = float(noise_std)
        self.point_mlp = PointMLP(3, dims)
        self.attention = GlobalLocalAttention(dims[-1], n_heads)
        self.recon_head = ReconstructionHead(dims[-1], recon_hidden)
        self.feature_dim = dims[-1]

    def perturb(self, points: Tensor) -> Tensor:
        """p~ = p + xi, xi ~ N(0, sigma^2 I), in training mode only. (B, N, 3) -> (B, N, 3)."""
        if self.training and self.noise_std > 0:
            return points + self.noise_std * torch.randn_like(points)
        return points

    def forward(self, points: Tensor, with_recon: bool = False) -> EncoderOutput:
        f = self.point_mlp(self.perturb(points))  # (B, N, d)
        fg = max_pool_points(f)                   # (B, d)
        if not with_recon:
            return EncoderOutput(global_feature=fg)
        z = self.attention(f, fg)                  # (B, d)
        return EncoderOutput(global_feature=fg, recon=self.recon_head(f, z), z=z)


class DP3Encoder(nn.Module):
    """DP3's point encoder: per-point MLP with LayerNorm, max-pool, projection + LayerNorm."""

    def __init__(self, dims: tuple[int, ...] = (64, 128, 256), out_dim: int = 64):
        super().__init__()
        self.point_mlp = PointMLP(3, dims)
        self.projection = nn.Sequential(nn.Linear(dims[-1], out_dim), nn.LayerNorm(out_dim))
        self.feature_dim = out_dim

    def forward(self, points: Tensor, with_recon: bool = False) -> EncoderOutput:
        return EncoderOutput(global_feature=self.projection(max_pool_points(self.point_mlp(points))))
