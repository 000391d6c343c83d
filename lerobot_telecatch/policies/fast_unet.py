"""An inference path for LeRobot's 1D diffusion UNet at batch 1 on a CPU.

Measured here (torch 2.11 CPU, one thread): PyTorch routes the UNet's small ``Conv1d`` /
``ConvTranspose1d`` calls (length 4-16, batch 1) to its slow im2col path (``_slow_conv2d_forward``,
~170 us per conv; ~65 % of a UNet call). Written as unfold + one GEMM the same convolution is several
times faster. ``make_fast_unet(unet)`` returns a view of the UNet whose convolutions run that way; it
shares every parameter with the original (no copy: later training updates are seen), and the policy
uses it only for no-grad sampling. Tests check it gives the same actions (to float32 round-off).

The global-conditioning half of every FiLM layer is also computed once per action chunk instead of
once per denoising step (``Linear(Mish([t_emb, g])) = W_t Mish(t_emb) + W_g Mish(g) + b``).
"""
from __future__ import annotations

import copy

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn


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
        b, c, _ = x.shape
        cols = F.pad(x, (p, p)).unfold(2, k, s)                 # (B, C, L', k)
        l_out = cols.shape[2]
        cols = cols.permute(0, 2, 1, 3).reshape(b * l_out, c * k)  # (B*L', C*k)
        w = conv.weight.reshape(conv.out_channels, c * k)       # (O, C*k)
        y = torch.addmm(conv.bias, cols, w.t()) if conv.bias is not None else cols @ w.t()
        return y.view(b, l_out, -1).transpose(1, 2)               # (B, O, L')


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
        up[:, :, ::s] = x                                        # (B, C, (L-1)s+1)
        cols = F.pad(up, (k - 1 - p, k - 1 - p)).unfold(2, k, 1)  # (B, C, L', k)
        l_out = cols.shape[2]
        cols = cols.permute(0, 2, 1, 3).reshape(b * l_out, c * k)
        # weight (C, O, k) -> flipped (O, C, k) -> (O, C*k)
        w = conv.weight.flip(-1).transpose(0, 1).reshape(conv.out_channels, c * k)
        y = torch.addmm(conv.bias, cols, w.t()) if conv.bias is not None else cols @ w.t()
        return y.view(b, l_out, -1).transpose(1, 2)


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


def make_fast_unet(unet: nn.Module) -> nn.Module:
    """A structural copy of ``unet`` sharing its parameters, with GEMM convolutions (inference)."""
    fast = copy.deepcopy(unet)
    _tie_parameters(fast, unet)
    _swap_convs(fast)
    return fast.eval()


class CachedConditioningUnet(nn.Module):
    """Calls a LeRobot ``DiffusionConditionalUnet1d`` (or its fast copy) with the FiLM global-
    conditioning term precomputed once per chunk. Use ``set_global_cond(g)`` then ``forward(x, t)``."""

    def __init__(self, unet: nn.Module):
        super().__init__()
        self.unet = unet
        self._film: dict[nn.Module, Tensor] = {}
        self._t_dim = unet.diffusion_step_encoder[-1].out_features

    def _film_layers(self):
        for m in self.unet.modules():
            if hasattr(m, "cond_encoder"):
                yield m

    def set_global_cond(self, global_cond: Tensor) -> None:
        """Precompute W_g Mish(g) + b of each FiLM layer. (B, G)."""
        mg = F.mish(global_cond)
        self._film = {}
        for block in self._film_layers():
            lin = block.cond_encoder[-1]
            self._film[block] = F.linear(mg, lin.weight[:, self._t_dim:], lin.bias)

    def forward(self, x: Tensor, timestep: Tensor) -> Tensor:
        """(B, T, A), (B,) -> (B, T, A), same as unet(x, timestep, global_cond)."""
        unet = self.unet
        t_mish = F.mish(unet.diffusion_step_encoder(timestep))  # (B, t_dim)
        film = {blk: F.linear(t_mish, blk.cond_encoder[-1].weight[:, : self._t_dim]) + g
                for blk, g in self._film.items()}
        x = x.transpose(1, 2)  # (B, A, T)
        skips = []
        for res1, res2, down in unet.down_modules:
            x = _res_block(res1, x, film[res1])
            x = _res_block(res2, x, film[res2])
            skips.append(x)
            x = down(x)
        for mid in unet.mid_modules:
            x = _res_block(mid, x, film[mid])
        for res1, res2, up in unet.up_modules:
            x = torch.cat((x, skips.pop()), dim=1)
            x = _res_block(res1, x, film[res1])
            x = _res_block(res2, x, film[res2])
            x = up(x)
        return unet.final_conv(x).transpose(1, 2)


def _res_block(block: nn.Module, x: Tensor, cond_embed: Tensor) -> Tensor:
    """DiffusionConditionalResidualBlock1d.forward with the FiLM embedding given. (B, C, T)."""
    out = block.conv1(x)
    cond_embed = cond_embed.unsqueeze(-1)
    if block.use_film_scale_modulation:
        scale = cond_embed[:, : block.out_channels]
        bias = cond_embed[:, block.out_channels:]
        out = scale * out + bias
    else:
        out = out + cond_embed
    out = block.conv2(out)
    return out + block.residual_conv(x)


def fast_sampler(model: nn.Module) -> CachedConditioningUnet:
    """The cached fast UNet of a LeRobot ``DiffusionModel`` (built on first use, not a submodule, so
    the policy's parameters / state_dict are unchanged)."""
    sampler = model.__dict__.get("_telecatch_fast_sampler")
    if sampler is None or sampler.source is not model.unet:
        sampler = CachedConditioningUnet(make_fast_unet(model.unet))
        sampler.source = model.unet
        model.__dict__["_telecatch_fast_sampler"] = sampler
    return sampler


@torch.no_grad()
def fast_conditional_sample(model: nn.Module, batch_size: int, global_cond: Tensor,
                            generator: torch.Generator | None = None, noise: Tensor | None = None) -> Tensor:
    """``DiffusionModel.conditional_sample`` (same prior, scheduler and loop) on the fast UNet.
    (B, G) -> (B, horizon, action_dim)."""
    cfg = model.config
    param = next(iter(model.parameters()))
    sample = noise if noise is not None else torch.randn(
        (batch_size, cfg.horizon, cfg.action_feature.shape[0]), dtype=param.dtype, device=param.device,
        generator=generator)
    unet = fast_sampler(model)
    unet.set_global_cond(global_cond)
    model.noise_scheduler.set_timesteps(model.num_inference_steps)
    for t in model.noise_scheduler.timesteps:
        out = unet(sample, torch.full(sample.shape[:1], t, dtype=torch.long, device=sample.device))
        sample = model.noise_scheduler.step(out, t, sample, generator=generator).prev_sample
    return sample
