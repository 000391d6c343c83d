"""``cloud_frame=palm``: the point-cloud policies reading their cloud translated to the palm (cloud_frame.py),
checked against metres computed here from the raw batch and the dataset's own statistics."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import lerobot_telecatch.plugins  # noqa: F401  (registers dp_u3r / dp3 as LeRobot's CLIs do)
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot_telecatch.core.keys import OBS_ENV_STATE, OBS_POINT_CLOUD, OBS_STATE
from lerobot_telecatch.policies.cloud_frame import palm_state_index

REPO_ID = "telecatch/policy-test"
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _policy(root, policy_type="dp_u3r", cloud_frame="palm", **overrides):
    meta = LeRobotDatasetMetadata(REPO_ID, root=root)
    cfg = PreTrainedConfig.get_choice_class(policy_type)(device="cpu", cloud_frame=cloud_frame, encoder_points=64,
                                                         **overrides)
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    return policy, pre, post, meta


def _raw_batch(cfg, root, batch_size=3, seed=0) -> dict:
    meta = LeRobotDatasetMetadata(REPO_ID, root=root)
    ds = LeRobotDataset(REPO_ID, root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta))
    loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=True,
                                         generator=torch.Generator().manual_seed(seed))
    return next(iter(loader))


def test_palm_sits_where_the_envs_layouts_put_it():
    assert (palm_state_index(31), palm_state_index(24), palm_state_index(18)) == (13, 6, 0)
    with pytest.raises(ValueError, match=r"environment_state.*size 7"):
        palm_state_index(7)


def test_the_encoder_reads_the_cloud_minus_the_palm_in_the_clouds_units(policy_dataset_root):
    policy, pre, _, meta = _policy(policy_dataset_root)
    raw = _raw_batch(policy.config, policy_dataset_root)
    batch = pre(dict(raw))
    got = policy.diffusion.in_cloud_frame(batch[OBS_POINT_CLOUD], batch[OBS_ENV_STATE])       # (B, T, N, 3)
    lo, hi = (np.asarray(meta.stats[OBS_POINT_CLOUD][k], dtype=np.float64).reshape(3) for k in ("min", "max"))
    cloud_m = raw[OBS_POINT_CLOUD].double().numpy()                                              # (B, T, N, 3)
    palm_m = raw[OBS_ENV_STATE][..., 13:16].double().numpy()                                     # (B, T, 3)
    expected = 2.0 * (cloud_m - palm_m[..., None, :]) / (hi - lo)
    np.testing.assert_allclose(got.double().numpy(), expected, atol=2e-5)


def test_moving_the_hand_and_the_object_together_leaves_the_feature_unchanged(policy_dataset_root):
    """The point of the palm frame: the same object seen from the same hand anywhere in the workspace gives
    the same f^g (the world-frame encoder's changes)."""
    palm, pre, _, _ = _policy(policy_dataset_root)
    world, _, _, _ = _policy(policy_dataset_root, cloud_frame="world")
    raw = _raw_batch(palm.config, policy_dataset_root)
    moved = dict(raw)
    shift = torch.tensor([0.03, -0.02, 0.04])
    moved[OBS_POINT_CLOUD] = raw[OBS_POINT_CLOUD] + shift
    env = raw[OBS_ENV_STATE].clone()
    env[..., 13:16] += shift
    moved[OBS_ENV_STATE] = env
    for policy in (palm, world):
        policy.eval()
    with torch.no_grad():
        a, b = (pre(dict(x)) for x in (raw, moved))
        f_palm = [palm.diffusion.point_features(x[OBS_POINT_CLOUD], x[OBS_ENV_STATE]) for x in (a, b)]
        f_world = [world.diffusion.point_features(x[OBS_POINT_CLOUD]) for x in (a, b)]
    torch.testing.assert_close(f_palm[0], f_palm[1], rtol=0, atol=1e-4)
    assert (f_world[0] - f_world[1]).abs().max() > 1e-3


def test_palm_frame_trains_saves_loads_and_acts(policy_dataset_root, tmp_path):
    policy, pre, post, _ = _policy(policy_dataset_root)
    batch = pre(_raw_batch(policy.config, policy_dataset_root))
    policy.train()
    loss, info = policy.forward(batch)
    assert torch.isfinite(loss) and "loss_recon" in info
    loss.backward()
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    loaded = get_policy_class("dp_u3r").from_pretrained(tmp_path)   # no statistics passed: from the checkpoint
    assert loaded.config.cloud_frame == "palm"
    for name in ("palm_scale", "palm_offset", "cloud_scale", "cloud_offset"):
        assert torch.equal(getattr(loaded.diffusion.palm_frame, name), getattr(policy.diffusion.palm_frame, name))
        assert torch.isfinite(getattr(loaded.diffusion.palm_frame, name)).all()
    # select_action as lerobot-eval feeds it, with the frame cache on and off: the same actions
    frames = _raw_batch(policy.config, policy_dataset_root, batch_size=10, seed=1)
    runs = []
    for cache in (True, False):
        loaded.config.cache_frame_features = cache
        loaded.eval()
        loaded.reset()
        gen = torch.Generator().manual_seed(0)
        acts = []
        for t in range(10):  # two chunks (8 executed steps each)
            obs = {k: v[t:t + 1, -1] for k, v in frames.items() if k.startswith("observation.")}
            noise = torch.randn(1, 16, 26, generator=gen)
            acts.append(post(loaded.select_action(pre(obs), noise=noise)))
        runs.append(torch.cat(acts))
    assert torch.isfinite(runs[0]).all()
    torch.testing.assert_close(runs[0], runs[1], rtol=0, atol=1e-5)


def test_palm_frame_without_its_statistics_or_its_palm_fails_clearly(policy_dataset_root):
    meta = LeRobotDatasetMetadata(REPO_ID, root=policy_dataset_root)
    cfg = PreTrainedConfig.get_choice_class("dp_u3r")(device="cpu", cloud_frame="palm", encoder_points=64)
    cfg.input_features = {k: v for k, v in make_policy(cfg, ds_meta=meta).config.input_features.items()}
    bare = get_policy_class("dp_u3r")(cfg)                                        # no dataset_stats
    batch = make_pre_post_processors(cfg, dataset_stats=meta.stats)[0](_raw_batch(cfg, policy_dataset_root))
    with pytest.raises(RuntimeError, match="statistics were never set"):
        bare.forward(batch)
    with pytest.raises(KeyError, match="environment_state"):
        bare.diffusion.in_cloud_frame(batch[OBS_POINT_CLOUD], None)
    with pytest.raises(ValueError, match=r"cloud_frame='camera'.*\('world', 'palm'\)"):
        PreTrainedConfig.get_choice_class("dp_u3r")(cloud_frame="camera")
    no_env = PreTrainedConfig.get_choice_class("dp3")(device="cpu", cloud_frame="palm")
    no_env.input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(26,)),
                             OBS_POINT_CLOUD: PolicyFeature(type=FeatureType.STATE, shape=(1300, 3))}
    no_env.output_features = {"action": PolicyFeature(type=FeatureType.ACTION, shape=(26,))}
    with pytest.raises(ValueError, match="cloud_frame=palm reads the palm from `observation.environment_state`"):
        no_env.validate_features()


def test_probe_reads_a_palm_encoder_as_the_policy_does(policy_dataset_root):
    """``telecatch probe`` gives a palm-frame encoder each frame's palm alone (in the policy's own state
    layout): the feature equals the policy's with the frame's whole environment state."""
    from lerobot_telecatch.policies.feature_probe import global_features

    policy, pre, _, _ = _policy(policy_dataset_root)
    policy.eval()
    raw = _raw_batch(policy.config, policy_dataset_root, batch_size=5)
    cloud, env = raw[OBS_POINT_CLOUD][:, -1], raw[OBS_ENV_STATE][:, -1]                 # (B, N, 3), (B, 31)
    got = global_features(policy, pre, cloud, batch_size=2, palm=env[:, 13:16].numpy())
    with torch.no_grad():
        batch = pre({OBS_POINT_CLOUD: cloud, OBS_ENV_STATE: env})
        expected = policy.diffusion.point_features(batch[OBS_POINT_CLOUD].unsqueeze(1),
                                                   batch[OBS_ENV_STATE].unsqueeze(1))[:, 0]
    np.testing.assert_allclose(got, expected.double().numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="palm position"):
        global_features(policy, pre, cloud, batch_size=2)
