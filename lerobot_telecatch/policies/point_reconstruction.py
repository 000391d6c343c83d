"""DP-U3R's reconstruction tasks (``DPU3RConfig.reconstruction``). Shapes: B clouds, N / M points.

- ``per_point`` (the present reading of the paper's Eq. 8, the default): p^_i = R(f_i, z) predicts each point
  from that point's own feature (and z), from an input perturbed with sigma = 0.01. Measured (issue 14): the
  final loss is ~3 sigma^2, i.e. the head copies its input; nothing forces f^g to hold the shape.
- ``chamfer`` (beyond the paper): a decoder maps the attended code z (B, d), and nothing else, to M points
  (B, M, 3); the loss is the symmetric Chamfer distance to the clean cloud the encoder read (before the
  perturbation). No point feature reaches the decoder and the output has no correspondence with the input,
  so the task cannot be solved by copying: the shape has to pass through the d-dimensional code, which is
  f^g plus the attention's residual (GlobalLocalAttention). Differences from the paper: the decoder reads z
  only, and the loss is Chamfer instead of Eq. 8's per-point squared error.
"""
from __future__ import annotations

import torch
from torch import Tensor, nn

RECONSTRUCTIONS = ("per_point", "chamfer")
DEFAULT_DECODED_POINTS = 128


def chamfer_distance(a: Tensor, b: Tensor) -> Tensor:
    """Symmetric squared Chamfer distance: mean_i min_j |a_i - b_j|^2 + mean_j min_i |a_i - b_j|^2.
    (..., N, 3), (..., M, 3) -> (...); order-free in both clouds."""
    sq = (a.pow(2).sum(-1, keepdim=True) + b.pow(2).sum(-1).unsqueeze(-2)
          - 2.0 * a @ b.transpose(-1, -2)).clamp_min(0.0)          # (..., N, M)
    return sq.min(dim=-1).values.mean(-1) + sq.min(dim=-2).values.mean(-1)


def masked_chamfer_distance(recon: Tensor, points: Tensor, mask: Tensor) -> Tensor:
    """``chamfer_distance`` between each decoded cloud and only the points of its target that ``mask`` keeps (the
    object's, say: an object-only reconstruction target inside a cloud of hand and object). (B, M, 3), (B, N, 3),
    (B, N) bool -> (B,); NaN for a cloud whose mask keeps no point (the caller drops it)."""
    sq = (recon.pow(2).sum(-1, keepdim=True) + points.pow(2).sum(-1).unsqueeze(-2)
          - 2.0 * recon @ points.transpose(-1, -2)).clamp_min(0.0)      # (B, M, N)
    keep = mask.unsqueeze(-2)                                            # (B, 1, N)
    to_target = sq.masked_fill(~keep, float("inf")).min(dim=-1).values.mean(-1)           # (B,)
    from_target = (sq.min(dim=-2).values * mask).sum(-1) / mask.sum(-1).clamp_min(1)    # (B,)
    return torch.where(mask.any(-1), to_target + from_target, torch.full_like(to_target, float("nan")))


class GlobalPointDecoder(nn.Module):
    """z (B, d) -> (B, M, 3): an MLP from the code alone (no per-point input)."""

    def __init__(self, dim: int, hidden: int = 256, n_points: int = DEFAULT_DECODED_POINTS):
        super().__init__()
        self.n_points = n_points
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                                 nn.Linear(hidden, 3 * n_points))

    def forward(self, z: Tensor) -> Tensor:
        return self.net(z).unflatten(-1, (self.n_points, 3))
