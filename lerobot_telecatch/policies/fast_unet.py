"""The no-grad inference path of LeRobot's 1D diffusion UNet at batch 1 on a CPU.

Measured here (torch 2.11 CPU, one thread): at batch 1 and horizon 16 the UNet's tensors are tiny, so a
sampling loop is dominated by per-operator cost (PyTorch's slow im2col ``Conv1d`` / ``ConvTranspose1d``
path, ~170 us per conv, then the dispatch of several hundred small operators per denoising step), and
by GEMM shapes MKL handles badly (an (O, C*k) @ (C*k, 8) product is 2-4x slower than its transpose).
``PackedUnet1d`` (used by ``fast_conditional_sample``, the policies' no-grad sampling path) is the same
UNet, weights viewed or packed once (re-packed automatically when a parameter is modified in place,
re-assigned or moved), run with ~12 operators per residual block:
* every convolution is two GEMMs: an exact im2col as a product with a constant 0/1 shift matrix
  (``shift_matrix``: each entry is one input entry or 0; zero padding, stride and the transposed
  convolution are all encoded in it), then one ``addmm`` / ``baddbmm`` with the packed weight and the
  bias; layers with >= ``TIME_MAJOR_MIN_CHANNELS`` outputs run in the fast time-major orientation;
* the FiLM embedding ``Linear(Mish([t_emb, g]))`` of every block is split as
  ``W_t Mish(t_emb) + W_g Mish(g) + b``: the time part for all DDIM timesteps is computed once and
  cached with the weights, the observation part once per chunk, both for all blocks in one GEMM;
* the DDIM update uses the scheduler's own coefficients (``ddim_plan``: the same 0-dim tensors and
  operations as ``DDIMScheduler.step``, bit-identical), other schedulers (DDPM, DAIM's mixing proxy)
  their own ``step``.
It gives LeRobot's actions to float32 round-off (tests/test_policies_fast.py). ``torch.compile``
(inductor, CPU) was measured too: the stock UNet took 87 s to compile here and was still 1.7x slower
per call than this path; compiling this path took 241 s and gained nothing. (The earlier unfold + GEMM
path, kept for BENCHMARKS.md's before / after figure, is ``bench/unfold_gemm_unet.py``.)
"""
from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812
from torch import Tensor, nn

from .param_watch import ParameterWatch


def shift_matrix(l_in: int, k: int, stride: int, pad: int, transposed: bool = False,
                 dtype=torch.float32, device=None) -> tuple[Tensor, int]:
    """The 0/1 matrix S (l_in, k * l_out) with ``(x @ S).view(B, C * k, l_out)`` = the im2col columns of a
    1D convolution of x (B, C, l_in): column (c, j, l) holds x[c, i] for the input index i that tap j of
    output l reads (0 where that is padding). Conv1d: i = l*stride + j - pad; ConvTranspose1d: i*stride
    - pad + j = l. Returns (S, l_out)."""
    if transposed:
        l_out = (l_in - 1) * stride - 2 * pad + k
    else:
        l_out = (l_in + 2 * pad - k) // stride + 1
    s = torch.zeros(l_in, k * l_out, dtype=dtype, device=device)
    for j in range(k):
        for out in range(l_out):
            if transposed:
                num = out + pad - j
                i = num // stride if num % stride == 0 else -1
            else:
                i = out * stride + j - pad
            if 0 <= i < l_in:
                s[i, j * l_out + out] = 1.0
    return s, l_out


def time_major_shift(s: Tensor, k: int) -> Tensor:
    """``shift_matrix`` reordered for time-major operands: S2 (l_out * k, l_in) with
    ``(S2 @ x^T).view(l_out, k * C)`` = the transposed im2col columns (row l, column j*C + c) of x (C, l_in)."""
    l_in = s.shape[0]
    return s.view(l_in, k, -1).permute(2, 1, 0).reshape(-1, l_in).contiguous()


TIME_MAJOR_MIN_CHANNELS = 48  # convolutions with at least this many output channels run time-major


class _Conv:
    """A packed convolution (B, C, L) -> (B, O, L'), as two GEMMs (see ``shift_matrix``).

    Two orientations, chosen once per convolution from its shape (measured here with MKL at batch 1:
    the (L', C*k) @ (C*k, O) product is 2-4x faster than (O, C*k) @ (C*k, L') once O >= 64, slower for
    narrow layers): channel-major ``baddbmm(b, W, (x @ S).view(B, C*k, L'))`` giving (B, O, L')
    contiguous, or time-major ``addmm(b, (S2 @ x^T).view(B*L', C*k), Wp)`` giving (B, L', O) (returned as
    its (B, O, L') transposed view). Inputs may have either layout."""

    __slots__ = ("w", "wp", "b", "b_row", "s", "ck", "k", "stride", "pad", "transposed", "out_channels",
                 "time_major")

    def __init__(self, conv: nn.Module, time_major: bool | None = None):
        transposed = type(conv) is nn.ConvTranspose1d
        if conv.groups != 1 or conv.dilation != (1,) or isinstance(conv.padding, str) or (
                conv.padding_mode != "zeros") or (transposed and conv.output_padding != (0,)):
            raise ValueError(f"packed convolution supports groups=1, dilation=1, zero padding; got {conv}")
        (k,), (stride,), (pad,) = conv.kernel_size, conv.stride, conv.padding
        w = conv.weight.detach()
        if transposed:  # (C, O, k) -> (O, C, k): the taps are encoded in S, no flip
            w = w.permute(1, 0, 2)
        o, c, _ = w.shape
        self.out_channels, self.k, self.stride, self.pad, self.transposed = o, k, stride, pad, transposed
        self.ck = c * k
        self.time_major = o >= TIME_MAJOR_MIN_CHANNELS if time_major is None else time_major
        bias = conv.bias.detach() if conv.bias is not None else w.new_zeros(o)
        self.b, self.b_row = bias.view(-1, 1), bias
        if self.time_major:
            self.w = None
            self.wp = w.permute(2, 1, 0).reshape(self.ck, o)        # Wp[j*C + c, o] = w[o, c, j]
        else:
            self.w = w.reshape(1, o, self.ck)                       # (1, O, C*k), a view when contiguous
            self.wp = None
        self.s: dict[int, Tensor] = {}

    def is_pointwise(self) -> bool:
        return self.k == 1 and self.stride == 1 and self.pad == 0

    def shift(self, l_in: int) -> Tensor:
        s = self.s.get(l_in)
        if s is None:
            ref = self.w if self.w is not None else self.wp
            s = shift_matrix(l_in, self.k, self.stride, self.pad, self.transposed, ref.dtype, ref.device)[0]
            s = self.s[l_in] = time_major_shift(s, self.k) if self.time_major else s
        return s

    def time_major_out(self, x: Tensor) -> Tensor:
        """(B, C, L) any layout -> (B, L', O) contiguous (time-major orientation only)."""
        xt = x.transpose(1, 2)                                       # (B, L, C)
        u = xt if self.is_pointwise() else torch.matmul(self.shift(x.shape[-1]), xt)  # (B, L'*k, C)
        return torch.addmm(self.b_row, u.reshape(-1, self.ck), self.wp).view(x.shape[0], -1, self.out_channels)

    def __call__(self, x: Tensor) -> Tensor:
        """(B, C, L) any layout -> (B, O, L')."""
        if self.time_major:
            return self.time_major_out(x).transpose(1, 2)
        w = self.w if x.shape[0] == 1 else self.w.expand(x.shape[0], -1, -1)
        if self.is_pointwise():
            return torch.baddbmm(self.b, w, x)
        u = torch.matmul(x, self.shift(x.shape[-1]))
        return torch.baddbmm(self.b, w, u.view(x.shape[0], self.ck, -1))


class _Block:
    """A packed ``DiffusionConv1dBlock`` (conv -> GroupNorm -> Mish)."""

    __slots__ = ("conv", "groups", "gamma", "beta", "eps")

    def __init__(self, block: nn.Module):
        conv, gn, _ = block.block
        self.conv = _Conv(conv)
        self.groups, self.eps = gn.num_groups, gn.eps
        self.gamma, self.beta = gn.weight.detach(), gn.bias.detach()

    def __call__(self, x: Tensor) -> Tensor:
        return _mish_(torch.group_norm(self.conv(x), self.groups, self.gamma, self.beta, self.eps, False))


_mish_ = torch._C._nn.mish_


class _ResBlock:
    __slots__ = ("conv1", "conv2", "residual", "film_scale")

    def __init__(self, block: nn.Module):
        self.conv1, self.conv2 = _Block(block.conv1), _Block(block.conv2)
        self.residual = None if isinstance(block.residual_conv, nn.Identity) else _Conv(block.residual_conv)
        self.film_scale = block.use_film_scale_modulation

    def __call__(self, x: Tensor, film) -> Tensor:
        """(B, C, L), iterator over the (B, O, 1) FiLM parts -> (B, O, L)."""
        h = self.conv1(x)
        if self.film_scale:
            scale = next(film)
            h = torch.addcmul(next(film), scale, h)  # scale * h + bias
        else:
            h = h + next(film)
        h = self.conv2(h)
        return h.add_(x if self.residual is None else self.residual(x))


class PackedUnet1d:
    """A ``DiffusionConditionalUnet1d`` packed for no-grad sampling (see the module docstring). Not a
    ``nn.Module``: it holds views / packed copies of the UNet's weights and re-packs itself when any UNet
    parameter is replaced or modified in place (``Tensor._version``), so training updates are seen."""

    def __init__(self, unet: nn.Module):
        self.unet = unet
        self._watch = ParameterWatch(unet)
        self._t_cache: dict = {}

    # ---- packing
    def _pack(self) -> None:
        unet = self.unet
        with torch.no_grad():
            self.down = [([_ResBlock(r1), _ResBlock(r2)], None if isinstance(d, nn.Identity) else _Conv(d))
                         for r1, r2, d in unet.down_modules]
            self.mid = [_ResBlock(m) for m in unet.mid_modules]
            self.up = [([_ResBlock(r1), _ResBlock(r2)], None if isinstance(u, nn.Identity) else _Conv(u))
                       for r1, r2, u in unet.up_modules]
            self.final_block = _Block(unet.final_conv[0])
            self.final_conv = _Conv(unet.final_conv[1], time_major=True)  # (B, T, A) out: the sample layout
            film_blocks = [b for r1, r2, _ in unet.down_modules for b in (r1, r2)] + list(unet.mid_modules) + [
                b for r1, r2, _ in unet.up_modules for b in (r1, r2)]
            t_dim = unet.diffusion_step_encoder[-1].out_features
            lins = [b.cond_encoder[-1] for b in film_blocks]
            self.t_dim = t_dim
            self.w_t = torch.cat([lin.weight[:, :t_dim] for lin in lins]).contiguous()  # (F, t_dim)
            self.w_g = torch.cat([lin.weight[:, t_dim:] for lin in lins]).contiguous()  # (F, G)
            self.b_film = torch.cat([lin.bias for lin in lins])                          # (F,)
            # FiLM parts in execution order: (scale, bias) per block, or the bias only
            self.film_sizes = [n for b in film_blocks for n in (
                (b.out_channels, b.out_channels) if b.use_film_scale_modulation else (b.out_channels,))]
        self._t_cache = {}

    def refresh(self) -> None:
        """Re-pack if a UNet parameter was modified in place (its version counter moved), re-assigned
        (``module.weight = ...``) or moved (``.data`` / device) since the last pack."""
        if self._watch.changed():
            self._pack()
            self._watch.mark()

    # ---- FiLM conditioning
    def time_film(self, timesteps: Tensor) -> Tensor:
        """W_t Mish(t_emb(t)) of every block for each timestep: (n,) -> (n, F). Cached per weights."""
        key = tuple(timesteps.tolist())
        out = self._t_cache.get(key)
        if out is None:
            with torch.no_grad():
                t_emb = self.unet.diffusion_step_encoder(timesteps.to(self.w_t.device, torch.long))
                out = self._t_cache[key] = F.linear(F.mish(t_emb), self.w_t)
        return out

    def film(self, global_cond: Tensor, timesteps: Tensor) -> Tensor:
        """All FiLM embeddings of one chunk: (B, G), (n,) -> (n, B, F, 1)."""
        g_part = torch.addmm(self.b_film, F.mish(global_cond), self.w_g.t())              # (B, F)
        return (self.time_film(timesteps).unsqueeze(1) + g_part).unsqueeze(-1)

    # ---- one UNet evaluation
    def forward(self, sample: Tensor, film: Tensor) -> Tensor:
        """(B, T, A) sample, (B, F, 1) FiLM embeddings of this timestep -> (B, T, A) model output
        = ``unet(sample, t, global_cond)``."""
        parts = iter(film.split(self.film_sizes, dim=1))
        x = sample.transpose(1, 2)  # (B, A, T) view
        skips = []
        for blocks, down in self.down:
            for blk in blocks:
                x = blk(x, parts)
            skips.append(x)
            if down is not None:
                x = down(x)
        for blk in self.mid:
            x = blk(x, parts)
        for blocks, up in self.up:
            x = torch.cat((x, skips.pop()), dim=1)
            for blk in blocks:
                x = blk(x, parts)
            if up is not None:
                x = up(x)
        return self.final_conv.time_major_out(self.final_block(x))

    __call__ = forward


def ddim_plan(scheduler, num_inference_steps: int):
    """The coefficients ``DDIMScheduler.step`` uses at each timestep (eta = 0), as the same 0-dim tensors:
    [(t, sqrt(1 - a_t), sqrt(a_t), sqrt(a_prev), sqrt(1 - a_prev))]. None unless ``scheduler`` is a
    diffusers DDIMScheduler configured for which ``ddim_step`` is exact (epsilon / sample prediction,
    no thresholding)."""
    from diffusers import DDIMScheduler

    cfg = scheduler.config
    if type(scheduler) is not DDIMScheduler or cfg.thresholding or cfg.prediction_type not in ("epsilon", "sample"):
        return None
    scheduler.set_timesteps(num_inference_steps)
    plan = []
    for t in scheduler.timesteps.tolist():
        prev = t - cfg.num_train_timesteps // scheduler.num_inference_steps
        a_t = scheduler.alphas_cumprod[t]
        a_prev = scheduler.alphas_cumprod[prev] if prev >= 0 else scheduler.final_alpha_cumprod
        beta_t = 1 - a_t
        std_dev_t = 0.0 * scheduler._get_variance(t, prev) ** 0.5
        plan.append((t, beta_t ** 0.5, a_t ** 0.5, a_prev ** 0.5, (1 - a_prev - std_dev_t ** 2) ** 0.5))
    return plan


def ddim_step(coef, model_output: Tensor, sample: Tensor, prediction_type: str, clip_range: float | None) -> Tensor:
    """``DDIMScheduler.step(model_output, t, sample).prev_sample`` (eta = 0) with ``ddim_plan`` coefficients:
    the same operations in the same order."""
    _, sqrt_beta, sqrt_a, sqrt_a_prev, dir_coef = coef
    if prediction_type == "epsilon":
        x0 = (sample - sqrt_beta * model_output) / sqrt_a
        eps = model_output
    else:  # "sample"
        x0 = model_output
        eps = (sample - sqrt_a * x0) / sqrt_beta
    if clip_range is not None:
        x0 = x0.clamp(-clip_range, clip_range)
    return sqrt_a_prev * x0 + dir_coef * eps


class PackedSampler:
    """The cached no-grad sampler of a LeRobot ``DiffusionModel``: packed UNet + DDIM plan."""

    def __init__(self, model: nn.Module):
        self.source = model.unet
        self.unet = PackedUnet1d(model.unet)
        self._plan_key = None
        self.plan = None
        self.plan_timesteps = None

    def ddim(self, scheduler, n_steps: int):
        """``ddim_plan`` of this scheduler, cached (None: use the scheduler's own ``step``)."""
        key = self._plan_key
        if key is None or key[0] is not scheduler or key[1] != n_steps:
            self.plan = ddim_plan(scheduler, n_steps)
            self.plan_timesteps = None if self.plan is None else torch.tensor([c[0] for c in self.plan])
            self._plan_key = (scheduler, n_steps)
        return self.plan


def fast_sampler(model: nn.Module) -> PackedSampler:
    """The cached packed sampler of a LeRobot ``DiffusionModel`` (built on first use, not a submodule, so
    the policy's parameters / state_dict are unchanged)."""
    sampler = model.__dict__.get("_telecatch_fast_sampler")
    if sampler is None or sampler.source is not model.unet:
        sampler = PackedSampler(model)
        model.__dict__["_telecatch_fast_sampler"] = sampler
    return sampler


@torch.no_grad()
def fast_conditional_sample(model: nn.Module, batch_size: int, global_cond: Tensor,
                            generator: torch.Generator | None = None, noise: Tensor | None = None) -> Tensor:
    """``DiffusionModel.conditional_sample`` (same prior, scheduler and loop) on the packed UNet.
    (B, G) -> (B, horizon, action_dim). Same actions to float32 round-off."""
    cfg = model.config
    param = next(iter(model.parameters()))
    sample = noise if noise is not None else torch.randn(
        (batch_size, cfg.horizon, cfg.action_feature.shape[0]), dtype=param.dtype, device=param.device,
        generator=generator)
    sampler = fast_sampler(model)
    unet = sampler.unet
    unet.refresh()
    scheduler = model.noise_scheduler
    # a proxy that only post-processes each step's output (DAIM's MixingScheduler) says so with
    # ``after_step`` and exposes the scheduler it wraps as ``inner``: the plan is then the inner one's.
    # Any other wrapper keeps its own ``step`` (no plan: it is not a DDIMScheduler).
    after_step = getattr(scheduler, "after_step", None)
    inner = scheduler.inner if after_step is not None else scheduler
    plan = sampler.ddim(inner, model.num_inference_steps)
    if plan is None or after_step is not None:
        scheduler.set_timesteps(model.num_inference_steps)  # (the proxy's own per-chunk bookkeeping)
    timesteps = scheduler.timesteps if plan is None else sampler.plan_timesteps
    film = unet.film(global_cond, timesteps)               # (n, B, F, 1)
    if plan is not None:
        clip = inner.config.clip_sample_range if inner.config.clip_sample else None
        pred_type = inner.config.prediction_type
        for i, coef in enumerate(plan):
            sample = ddim_step(coef, unet(sample, film[i]), sample, pred_type, clip)
            if after_step is not None:
                sample = after_step(sample)
        return sample
    for i, t in enumerate(timesteps):  # other schedulers (DDPM): their own step
        sample = scheduler.step(unet(sample, film[i]), t, sample, generator=generator).prev_sample
    return sample
