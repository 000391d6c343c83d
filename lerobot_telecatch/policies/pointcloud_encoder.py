"""Point-cloud encoders shared by the ``dp_u3r`` and ``dp3`` policies.

Shapes: B = batch (times observation steps), N = points, C = channels, d = feature dim.

- ``PointMLP``: the shared per-point MLP (Linear -> LayerNorm -> ReLU per layer), (B, N, 3) -> (B, N, C).
- ``U3REncoder`` (DP-U3R, paper Eqs. 6-8): Gaussian perturbation in training mode only, per-point
  features f_i, max-pooled global feature f^g (d = 256), an attention module A({f_i}, f^g) -> z, and a
  reconstruction task: per point from z and f_i (Eq. 8), or the whole cloud from z alone under a Chamfer
  loss (``point_reconstruction.py``). Only f^g conditions the policy (or, with ``projection_dim``, DP3's
  Linear -> LayerNorm head of it).
- ``DP3Encoder`` (DP3 baseline): per-point MLP with LayerNorm, max-pool, projection + LayerNorm; no
  noise, no reconstruction.

Inference (no autograd): both encoders compute only the pooled global feature, through
``PointMLP.max_pooled``: channel-major, each Linear + LayerNorm as one GEMM on [r x; r] with weights folded
from the LayerNorm (its statistics from a small (d+1)-wide GEMM, see ``_folded_layers``), intermediates in reused
per-thread buffers (at batch 1 the (2 x 1300, 256) output is 2.7 MB, and glibc serves every such fresh
allocation by mmap with page faults: ~3 ms on top of a ~1.3 ms encoder, measured here), and the last
ReLU applied after the max-pool. The same feature as ``forward`` + pooling to float32 round-off
(tests/test_policies_fast.py); about 2x faster than the LayerNorm path with cold caches.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from .param_watch import ParameterWatch
from .point_reconstruction import DEFAULT_DECODED_POINTS, RECONSTRUCTIONS, GlobalPointDecoder, chamfer_distance
from .point_subset import gather_points, random_point_indices


class PointMLP(nn.Module):
    """Shared per-point MLP: (B, N, 3) -> (B, N, dims[-1]); each layer Linear -> LayerNorm -> ReLU."""

    # inputs up to this many elements per intermediate use the reused buffers of ``max_pooled``
    buffer_max_elements = 1 << 22

    def __init__(self, in_dim: int, dims: tuple[int, ...]):
        super().__init__()
        layers: list[nn.Module] = []
        for d_in, d_out in zip((in_dim, *dims[:-1]), dims, strict=True):
            layers += [nn.Linear(d_in, d_out), nn.LayerNorm(d_out), nn.ReLU()]
        self.net = nn.Sequential(*layers)
        self._local = threading.local()

    def forward(self, points: Tensor) -> Tensor:
        return self.net(points)

    def __getstate__(self):  # deepcopy / pickle: the per-thread buffers and folded weights are not state
        state = self.__dict__.copy()
        state.pop("_local", None)
        state.pop("_folded", None)
        return state

    def __setstate__(self, state):
        super().__setstate__(state)
        self._local = threading.local()

    # ---- inference path
    def _folded_layers(self) -> list[tuple[Tensor, Tensor, Tensor, float]]:
        """Per layer (Linear W, b -> LayerNorm gamma, beta), from float64 algebra on the weights, in the
        channel-major orientation of ``max_pooled`` (points as columns): ``r_mat`` ((k, d+1),
        |r_mat [x; 1]|^2 = the LayerNorm variance of W x + b), ``w_ext`` ((C, d+1),
        w_ext [r x; r] + beta = LayerNorm(W x + b) for r = 1/sqrt(var + eps)) and beta as (C, 1).
        With Wc = W - mean_c(W), bc = b - mean(b): W x + b - mean = Wc x + bc, so the variance is
        |[Wc bc] [x; 1]|^2 / C = |R [x; 1]|^2 / C for the QR factor R of [Wc bc] (a sum of squares: no
        cancellation), and the normalised, affine output is gamma * r * (Wc x + bc) + beta. Cached;
        recomputed when a parameter changes."""
        cached = self.__dict__.get("_folded")
        if cached is not None and not cached[0].changed():
            return cached[1]
        layers = []
        with torch.no_grad(), torch.inference_mode(False):
            for i in range(0, len(self.net), 3):
                lin, ln = self.net[i], self.net[i + 1]
                if tuple(ln.normalized_shape) != (lin.out_features,):
                    raise ValueError("PointMLP layers normalise over their output features")
                w = lin.weight.detach().double()
                b = lin.bias.detach().double() if lin.bias is not None else w.new_zeros(w.shape[0])
                c = w.shape[0]
                wc, bc = w - w.mean(0, keepdim=True), b - b.mean()
                r = torch.linalg.qr(torch.cat([wc, bc[:, None]], 1), mode="r").R   # (k, d+1)
                gamma = ln.weight.detach().double() if ln.weight is not None else w.new_ones(c)
                beta = ln.bias.detach() if ln.bias is not None else lin.weight.new_zeros(c)
                w_ext = torch.cat([gamma[:, None] * wc, (gamma * bc)[:, None]], 1)     # (C, d+1)
                dtype = lin.weight.dtype
                layers.append(((r / c ** 0.5).to(dtype).contiguous(), w_ext.to(dtype).contiguous(),
                               beta[:, None].clone(), float(ln.eps)))
        watch = ParameterWatch(self.net)
        watch.mark()
        self.__dict__["_folded"] = (watch, layers)
        return layers

    def _buffers_for(self, rows: int, like: Tensor, layers) -> list[Tensor]:
        key = (rows, like.dtype, like.device, tuple(w.shape for _, w, _, _ in layers))  # w: (C, d+1)
        cache = getattr(self._local, "buffers", None)
        if cache is None or cache[0] != key:
            opts = dict(dtype=like.dtype, device=like.device)
            with torch.inference_mode(False):  # normal tensors: writable both in and outside inference mode
                ext = [torch.empty(w.shape[1], rows, **opts) for _, w, _, _ in layers]   # [x; 1] per layer
                tmp = [torch.empty(rm.shape[0], rows, **opts) for rm, _, _, _ in layers]
                rstd = torch.empty(1, rows, **opts)
                out = torch.empty(layers[-1][1].shape[0], rows, **opts)
            cache = self._local.buffers = (key, (ext, tmp, rstd, out))
        return cache[1]

    def max_pooled(self, points: Tensor) -> Tensor:
        """``max_pool_points(self(points))`` without autograd: (B, N, 3) -> (B, C), equal to float32
        round-off. Channel-major (points are columns: the (C, B*N) output is reduced along its contiguous
        axis, ~90 us faster at batch 1 than the point-major layout). Per layer: the LayerNorm statistics
        from a small GEMM (``_folded_layers``), then one GEMM gives the normalised, affine output directly
        (no LayerNorm pass over the (C, B*N) tensor); all intermediates in reused per-thread buffers (at
        batch 1 the last one is 2.7 MB, and glibc serves every such fresh allocation by mmap with page
        faults); the last ReLU after the max-pool (exact: ReLU is monotone, max_i relu(x_i) =
        relu(max_i x_i))."""
        if torch.is_grad_enabled() and (points.requires_grad or any(p.requires_grad for p in self.parameters())):
            return max_pool_points(self(points))
        rows = points.shape[:-1].numel()  # all points of all clouds
        widest = max(self.net[i].out_features + 1 for i in range(0, len(self.net), 3))
        if rows * widest > self.buffer_max_elements:
            return max_pool_points(self(points))
        layers = self._folded_layers()
        ext, tmp, rstd, out = self._buffers_for(rows, points, layers)
        ext[0][:-1].copy_(points.reshape(rows, points.shape[-1]).t())
        for i, (r_mat, w_ext, beta, eps) in enumerate(layers):
            x = ext[i]                                                       # (d+1, R)
            x[-1].fill_(1.0)
            torch.sum(torch.mm(r_mat, x, out=tmp[i]).square_(), dim=0, keepdim=True, out=rstd)
            x.mul_(rstd.add_(eps).rsqrt_())                                  # [r x; r]
            if i + 1 < len(layers):
                torch.addmm(beta, w_ext, x, out=ext[i + 1][:-1]).relu_()
            else:
                torch.addmm(beta, w_ext, x, out=out)                         # (C, R)
        pooled = out.view(out.shape[0], -1, points.shape[-2]).amax(dim=-1)  # (C, B')
        return pooled.t().reshape(*points.shape[:-2], -1).relu_()


def max_pool_points(features: Tensor) -> Tensor:
    """Symmetric pooling over the point axis: (B, N, C) -> (B, C); invariant to point order.
    ``max`` with indices rather than ``amax``: same values, and its backward is one scatter through the
    arg-max indices (``amax``'s backward compares the whole (B, N, C) input with the result; 110 of
    780 ms of a batch-32 training step here)."""
    return features.max(dim=-2).values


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
    global_feature: Tensor          # (B, d) f^g (or its projection): the only part that conditions the model
    recon: Tensor | None = None     # (B, N, 3) p^ (training / with_recon only)
    z: Tensor | None = None         # (B, d)
    recon_index: Tensor | None = None  # (B, M') the points ``recon`` predicts, when a subset; None: all


class U3REncoder(nn.Module):
    """DP-U3R's unsupervised 3D representation encoder."""

    def __init__(self, dims: tuple[int, ...] = (64, 128, 256), noise_std: float = 0.01, n_heads: int = 4,
                 recon_hidden: int = 128, recon_points: int | None = None, reconstruction: str = "per_point",
                 projection_dim: int | None = None):
        super().__init__()
        if reconstruction not in RECONSTRUCTIONS:
            raise ValueError(f"reconstruction={reconstruction!r}; expected one of {RECONSTRUCTIONS}")
        self.noise_std = float(noise_std)
        self.reconstruction = reconstruction
        # per_point: None = every point, else a random subset per cloud (see forward); chamfer: points decoded
        self.recon_points = recon_points
        self.point_mlp = PointMLP(3, dims)
        self.attention = GlobalLocalAttention(dims[-1], n_heads)
        if reconstruction == "chamfer":
            self.recon_head = GlobalPointDecoder(dims[-1], recon_hidden, recon_points or DEFAULT_DECODED_POINTS)
        else:
            self.recon_head = ReconstructionHead(dims[-1], recon_hidden)
        # None (the paper): f^g conditions the policy as it is; an int: Linear -> LayerNorm of f^g to that size
        # conditions it (DP3's head), while the attention and the reconstruction still read f^g itself
        self.projection = (nn.Sequential(nn.Linear(dims[-1], projection_dim), nn.LayerNorm(projection_dim))
                           if projection_dim else None)
        self.feature_dim = projection_dim or dims[-1]

    def conditioning(self, fg: Tensor) -> Tensor:
        """(B, d) f^g -> (B, feature_dim) the feature the diffusion model is conditioned on."""
        return fg if self.projection is None else self.projection(fg)

    def perturb(self, points: Tensor) -> Tensor:
        """p~ = p + xi, xi ~ N(0, sigma^2 I), in training mode only. (B, N, 3) -> (B, N, 3)."""
        if self.training and self.noise_std > 0:
            return points + self.noise_std * torch.randn_like(points)
        return points

    def forward(self, points: Tensor, with_recon: bool = False) -> EncoderOutput:
        if not with_recon:  # inference / f^g only: attention and reconstruction head are training-only
            return EncoderOutput(global_feature=self.conditioning(self.point_mlp.max_pooled(self.perturb(points))))
        f = self.point_mlp(self.perturb(points))  # (B, N, d)
        fg = max_pool_points(f)                   # (B, d)
        z = self.attention(f, fg)                  # (B, d)
        if self.reconstruction == "chamfer":
            return EncoderOutput(global_feature=self.conditioning(fg), recon=self.recon_head(z), z=z)  # from z alone
        n_points = points.shape[-2]
        if self.recon_points is None or self.recon_points >= n_points:
            return EncoderOutput(global_feature=self.conditioning(fg), recon=self.recon_head(f, z), z=z)
        # Eq. 8 as a Monte-Carlo mean over a uniform random subset of M' points per cloud (unbiased for the
        # mean over all M points); f^g, z and the attention still see every point.
        index = random_point_indices(points.shape[0], n_points, self.recon_points, device=points.device)
        recon = self.recon_head(gather_points(f, index), z)             # (B, M', 3)
        return EncoderOutput(global_feature=self.conditioning(fg), recon=recon, z=z, recon_index=index)

    def recon_loss(self, points: Tensor, recon: Tensor, index: Tensor | None = None) -> Tensor:
        """The reconstruction loss per cloud against the clean ``points`` (B, N, 3) the encoder read: Eq. 8 on
        the predicted points (``index``: which, when a subset), or the Chamfer distance. -> (B,)"""
        if self.reconstruction == "chamfer":
            return chamfer_distance(points, recon)
        target = points if index is None else gather_points(points, index)
        return reconstruction_loss(target, recon)


class DP3Encoder(nn.Module):
    """DP3's point encoder: per-point MLP with LayerNorm, max-pool, projection + LayerNorm."""

    def __init__(self, dims: tuple[int, ...] = (64, 128, 256), out_dim: int = 64):
        super().__init__()
        self.point_mlp = PointMLP(3, dims)
        self.projection = nn.Sequential(nn.Linear(dims[-1], out_dim), nn.LayerNorm(out_dim))
        self.feature_dim = out_dim

    def forward(self, points: Tensor, with_recon: bool = False) -> EncoderOutput:
        return EncoderOutput(global_feature=self.projection(self.point_mlp.max_pooled(points)))
