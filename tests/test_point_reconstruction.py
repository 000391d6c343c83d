"""DP-U3R's reconstruction tasks: the per-point reading of Eq. 8 and the Chamfer decoder (issue 14)."""
from __future__ import annotations

import pytest
import torch

from lerobot_telecatch.policies.point_reconstruction import chamfer_distance
from lerobot_telecatch.policies.pointcloud_encoder import U3REncoder


def test_chamfer_distance_on_a_hand_computed_pair():
    a = torch.tensor([[[0.0, 0, 0], [1, 0, 0]]])
    b = torch.tensor([[[0.0, 0, 0], [0, 2, 0], [1, 1, 0]]])
    # a -> b: 0 and 1 (mean 0.5); b -> a: 0, 4 and 1 (mean 5/3)
    assert chamfer_distance(a, b).item() == pytest.approx(0.5 + 5 / 3)
    assert chamfer_distance(a, a).item() == pytest.approx(0.0, abs=1e-7)


def test_chamfer_distance_ignores_point_order():
    g = torch.Generator().manual_seed(0)
    a, b = torch.randn(3, 50, 3, generator=g), torch.randn(3, 20, 3, generator=g)
    perm_a, perm_b = torch.randperm(50, generator=g), torch.randperm(20, generator=g)
    torch.testing.assert_close(chamfer_distance(a[:, perm_a], b[:, perm_b]), chamfer_distance(a, b))


def test_chamfer_decoder_reads_only_the_code():
    torch.manual_seed(0)
    enc = U3REncoder(dims=(16, 32), n_heads=4, recon_hidden=32, recon_points=24, reconstruction="chamfer")
    points = torch.rand(2, 100, 3)
    out = enc(points, with_recon=True)
    assert out.recon.shape == (2, 24, 3) and out.recon_index is None
    torch.testing.assert_close(out.recon, enc.recon_head(out.z))           # from z alone
    torch.testing.assert_close(enc.recon_loss(points, out.recon), chamfer_distance(points, out.recon))


def test_chamfer_training_fits_a_shape_the_per_point_head_could_copy():
    """A few steps on two fixed clouds lower the Chamfer loss (the task is learnable from z alone)."""
    torch.manual_seed(0)
    enc = U3REncoder(dims=(16, 64), n_heads=4, recon_hidden=64, recon_points=32, reconstruction="chamfer")
    clouds = torch.stack([torch.rand(64, 3) * torch.tensor([1.0, 0.1, 0.1]),
                          torch.rand(64, 3) * torch.tensor([0.1, 1.0, 0.1])])
    opt = torch.optim.Adam(enc.parameters(), 3e-3)
    first = None
    for _ in range(150):
        loss = enc.recon_loss(clouds, enc(clouds, with_recon=True).recon).mean()
        first = loss.item() if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.2 * first


def test_unknown_reconstruction_is_one_clear_error():
    from lerobot_telecatch.policies.dp_u3r.configuration_dp_u3r import DPU3RConfig

    with pytest.raises(ValueError, match="--policy.reconstruction='copy'.*per_point.*chamfer"):
        DPU3RConfig(reconstruction="copy")
    with pytest.raises(ValueError, match="reconstruction='copy'"):
        U3REncoder(reconstruction="copy")


def test_masked_chamfer_is_the_chamfer_distance_to_the_kept_points_only():
    import torch

    from lerobot_telecatch.policies.point_reconstruction import chamfer_distance, masked_chamfer_distance

    g = torch.Generator().manual_seed(0)
    recon, points = torch.randn(3, 5, 3, generator=g), torch.randn(3, 7, 3, generator=g)
    mask = torch.tensor([[1, 0, 1, 1, 0, 0, 1], [0] * 7, [1] * 7], dtype=torch.bool)
    got = masked_chamfer_distance(recon, points, mask)
    assert torch.isclose(got[0], chamfer_distance(recon[0], points[0][mask[0]]), atol=1e-5)
    assert torch.isnan(got[1])                                        # nothing kept: no target
    assert torch.isclose(got[2], chamfer_distance(recon[2], points[2]), atol=1e-5)
    # by hand: one decoded point at the origin, kept targets at distance 1 and 2 (a far unkept one ignored)
    one = masked_chamfer_distance(torch.zeros(1, 1, 3), torch.tensor([[[1.0, 0, 0], [0, 2.0, 0], [0, 0, 0.1]]]),
                                  torch.tensor([[True, True, False]]))
    assert torch.isclose(one, torch.tensor([1.0 + (1.0 + 4.0) / 2]))
