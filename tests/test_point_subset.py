"""The points the encoder reads (``encoder_points``): a fresh random subset per frame in training, an
evenly strided one at inference, on the pure functions and inside the real policies."""
from __future__ import annotations

import json

import pytest
import torch

import lerobot_telecatch.plugins  # noqa: F401  (registers dp_u3r / dp3)
from lerobot.configs import PreTrainedConfig
from lerobot_telecatch.core.keys import OBS_POINT_CLOUD
from lerobot_telecatch.policies.latency import make_policies
from lerobot_telecatch.policies.point_subset import encoder_view, random_point_indices, strided_point_indices

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_strided_indices_are_the_floor_grid():
    assert strided_point_indices(10, 4).tolist() == [0, 2, 5, 7]     # floor(i * 10 / 4)
    assert strided_point_indices(1300, 256).tolist()[:4] == [0, 5, 10, 15]
    idx = strided_point_indices(1300, 256)
    assert len(set(idx.tolist())) == 256 and int(idx.max()) < 1300
    assert strided_point_indices(7, 7).tolist() == list(range(7))
    for bad in (0, 8):
        with pytest.raises(ValueError, match="n_keep"):
            strided_point_indices(7, bad)


def test_random_indices_are_distinct_and_uniform():
    torch.manual_seed(0)
    idx = random_point_indices(4000, 50, 10)                          # (4000, 10)
    assert idx.shape == (4000, 10)
    assert all(len(set(row)) == 10 for row in idx.tolist())
    counts = torch.bincount(idx.flatten(), minlength=50).double()    # expected 4000 * 10 / 50 = 800 each
    assert counts.min() > 800 - 5 * 800 ** 0.5 and counts.max() < 800 + 5 * 800 ** 0.5


def test_encoder_view_eval_is_the_strided_subset_and_training_picks_rows_of_each_frame():
    torch.manual_seed(1)
    cloud = torch.rand(3, 2, 40, 3)                                   # (B, T, N, 3)
    assert encoder_view(cloud, None, training=True) is cloud
    assert encoder_view(cloud, 40, training=True) is cloud
    torch.testing.assert_close(encoder_view(cloud, 8, training=False), cloud[:, :, [0, 5, 10, 15, 20, 25, 30, 35]])
    view = encoder_view(cloud, 8, training=True)
    assert view.shape == (3, 2, 8, 3)
    chosen = set()
    for b in range(3):
        for t in range(2):
            index_of = {tuple(p): i for i, p in enumerate(cloud[b, t].tolist())}  # random floats: unique
            picked = [index_of.get(tuple(p)) for p in view[b, t].tolist()]
            assert None not in picked and len(set(picked)) == 8          # 8 distinct points of that frame
            chosen.add(frozenset(picked))
    assert len(chosen) > 1                                            # a fresh subset per frame


def _point_cloud_policies(encoder_points):
    pols = make_policies(per_policy={"DP3": {"encoder_points": encoder_points},
                                     "DP-U3R": {"encoder_points": encoder_points}})
    return {k: pols[k] for k in ("DP3", "DP-U3R")}


@pytest.mark.parametrize("name", ["DP3", "DP-U3R"])
def test_policy_encoder_reads_encoder_points_in_training_and_the_strided_ones_at_inference(name):
    policy = _point_cloud_policies(64)[name]
    cfg = policy.config
    seen = []
    policy.diffusion.pc_encoder.register_forward_pre_hook(lambda mod, args, kw: seen.append(args[0].clone()),
                                                          with_kwargs=True)
    g = torch.Generator().manual_seed(0)
    batch = {k: torch.rand((2, cfg.n_obs_steps, *ft.shape), generator=g) * 2 - 1
             for k, ft in cfg.input_features.items()}
    batch["action"] = torch.rand((2, cfg.horizon, 26), generator=g) * 2 - 1
    batch["action_is_pad"] = torch.zeros((2, cfg.horizon), dtype=torch.bool)
    policy.train()
    loss, _ = policy.forward(batch)
    loss.backward()
    assert seen[-1].shape == (2 * cfg.n_obs_steps, 64, 3)            # (B*T, K, 3)
    policy.eval()
    policy.reset()
    frame = {k: v[:1, -1] for k, v in batch.items() if k.startswith("observation.")}
    with torch.no_grad():
        policy.select_action(frame)
    expected = frame[OBS_POINT_CLOUD][:, strided_point_indices(1300, 64)]  # (1, 64, 3)
    torch.testing.assert_close(seen[-1].reshape(-1, 64, 3)[-1], expected[0])


@pytest.mark.parametrize("policy_type", ["dp_u3r", "dp3"])
@pytest.mark.parametrize("bad", [0, 1301])
def test_bad_encoder_points_names_the_field(policy_type, bad):
    with pytest.raises(ValueError, match=r"encoder_points=.*num_points=1300"):
        PreTrainedConfig.get_choice_class(policy_type)(encoder_points=bad)


def test_a_checkpoint_saved_before_the_field_existed_reads_every_point(tmp_path):
    policy = _point_cloud_policies(64)["DP-U3R"]
    policy.config.save_pretrained(tmp_path)
    saved = json.loads((tmp_path / "config.json").read_text())
    assert saved["encoder_points"] == 64
    del saved["encoder_points"]                                       # as written by the earlier code
    (tmp_path / "config.json").write_text(json.dumps(saved))
    assert PreTrainedConfig.from_pretrained(tmp_path).encoder_points is None
