"""The earlier fast UNet path (before ``lerobot_telecatch.policies.fast_unet.PackedUnet1d``), kept only for
the "previous fast path" column of BENCHMARKS.md's "What one chunk costs" table (``bench_policies.py
--components``): every convolution as pad + unfold + one GEMM, and the FiLM global-conditioning term
``W_g Mish(g) + b`` of each block computed once per chunk. Not used by the package.

    unet = CachedConditioningUnet(make_unfold_gemm_unet(model.unet))
    unet.set_global_cond(g)    # (B, G)
    unet(x, t)                 # (B, T, A), (B,) -> (B, T, A), = model.unet(x, t, global_cond=g)
"""
from __future__ import annotations

import copy

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn


def _gemm_of_columns(cols: Tensor, weight: Tensor, bias: Tensor | None) -> Tensor:
    """(B, C, L', k) im2col columns, (O, C*k) weight, (O,) bias -> (B, O, L')."""
    b, c, l_out, k = cols.shape
    cols = cols.permute(0, 2, 1, 3).reshape(b * l_out, c * k)      # (B*L', C*k)
    y = torch.addmm(bias, cols, weight.t()) if bias is not None else cols @ weight.t()
    return y.view(b, l_out, -1).transpose(1, 2)


class GemmConv1d(nn.Module):
    """``nn.Conv1d`` (groups=1, dilation=1) as pad + unfold + GEMM. (B, C, L) -> (B, O, L')."""

    def __init__(self, conv: nn.Conv1d):
        super().__init__()
        if conv.groups != 1 or conv.dilation != (1,) or conv.padding_mode != "zeros" or isinstance(conv.padding, str):
            raise ValueError("GemmConv1d supports groups=1, dilation=1, integer zero padding")
        self.conv = conv

    def forward(self, x: Tensor) -> Tensor:
        conv = self.conv
        (k,), (s,), (p,) = conv.kernel_size, conv.stride, conv.padding
        cols = F.pad(x, (p, p)).unfold(2, k, s)                       # (B, C, L', k)
        return _gemm_of_columns(cols, conv.weight.reshape(conv.out_channels, -1), conv.bias)


class GemmConvTranspose1d(nn.Module):
    """``nn.ConvTranspose1d`` (groups=1, dilation=1, output_padding=0) as zero-insertion + pad +
    unfold + GEMM with the flipped kernel. (B, C, L) -> (B, O, (L-1)s - 2p + k)."""

    def __init__(self, conv: nn.ConvTranspose1d):
        super().__init__()
        if conv.groups != 1 or conv.dilation != (1,) or conv.output_padding != (0,):
            raise ValueError("GemmConvTranspose1d supports groups=1, dilation=1, output_padding=0")
        self.conv = conv

    def forward(self, x: Tensor) -> Tensor:
        conv = self.conv
        (k,), (s,), (p,) = conv.kernel_size, conv.stride, conv.padding
        b, c, length = x.shape
        up = x.new_zeros(b, c, (length - 1) * s + 1)
        up[:, :, ::s] = x                                              # (B, C, (L-1)s+1)
        cols = F.pad(up, (k - 1 - p, k - 1 - p)).unfold(2, k, 1)       # (B, C, L', k)
        # weight (C, O, k) -> flipped (O, C, k) -> (O, C*k)
        w = conv.weight.flip(-1).transpose(0, 1).reshape(conv.out_channels, -1)
        return _gemm_of_columns(cols, w, conv.bias)


def _tie_parameters(copy_root: nn.Module, original_root: nn.Module) -> None:
    """Make every parameter / buffer of ``copy_root`` the very tensor of ``original_root``."""
    for (_, mc), (_, mo) in zip(copy_root.named_modules(), original_root.named_modules(), strict=True):
        for name in list(mc._parameters):
            mc._parameters[name] = mo._parameters[name]
        for name in list(mc._buffers):
            mc._buffers[name] = mo._buffers[name]


def _swap_convs(module: nn.Module) -> None:
    for name, child in module.named_children():
        if type(child) is nn.Conv1d:
            setattr(module, name, GemmConv1d(child))
        elif type(child) is nn.ConvTranspose1d:
            setattr(module, name, GemmConvTranspose1d(child))
        else:
            _swap_convs(child)


def make_unfold_gemm_unet(unet: nn.Module) -> nn.Module:
    """A structural copy of ``unet`` sharing its parameters, with GEMM convolutions (inference)."""
    fast = copy.deepcopy(unet)
    _tie_parameters(fast, unet)
    _swap_convs(fast)
    return fast.eval()


class CachedConditioningUnet(nn.Module):
    """Calls a LeRobot ``DiffusionConditionalUnet1d`` (or its unfold-GEMM copy) with the FiLM global-
    conditioning term precomputed once per chunk. Use ``set_global_cond(g)`` then ``forward(x, t)``."""

    def __init__(self, unet: nn.Module):
        super().__init__()
        self.unet = unet
        self._film: dict[nn.Module, Tensor] = {}
        self._t_dim = unet.diffusion_step_encoder[-1].out_features

    def set_global_cond(self, global_cond: Tensor) -> None:
        """Precompute W_g Mish(g) + b of each FiLM layer. (B, G)."""
        mg = F.mish(global_cond)
        blocks = [m for m in self.unet.modules() if hasattr(m, "cond_encoder")]
        self._film = {blk: F.linear(mg, blk.cond_encoder[-1].weight[:, self._t_dim:], blk.cond_encoder[-1].bias)
                      for blk in blocks}

    def forward(self, x: Tensor, timestep: Tensor) -> Tensor:
        """(B, T, A), (B,) -> (B, T, A), same as unet(x, timestep, global_cond)."""
        unet = self.unet
        t_mish = F.mish(unet.diffusion_step_encoder(timestep))  # (B, t_dim)
        film = {blk: F.linear(t_mish, blk.cond_encoder[-1].weight[:, : self._t_dim]) + g
                for blk, g in self._film.items()}
        x = x.transpose(1, 2)  # (B, A, T)
        skips = []
        for res1, res2, down in unet.down_modules:
            x = _res_block(res2, _res_block(res1, x, film[res1]), film[res2])
            skips.append(x)
            x = down(x)
        for mid in unet.mid_modules:
            x = _res_block(mid, x, film[mid])
        for res1, res2, up in unet.up_modules:
            x = torch.cat((x, skips.pop()), dim=1)
            x = up(_res_block(res2, _res_block(res1, x, film[res1]), film[res2]))
        return unet.final_conv(x).transpose(1, 2)


def _res_block(block: nn.Module, x: Tensor, cond_embed: Tensor) -> Tensor:
    """DiffusionConditionalResidualBlock1d.forward with the FiLM embedding given. (B, C, T)."""
    out = block.conv1(x)
    cond_embed = cond_embed.unsqueeze(-1)
    if block.use_film_scale_modulation:
        out = cond_embed[:, : block.out_channels] * out + cond_embed[:, block.out_channels:]
    else:
        out = out + cond_embed
    return block.conv2(out) + block.residual_conv(x)
