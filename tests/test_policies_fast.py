"""The no-grad inference paths of the policies give the reference actions.

- ``fast_unet``: packed UNet (convolutions as shift-matrix GEMMs, both orientations), cached FiLM terms,
  the DDIM update with the scheduler's own coefficients; against LeRobot's ``DiffusionConditionalUnet1d``
  and ``DiffusionModel.conditional_sample`` (float32 round-off);
- ``PointMLP.max_pooled`` (LayerNorm folded into the GEMM, reused buffers, ReLU after the pooling) against
  the module's forward + max-pool (float32 round-off);
- whole chunks of DP / DP3 / DP-U3R at the shipped sizes, fast vs stock.
"""
from __future__ import annotations

import threading
from pathlib import Path

import pytest
import torch
from torch import nn

import lerobot_telecatch.plugins  # noqa: F401
from diffusers import DDIMScheduler, DDPMScheduler
from lerobot.policies.diffusion.modeling_diffusion import DiffusionConditionalUnet1d, DiffusionModel
from lerobot_telecatch.policies import fast_unet
from lerobot_telecatch.policies.fast_unet import (
    PackedUnet1d,
    _Conv,
    ddim_plan,
    ddim_step,
    fast_conditional_sample,
    fast_sampler,
    shift_matrix,
)
from lerobot_telecatch.policies.latency import chunk_inputs, make_policies, shipped_policy_fields, use_fast_sampling
from lerobot_telecatch.policies.pointcloud_encoder import DP3Encoder, PointMLP, U3REncoder, max_pool_points

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs" / "policies"
ATOL = 2e-5  # float32 round-off of a 10-step chunk (observed max 1e-5 with random weights)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


# ---------------------------------------------------------------------------------------------------
# Convolutions as GEMMs
# ---------------------------------------------------------------------------------------------------
CONVS = [  # (kind, C, O, k, stride, pad, L)
    ("conv", 26, 32, 5, 1, 2, 16), ("conv", 64, 48, 3, 1, 1, 8), ("conv", 32, 32, 3, 2, 1, 16),
    ("conv", 96, 96, 3, 2, 1, 8), ("conv", 64, 26, 1, 1, 0, 16), ("tconv", 64, 64, 4, 2, 1, 8),
    ("tconv", 32, 32, 4, 2, 1, 4), ("conv", 8, 8, 4, 3, 2, 11), ("tconv", 8, 12, 5, 3, 1, 6),
]


@pytest.mark.parametrize("spec", CONVS, ids=lambda s: "-".join(map(str, s)))
@pytest.mark.parametrize("time_major", [False, True])
@pytest.mark.parametrize("batch", [1, 3])
def test_packed_conv_equals_torch_conv(spec, time_major, batch):
    kind, c, o, k, stride, pad, length = spec
    torch.manual_seed(0)
    conv = (nn.Conv1d(c, o, k, stride, pad) if kind == "conv" else nn.ConvTranspose1d(c, o, k, stride, pad))
    x = torch.randn(batch, c, length)
    packed = _Conv(conv, time_major=time_major)
    with torch.no_grad():
        ref = conv(x)
        for inp in (x, x.transpose(1, 2).contiguous().transpose(1, 2)):  # channel- and time-major storage
            torch.testing.assert_close(packed(inp), ref, rtol=0, atol=1e-5)
        if time_major:
            torch.testing.assert_close(packed.time_major_out(x), ref.transpose(1, 2), rtol=0, atol=1e-5)


def test_shift_matrix_is_an_exact_im2col():
    x = torch.randn(2, 5, 9)
    s, l_out = shift_matrix(9, 3, 2, 1)
    u = (x @ s).view(2, 5, 3, l_out)
    cols = torch.nn.functional.pad(x, (1, 1)).unfold(2, 3, 2)   # (B, C, L', k)
    assert torch.equal(u, cols.permute(0, 1, 3, 2))              # exact: every entry is one input entry


# ---------------------------------------------------------------------------------------------------
# DDIM update
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("prediction_type", ["epsilon", "sample"])
@pytest.mark.parametrize("clip", [True, False])
def test_ddim_step_is_the_schedulers_step(prediction_type, clip):
    sched = DDIMScheduler(num_train_timesteps=100, beta_schedule="squaredcos_cap_v2", clip_sample=clip,
                          prediction_type=prediction_type)
    plan = ddim_plan(sched, 10)
    sched.set_timesteps(10)
    assert [c[0] for c in plan] == sched.timesteps.tolist()
    g = torch.Generator().manual_seed(0)
    sample = torch.randn(2, 16, 26, generator=g)
    for coef, t in zip(plan, sched.timesteps, strict=True):
        out = torch.randn(2, 16, 26, generator=g)
        ref = sched.step(out, t, sample).prev_sample
        mine = ddim_step(coef, out, sample, prediction_type, 1.0 if clip else None)
        assert torch.equal(mine, ref)
        sample = ref


def test_ddim_plan_only_for_plain_ddim():
    assert ddim_plan(DDPMScheduler(num_train_timesteps=100), 10) is None
    assert ddim_plan(DDIMScheduler(num_train_timesteps=100, prediction_type="v_prediction"), 10) is None
    assert ddim_plan(DDIMScheduler(num_train_timesteps=100, thresholding=True), 10) is None


# ---------------------------------------------------------------------------------------------------
# Packed UNet
# ---------------------------------------------------------------------------------------------------
UNETS = [dict(down_dims=(32, 64)), dict(down_dims=(48, 96), kernel_size=3), dict(down_dims=(32, 64, 128)),
         dict(down_dims=(64, 128), n_groups=4, use_film_scale_modulation=False),
         dict(down_dims=(16,), diffusion_step_embed_dim=32)]


def _unet_model(**cfg):
    policy = make_policies(**cfg)["DP-U3R"]
    return policy.diffusion


@pytest.mark.parametrize("cfg", UNETS, ids=lambda c: "-".join(f"{k}={v}" for k, v in c.items()))
@pytest.mark.parametrize("batch", [1, 4])
def test_packed_unet_equals_lerobots(cfg, batch):
    torch.manual_seed(0)
    model = _unet_model(**cfg)
    unet: DiffusionConditionalUnet1d = model.unet
    g_dim = unet.down_modules[0][0].cond_encoder[-1].in_features - model.config.diffusion_step_embed_dim
    packed = PackedUnet1d(unet)
    packed.refresh()
    x, g = torch.randn(batch, 16, 26), torch.randn(batch, g_dim)
    timesteps = torch.tensor([99, 50, 0])
    with torch.no_grad():
        film = packed.film(g, timesteps)
        for i, t in enumerate(timesteps):
            ref = unet(x, torch.full((batch,), int(t)), global_cond=g)
            torch.testing.assert_close(packed(x, film[i]), ref, rtol=0, atol=1e-5)


@pytest.mark.parametrize("scheduler", ["DDIM", "DDPM"])
@pytest.mark.parametrize("batch", [1, 4])
def test_fast_conditional_sample_equals_lerobots_loop(scheduler, batch):
    torch.manual_seed(0)
    model = _unet_model(down_dims=(32, 64), noise_scheduler_type=scheduler)
    g_dim = model.unet.down_modules[0][0].cond_encoder[-1].in_features - model.config.diffusion_step_embed_dim
    g = torch.randn(batch, g_dim)
    noise = torch.randn(batch, 16, 26)
    with torch.no_grad():
        ref = DiffusionModel.conditional_sample(model, batch, global_cond=g, noise=noise,
                                                generator=torch.Generator().manual_seed(3))
        fast = fast_conditional_sample(model, batch, g, noise=noise, generator=torch.Generator().manual_seed(3))
        again = fast_conditional_sample(model, batch, g, noise=noise, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(fast, ref, rtol=0, atol=ATOL)
    assert torch.equal(fast, again)  # deterministic (cached FiLM / plan reused)


def test_packed_unet_follows_weight_updates():
    torch.manual_seed(0)
    model = _unet_model(down_dims=(32, 64))
    g = torch.randn(2, 634)
    noise = torch.randn(2, 16, 26)

    def both():
        with torch.no_grad():
            return (DiffusionModel.conditional_sample(model, 2, global_cond=g, noise=noise),
                    fast_conditional_sample(model, 2, g, noise=noise))

    first = both()
    torch.testing.assert_close(first[1], first[0], rtol=0, atol=ATOL)
    # an optimizer step (in-place update of every parameter)
    opt = torch.optim.SGD(model.unet.parameters(), lr=0.5)
    loss = sum(p.square().sum() for p in model.unet.parameters())
    loss.backward()
    opt.step()
    second = both()
    assert not torch.allclose(second[0], first[0], atol=1e-3)
    torch.testing.assert_close(second[1], second[0], rtol=0, atol=ATOL)
    # load_state_dict of other weights, and a replaced parameter
    other = _unet_model(down_dims=(32, 64))
    model.unet.load_state_dict(other.unet.state_dict())
    third = both()
    torch.testing.assert_close(third[1], third[0], rtol=0, atol=ATOL)
    blk = model.unet.mid_modules[0]
    blk.conv1.block[0].weight = nn.Parameter(blk.conv1.block[0].weight.detach() * 2)
    fourth = both()
    torch.testing.assert_close(fourth[1], fourth[0], rtol=0, atol=ATOL)


class _CountingScheduler:
    """A proxy like DAIM's MixingScheduler: not a DDIMScheduler, so the fast path must call its step."""

    def __init__(self, inner):
        self.inner, self.n_steps = inner, 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def step(self, *args, **kwargs):
        self.n_steps += 1
        return self.inner.step(*args, **kwargs)


def test_fast_path_uses_a_wrapped_schedulers_step():
    torch.manual_seed(0)
    model = _unet_model(down_dims=(32, 64))
    g, noise = torch.randn(1, 634), torch.randn(1, 16, 26)
    with torch.no_grad():
        ref = DiffusionModel.conditional_sample(model, 1, global_cond=g, noise=noise)
        model.noise_scheduler = proxy = _CountingScheduler(model.noise_scheduler)
        fast = fast_conditional_sample(model, 1, g, noise=noise)
    assert proxy.n_steps == 10
    torch.testing.assert_close(fast, ref, rtol=0, atol=ATOL)


def test_daim_mixes_on_the_fast_path_as_on_the_stock_path():
    """With DAIM attached, dp_u3r's packed sampler runs the inner DDIM steps itself and mixes after each
    one (``MixingScheduler.after_step``): same chunk and alpha trace as the scheduler.step path, and the
    diffusers step is not called."""
    from lerobot_telecatch.daim.denoise_hook import (OBJECT_DYNAMICS_KEY, TELEOP_ACTION_KEY, TELEOP_VALID_KEY,
                                                     attach_daim)
    from lerobot_telecatch.daim.schedule import DAIMConfig

    torch.manual_seed(0)
    shipped = shipped_policy_fields(CONFIG_DIR)
    stock = make_policies(per_policy=shipped, fast_inference=False)["DP-U3R"]
    fast = make_policies(per_policy=shipped)["DP-U3R"]
    fast.load_state_dict(stock.state_dict())
    batch = chunk_inputs(fast, batch_size=2, seed=1)
    batch[TELEOP_ACTION_KEY] = torch.rand(2, 26, generator=torch.Generator().manual_seed(3)) * 2 - 1
    batch[TELEOP_VALID_KEY] = torch.ones(2, 1)
    batch[OBJECT_DYNAMICS_KEY] = torch.tensor([[0.0, 0.0, -0.05, 0.0, 0.0, 0.0], [0.0, 0.0, -3.0, 0.0, 0.0, 0.0]])
    noise = torch.randn(2, fast.config.horizon, 26, generator=torch.Generator().manual_seed(2))
    chunks, traces = [], []
    for pol in (stock, fast):
        handle = attach_daim(pol, DAIMConfig(mixer="daim"))
        steps = {"n": 0}
        inner_step = handle.scheduler.inner.step
        handle.scheduler.inner.step = lambda *a, **k: (steps.__setitem__("n", steps["n"] + 1), inner_step(*a, **k))[1]
        with torch.inference_mode():
            chunks.append(pol.predict_action_chunk(dict(batch), noise=noise))
        traces.append(torch.stack(handle.alpha_trace))
        handle.scheduler.inner.step = inner_step
        assert steps["n"] == (10 if pol is stock else 0)
    torch.testing.assert_close(chunks[1], chunks[0], rtol=0, atol=ATOL)
    assert torch.equal(traces[0], traces[1]) and traces[0].shape == (10, 2)
    assert float(traces[0][-1, 0]) > 0.5 > float(traces[0][-1, 1])  # slow object: mixed; fast one: ~policy


def test_time_major_threshold_does_not_change_results(monkeypatch):
    torch.manual_seed(0)
    model = _unet_model(down_dims=(32, 64))
    g, noise = torch.randn(1, 634), torch.randn(1, 16, 26)
    with torch.no_grad():
        outs = []
        for threshold in (0, 48, 10 ** 9):
            monkeypatch.setattr(fast_unet, "TIME_MAJOR_MIN_CHANNELS", threshold)
            model.__dict__.pop("_telecatch_fast_sampler", None)
            outs.append(fast_conditional_sample(model, 1, g, noise=noise))
    for out in outs[1:]:
        torch.testing.assert_close(out, outs[0], rtol=0, atol=ATOL)
    assert isinstance(fast_sampler(model).unet, PackedUnet1d)


# ---------------------------------------------------------------------------------------------------
# Point encoders: inference path
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dims", [(32, 256), (64, 128, 256), (16,), (256, 64)])
@pytest.mark.parametrize("shape", [(1, 1300, 3), (2, 1300, 3), (3, 2, 100, 3)])
@pytest.mark.parametrize("scale", [1.0, 100.0, 1e-3])
def test_max_pooled_equals_the_module_path(dims, shape, scale):
    torch.manual_seed(0)
    mlp = PointMLP(3, dims).eval()
    with torch.no_grad():  # non-trivial LayerNorm affine parameters
        for m in mlp.net:
            if isinstance(m, nn.LayerNorm):
                m.weight.normal_(1.0, 0.5)
                m.bias.normal_(0.0, 0.3)
    pts = (torch.rand(*shape) * 2 - 1) * scale
    ref = max_pool_points(mlp(pts)).detach()
    with torch.inference_mode():  # first use in inference mode
        first = mlp.max_pooled(pts)
    torch.testing.assert_close(first, ref, rtol=1e-5, atol=5e-6)
    with torch.no_grad():  # buffers made in inference mode stay writable outside it; reused
        assert torch.equal(mlp.max_pooled(pts), first)
        assert torch.equal(mlp.max_pooled(pts), first)
    out = mlp.max_pooled(pts)  # autograd on: the module's own path, differentiable
    assert out.requires_grad and torch.equal(out.detach(), ref)


def test_max_pooled_follows_weight_updates():
    torch.manual_seed(0)
    mlp = PointMLP(3, (32, 256)).eval()
    pts = torch.rand(2, 1300, 3)
    with torch.no_grad():
        mlp.max_pooled(pts)
        mlp.net[4].weight.mul_(-2.0)   # LayerNorm gamma, in place
        mlp.net[0].bias.add_(0.5)
        torch.testing.assert_close(mlp.max_pooled(pts), max_pool_points(mlp(pts)), rtol=1e-5, atol=5e-6)
    mlp.load_state_dict(PointMLP(3, (32, 256)).state_dict())
    with torch.no_grad():
        torch.testing.assert_close(mlp.max_pooled(pts), max_pool_points(mlp(pts)), rtol=1e-5, atol=5e-6)


def test_max_pooled_large_batch_and_threads():
    torch.manual_seed(0)
    mlp = PointMLP(3, (32, 256)).eval()
    big = torch.rand(64, 1300, 3)  # above buffer_max_elements: plain path
    with torch.no_grad():
        assert torch.equal(mlp.max_pooled(big), max_pool_points(mlp(big)))  # the module path itself
    clouds = [torch.rand(2, 1300, 3) for _ in range(4)]
    refs = [max_pool_points(mlp(c)).detach() for c in clouds]
    results = {}

    def work(i):
        with torch.no_grad():
            for _ in range(5):
                results[i] = mlp.max_pooled(clouds[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i, ref in enumerate(refs):
        torch.testing.assert_close(results[i], ref, rtol=1e-5, atol=5e-6)


@pytest.mark.parametrize("encoder_cls", [U3REncoder, DP3Encoder])
def test_encoders_inference_feature_equals_training_path(encoder_cls):
    torch.manual_seed(0)
    enc = encoder_cls(dims=(32, 256)).eval()
    pts = torch.rand(2, 1300, 3) * 2 - 1
    with torch.no_grad():
        fast = enc(pts).global_feature
    slow = enc(pts).global_feature.detach()  # autograd on: the module path
    torch.testing.assert_close(fast, slow, rtol=1e-5, atol=5e-6)
    if encoder_cls is U3REncoder:
        with torch.no_grad():  # the training-time feature (module path, with the reconstruction)
            assert torch.equal(enc(pts, with_recon=True).global_feature, slow)


# ---------------------------------------------------------------------------------------------------
# Whole chunks at the shipped sizes
# ---------------------------------------------------------------------------------------------------
def test_shipped_configs_share_one_unet_and_match_the_dataclass_defaults():
    from lerobot_telecatch.policies.dp3.configuration_dp3 import DP3Config
    from lerobot_telecatch.policies.dp_u3r.configuration_dp_u3r import DPU3RConfig
    from lerobot_telecatch.policies.latency import SHARED_FIELDS

    shipped = shipped_policy_fields(CONFIG_DIR)
    for field in SHARED_FIELDS:
        if field in shipped["DP-U3R"]:
            assert shipped["DP"][field] == shipped["DP3"][field] == shipped["DP-U3R"][field], field
    u3r, dp3 = DPU3RConfig(), DP3Config()
    for field in ("down_dims", "kernel_size", "n_groups", "diffusion_step_embed_dim", "point_mlp_dims"):
        default = getattr(u3r, field)
        assert shipped["DP-U3R"][field] == (tuple(default) if isinstance(default, list) else default), field
        assert getattr(dp3, field) == getattr(u3r, field), field
        assert shipped["DP3"][field] == shipped["DP-U3R"][field], field
    assert u3r.point_mlp_dims[-1] == 256  # the paper's global feature size


@pytest.mark.parametrize("batch", [1, 2])
def test_shipped_policies_fast_chunk_equals_stock(batch):
    torch.manual_seed(0)
    shipped = shipped_policy_fields(CONFIG_DIR)
    stock = make_policies(per_policy=shipped, fast_inference=False)
    fast = make_policies(per_policy=shipped)
    for name, pol in fast.items():
        pol.load_state_dict(stock[name].state_dict())
        if name == "DP":
            use_fast_sampling(pol)
        batch_in = chunk_inputs(pol, batch_size=batch, seed=1)
        noise = torch.randn(batch, pol.config.horizon, 26, generator=torch.Generator().manual_seed(2))
        with torch.inference_mode():
            a = stock[name].predict_action_chunk(batch_in, noise=noise)
            b = pol.predict_action_chunk(batch_in, noise=noise)
        assert a.shape == (batch, pol.config.n_action_steps, 26)
        torch.testing.assert_close(b, a, rtol=0, atol=ATOL, msg=name)
