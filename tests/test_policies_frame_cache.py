"""The frame-feature cache of the point-cloud policies (f^g of the frames still in the n_obs_steps window,
reused at inference) and the prefetch in ``select_action``: the same actions as a policy without the
cache, one new frame encoded per chunk, and a fresh encoding after an encoder weight update."""
from __future__ import annotations

import pytest
import torch

import lerobot_telecatch.plugins  # noqa: F401
from lerobot_telecatch.policies.latency import chunk_inputs, make_policies

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _counting(encoder):
    """Count the frames the encoder is asked to encode."""
    counter = {"frames": 0}
    forward = encoder.forward

    def counted(points, with_recon=False):
        counter["frames"] += points.shape[0]
        return forward(points, with_recon=with_recon)

    encoder.forward = counted
    return counter


def _pair(**cfg):
    torch.manual_seed(0)
    cached = make_policies(down_dims=(32, 64), point_mlp_dims=(32, 256), **cfg)["DP-U3R"]
    plain = make_policies(down_dims=(32, 64), point_mlp_dims=(32, 256), cache_frame_features=False, **cfg)["DP-U3R"]
    plain.load_state_dict(cached.state_dict())
    return cached, plain


def test_frame_cache_online_same_actions_one_frame_per_chunk():
    cached, plain = _pair()
    n_cached, n_plain = _counting(cached.diffusion.pc_encoder), _counting(plain.diffusion.pc_encoder)
    g = torch.Generator().manual_seed(5)
    noise = torch.randn(1, 16, 26, generator=g)
    n_ticks = 3 * cached.config.n_action_steps
    frames = [{k: torch.rand((1, *ft.shape), generator=g) * 2 - 1 for k, ft in cached.config.input_features.items()}
              for _ in range(n_ticks)]
    for pol in (cached, plain):
        pol.eval()
        pol.reset()
    with torch.inference_mode():
        for frame in frames:
            a = cached.select_action(dict(frame), noise=noise)
            b = plain.select_action(dict(frame), noise=noise)
            # float32 round-off only: the cached policy encodes 1300 points per GEMM, the plain one 2600,
            # and MKL's summation order depends on the width (a reused wrong frame would differ by ~0.1)
            torch.testing.assert_close(a, b, rtol=0, atol=2e-5)
    # plain: 2 frames per chunk; cached: the first chunk's duplicated frame once, then the prefetched
    # frame one tick early + the chunk's newest frame (the prefetch after the last chunk included)
    assert n_plain["frames"] == 2 * 3
    assert n_cached["frames"] == 1 + 2 * 2 + 1


def test_frame_cache_offline_reuse_and_weight_change():
    cached, plain = _pair()
    batch = chunk_inputs(cached, seed=3)
    noise = torch.randn(1, 16, 26)
    counter = _counting(cached.diffusion.pc_encoder)
    with torch.inference_mode():
        a1 = cached.predict_action_chunk(batch, noise=noise)
        a2 = cached.predict_action_chunk(batch, noise=noise)  # both frames cached
        ref = plain.predict_action_chunk(batch, noise=noise)
    assert counter["frames"] == 2
    assert torch.equal(a1, a2)
    torch.testing.assert_close(a1, ref, rtol=0, atol=1e-6)
    with torch.no_grad():  # an encoder update invalidates the cache
        for p in (cached.diffusion.pc_encoder.point_mlp.net[0].weight, plain.diffusion.pc_encoder.point_mlp.net[0].weight):
            p.mul_(1.5)
    with torch.inference_mode():
        b1 = cached.predict_action_chunk(batch, noise=noise)
        ref2 = plain.predict_action_chunk(batch, noise=noise)
    assert counter["frames"] == 4
    torch.testing.assert_close(b1, ref2, rtol=0, atol=1e-6)
    assert not torch.allclose(b1, a1)
    cached.train()  # never used in training mode
    with torch.no_grad():
        cached.diffusion._prepare_global_conditioning(batch)
    assert counter["frames"] == 6
