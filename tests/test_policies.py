"""dp_u3r / dp3 policies, their encoders, processors and the fast dataset reader (LeRobot's own policy
test pattern: save/load round trip bit-exact, processor round trip, forward + select_action on real
batches of a real dataset written from the real env)."""
from __future__ import annotations

import pytest
import torch

import lerobot_telecatch.plugins  # noqa: F401  (registers dp_u3r / dp3 as LeRobot's CLIs do)
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset, LeRobotDatasetMetadata
from lerobot.policies.diffusion.modeling_diffusion import DiffusionModel
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot_telecatch.core.keys import ACTION, OBS_ENV_STATE, OBS_POINT_CLOUD, OBS_STATE
from lerobot_telecatch.policies import fast_dataset
from lerobot_telecatch.policies.fast_unet import fast_conditional_sample
from lerobot_telecatch.policies.pointcloud_diffusion import check_point_cloud
from lerobot_telecatch.policies.pointcloud_encoder import DP3Encoder, U3REncoder, reconstruction_loss
from lerobot_telecatch.policies.processor_pointcloud import PointCloudProcessorStep
from policy_fixtures import assert_items_equal

REPO_ID = "telecatch/policy-test"
POLICY_TYPES = ["dp_u3r", "dp3"]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _meta(root) -> LeRobotDatasetMetadata:
    return LeRobotDatasetMetadata(REPO_ID, root=root)


def _policy_and_processors(policy_type, root, **overrides):
    meta = _meta(root)
    cfg = PreTrainedConfig.get_choice_class(policy_type)(device="cpu", **overrides)
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    return policy, pre, post


def _batch(cfg, root, batch_size=4, seed=0, episodes=None) -> dict:
    meta = _meta(root)
    ds = LeRobotDataset(REPO_ID, root=root, episodes=episodes,
                        delta_timestamps=resolve_delta_timestamps(cfg, meta))
    gen = torch.Generator().manual_seed(seed)
    loader = torch.utils.data.DataLoader(ds, batch_size=batch_size, shuffle=True, generator=gen)
    return next(iter(loader))


# ---------------------------------------------------------------------------------------------------
# Encoders
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("encoder_cls", [U3REncoder, DP3Encoder])
def test_global_feature_invariant_to_point_order(encoder_cls):
    torch.manual_seed(0)
    enc = encoder_cls().eval()
    points = torch.rand(2, 1300, 3) * 2 - 1
    perm = torch.randperm(1300)
    with torch.no_grad():
        a = enc(points).global_feature
        b = enc(points[:, perm]).global_feature
    assert a.shape == (2, enc.feature_dim)
    torch.testing.assert_close(a, b, rtol=0, atol=1e-6)


def test_u3r_global_feature_is_256_and_recon_shape():
    enc = U3REncoder().eval()
    out = enc(torch.rand(3, 1300, 3), with_recon=True)
    assert out.global_feature.shape == (3, 256) and out.z.shape == (3, 256) and out.recon.shape == (3, 1300, 3)


def test_u3r_global_projection_conditions_on_dp3s_head_of_fg():
    """``projection_dim``: the policy is conditioned on LayerNorm(Linear(f^g)), computed here from f^g itself;
    the fast f^g-only path (inference) and the training path agree; attention and reconstruction keep f^g."""
    torch.manual_seed(0)
    enc = U3REncoder(projection_dim=64).eval()
    points = torch.rand(3, 1300, 3)
    with torch.no_grad():
        out = enc(points, with_recon=True)
        fast = enc(points).global_feature
        fg = enc.point_mlp(points).max(dim=1).values                                     # (3, 256)
        lin, norm = enc.projection
        expected = torch.nn.functional.layer_norm(fg @ lin.weight.T + lin.bias, (64,), norm.weight, norm.bias)
    assert enc.feature_dim == 64 and out.global_feature.shape == (3, 64) and out.z.shape == (3, 256)
    torch.testing.assert_close(out.global_feature, expected, rtol=0, atol=1e-5)
    torch.testing.assert_close(fast, expected, rtol=0, atol=1e-4)
    with pytest.raises(ValueError, match="global_projection=0"):
        PreTrainedConfig.get_choice_class("dp_u3r")(global_projection=0)


def test_noise_only_in_training_mode():
    torch.manual_seed(0)
    enc = U3REncoder(noise_std=0.05)
    points = torch.rand(2, 1300, 3)
    enc.eval()
    assert torch.equal(enc.perturb(points), points)
    with torch.no_grad():
        assert torch.equal(enc(points).global_feature, enc(points).global_feature)
    enc.train()
    noisy = enc.perturb(points)
    assert not torch.equal(noisy, points)
    assert abs(float((noisy - points).std()) - 0.05) < 0.005
    dp3 = DP3Encoder().train()  # DP3: no perturbation even in training mode
    with torch.no_grad():
        assert torch.equal(dp3(points).global_feature, dp3(points).global_feature)


def test_reconstruction_loss_is_eq8_on_hand_computed_example():
    p = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]])      # (1, 2, 3)
    p_hat = torch.tensor([[[1.0, 0.0, 0.0], [1.0, 1.0, 3.0]]])
    # ||p1 - p^1||^2 = 1, ||p2 - p^2||^2 = 4; (1 + 4) / 2 = 2.5
    assert reconstruction_loss(p, p_hat).item() == pytest.approx(2.5)


def test_recon_subset_predicts_the_sampled_points_and_estimates_eq8_without_bias():
    torch.manual_seed(0)
    enc = U3REncoder(recon_points=64).train()
    points = torch.rand(4, 1300, 3)
    out = enc(points, with_recon=True)
    assert out.recon.shape == (4, 64, 3) and out.recon_index.shape == (4, 64)
    assert all(len(set(row.tolist())) == 64 for row in out.recon_index)  # distinct points per cloud
    # the head's prediction for the sampled points equals what it predicts for them with all points
    full = U3REncoder(recon_points=None)
    full.load_state_dict(enc.state_dict())
    enc.noise_std = full.noise_std = 0.0
    torch.manual_seed(1)
    sub = enc(points, with_recon=True)
    every = full(points, with_recon=True)
    picked = every.recon.gather(1, sub.recon_index.unsqueeze(-1).expand(-1, -1, 3))
    torch.testing.assert_close(sub.recon, picked)
    # the subset mean of Eq. 8 is an unbiased estimate of the mean over all points
    err = (points - every.recon).pow(2).sum(-1).detach()                      # (4, 1300)
    exact = err.mean()
    draws = torch.stack([err.gather(1, torch.rand(4, 1300).argsort(1)[:, :64]).mean() for _ in range(400)])
    assert abs(float(draws.mean() - exact)) < 3 * float(draws.std()) / 20 + 1e-6


# ---------------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------------
def _features(cloud_shape=(1300, 3)):
    inputs = {OBS_STATE: PolicyFeature(FeatureType.STATE, (30,)),
              OBS_ENV_STATE: PolicyFeature(FeatureType.ENV, (31,))}
    if cloud_shape is not None:
        inputs[OBS_POINT_CLOUD] = PolicyFeature(FeatureType.STATE, cloud_shape)
    return inputs, {ACTION: PolicyFeature(FeatureType.ACTION, (26,))}


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
@pytest.mark.parametrize("cloud_shape", [None, (1024, 3), (1300, 6)])
def test_bad_dataset_features_name_the_feature_and_shape(policy_type, cloud_shape):
    inputs, outputs = _features(cloud_shape)
    cfg = PreTrainedConfig.get_choice_class(policy_type)(device="cpu", input_features=inputs,
                                                         output_features=outputs)
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*\(1300, 3\)"):
        get_policy_class(policy_type)(cfg)


def test_bad_cloud_values_name_the_feature_and_shape():
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*shape \(2, 1300\).*\(1300, 3\)"):
        check_point_cloud(torch.zeros(2, 1300))
    cloud = torch.zeros(1, 2, 1300, 3)
    cloud[0, 1, 7, 2] = float("nan")
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*1 NaN/inf.*\(1300, 3\)"):
        check_point_cloud(cloud)
    cloud[0, 1, 7, 2] = float("inf")
    cloud[0, 0, 3, 0] = -float("inf")  # +inf and -inf: the quick sum test sees NaN
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*2 NaN/inf"):
        check_point_cloud(cloud)
    check_point_cloud(torch.full((1, 1300, 3), 3e38))  # finite, though its float32 sum overflows
    step = PointCloudProcessorStep()
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*missing"):
        step.observation({OBS_STATE: torch.zeros(1, 30)})
    assert step.observation({OBS_POINT_CLOUD: torch.zeros(1300, 3)})[OBS_POINT_CLOUD].shape == (1, 1300, 3)


def test_nan_cloud_in_forward_raises(policy_dataset_root):
    policy, pre, _ = _policy_and_processors("dp_u3r", policy_dataset_root)
    batch = _batch(policy.config, policy_dataset_root)
    batch[OBS_POINT_CLOUD][0, 0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match=r"observation\.point_cloud.*NaN"):
        policy.forward(pre(batch))


# ---------------------------------------------------------------------------------------------------
# Policies on a real dataset
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_forward_and_select_action_on_real_batches(policy_type, policy_dataset_root):
    policy, pre, post = _policy_and_processors(policy_type, policy_dataset_root)
    cfg = policy.config
    assert (cfg.horizon, cfg.n_obs_steps, cfg.n_action_steps) == (16, 2, 8)
    assert cfg.noise_scheduler_type == "DDIM" and cfg.num_inference_steps == 10
    batch = pre(_batch(cfg, policy_dataset_root))
    assert batch[OBS_POINT_CLOUD].shape == (4, 2, 1300, 3)
    assert batch[OBS_POINT_CLOUD].abs().max() <= 1.0 + 1e-5  # min-max normalised per xyz
    policy.train()
    loss, info = policy.forward(batch)
    assert torch.isfinite(loss)
    expected = {"loss_noise", "loss_recon"} if policy_type == "dp_u3r" else {"loss_noise"}
    assert set(info) == expected and all(isinstance(v, float) for v in info.values())
    if policy_type == "dp_u3r":
        assert loss.item() == pytest.approx(info["loss_noise"] + info["loss_recon"], rel=1e-5)
    loss.backward()
    # select_action on single frames, as lerobot-eval feeds them
    policy.eval()
    policy.reset()
    frames = _batch(cfg, policy_dataset_root, batch_size=cfg.n_action_steps + 1, seed=1)
    for t in range(cfg.n_action_steps + 1):  # the 9th call starts a second chunk
        obs = {k: v[t : t + 1, -1] for k, v in frames.items() if k.startswith("observation.")}
        action = post(policy.select_action(pre(obs)))
        assert action.shape == (1, 26) and torch.isfinite(action).all()
        assert len(policy._queues[OBS_POINT_CLOUD]) == cfg.n_obs_steps


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_save_load_round_trip_bit_exact(policy_type, policy_dataset_root, tmp_path):
    policy, pre, post = _policy_and_processors(policy_type, policy_dataset_root)
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    assert (tmp_path / "model.safetensors").exists() and (tmp_path / "policy_preprocessor.json").exists()
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path)
    assert type(loaded.config) is type(policy.config) and loaded.config.type == policy_type
    sd, sd2 = policy.state_dict(), loaded.state_dict()
    assert sd.keys() == sd2.keys()
    for k in sd:
        assert torch.equal(sd[k], sd2[k]), k
    # processor round trip: the reloaded pipelines give identical outputs
    pre2, post2 = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path))
    raw = _batch(policy.config, policy_dataset_root)
    a, b = pre(dict(raw)), pre2(dict(raw))
    for k in (OBS_POINT_CLOUD, OBS_STATE, ACTION):
        assert torch.equal(a[k], b[k]), k
    assert any(type(s) is PointCloudProcessorStep for s in pre2.steps)
    # same actions from the same noise
    noise = torch.randn(4, 16, 26, generator=torch.Generator().manual_seed(0))
    policy.eval()
    loaded.eval()
    with torch.no_grad():
        x = policy.diffusion.generate_actions(a, noise=noise)
        y = loaded.diffusion.generate_actions(b, noise=noise)
    assert torch.equal(post(x), post2(y))


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_fast_inference_path_gives_the_same_actions(policy_type, policy_dataset_root):
    policy, pre, _ = _policy_and_processors(policy_type, policy_dataset_root)
    policy.eval()
    batch = pre(_batch(policy.config, policy_dataset_root))
    noise = torch.randn(4, 16, 26, generator=torch.Generator().manual_seed(1))
    model = policy.diffusion
    with torch.no_grad():
        cond = model._prepare_global_conditioning(batch)
        stock = DiffusionModel.conditional_sample(model, 4, global_cond=cond, noise=noise)  # LeRobot loop
        fast = fast_conditional_sample(model, 4, cond, noise=noise)
        via_policy = model.conditional_sample(4, global_cond=cond, noise=noise)
    torch.testing.assert_close(fast, stock, rtol=0, atol=1e-4)
    assert torch.equal(via_policy, fast)  # the policy uses the fast path in eval / no-grad
    # the fast path shares parameters: after a weight change it still matches the stock loop
    with torch.no_grad():
        for p in model.unet.parameters():
            p.mul_(1.01)
        torch.testing.assert_close(fast_conditional_sample(model, 4, cond, noise=noise),
                                   DiffusionModel.conditional_sample(model, 4, global_cond=cond,
                                                                             noise=noise), rtol=0, atol=1e-4)


def test_short_training_run_lowers_both_losses(policy_dataset_root):
    torch.manual_seed(0)
    policy, pre, _ = _policy_and_processors("dp_u3r", policy_dataset_root, optimizer_lr=1e-3)
    cfg = policy.config
    meta = _meta(policy_dataset_root)
    ds = LeRobotDataset(REPO_ID, root=policy_dataset_root, delta_timestamps=resolve_delta_timestamps(cfg, meta))
    loader = torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True, generator=torch.Generator().manual_seed(0))
    probe = pre(_batch(cfg, policy_dataset_root, batch_size=16, seed=3))

    def probe_losses():
        policy.train()
        torch.manual_seed(123)  # same timesteps, action noise and cloud noise each time
        with torch.no_grad():
            return policy.forward(probe)[1]

    before = probe_losses()
    opt = torch.optim.Adam(policy.get_optim_params(), lr=1e-3)
    n_steps, steps = 12, 0
    while steps < n_steps:
        for raw in loader:
            loss, _ = policy.forward(pre(raw))
            opt.zero_grad()
            loss.backward()
            opt.step()
            steps += 1
            if steps == n_steps:
                break
    after = probe_losses()
    assert after["loss_noise"] < 0.95 * before["loss_noise"], (before, after)
    assert after["loss_recon"] < 0.5 * before["loss_recon"], (before, after)


# ---------------------------------------------------------------------------------------------------
# Fast reader
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("episodes", [None, [1, 3, 6]])
@pytest.mark.parametrize("with_deltas", [True, False])
def test_fast_reader_items_equal_lerobots(policy_dataset_root, episodes, with_deltas):
    assert fast_dataset.is_installed()  # installed by importing the plugin
    cfg = PreTrainedConfig.get_choice_class("dp_u3r")()
    deltas = resolve_delta_timestamps(cfg, _meta(policy_dataset_root)) if with_deltas else None
    ds = LeRobotDataset(REPO_ID, root=policy_dataset_root, episodes=episodes, delta_timestamps=deltas)
    for i in [0, 1, 2, 15, 29, 30, 31, 60, len(ds) // 2, len(ds) - 2, len(ds) - 1]:  # episode edges + inside
        assert_items_equal(ds[i], fast_dataset.original_get_item(ds.reader, i))
    assert fast_dataset._STATES.get(ds.reader) is not None  # the fast path was taken


def test_fast_reader_can_be_disabled(policy_dataset_root, monkeypatch):
    monkeypatch.setenv(fast_dataset.ENV_FLAG, "0")
    ds = LeRobotDataset(REPO_ID, root=policy_dataset_root)
    ds[0]
    assert fast_dataset._STATES.get(ds.reader, "absent") is None


# ---------------------------------------------------------------------------------------------------
# telecatch eval-mse
# ---------------------------------------------------------------------------------------------------
def test_eval_mse_per_object_json_and_markdown(policy_dataset_root, tmp_path):
    import json

    from lerobot_telecatch.policies.eval_mse import EvalMSEConfig, run

    ckpt = tmp_path / "u3r"
    policy, pre, post = _policy_and_processors("dp_u3r", policy_dataset_root)
    policy.save_pretrained(ckpt)
    pre.save_pretrained(ckpt)
    post.save_pretrained(ckpt)
    cfg = EvalMSEConfig(policy_paths=[str(ckpt)], dataset_root=str(policy_dataset_root), dataset_repo_id=REPO_ID,
                        max_samples_per_object=6, batch_size=6, n_noise_draws=1, out_dir=str(tmp_path / "a"))
    assert run(cfg) == 0
    report = json.loads((tmp_path / "a" / "mse.json").read_text())
    res = report["policies"]["DP-U3R"]
    assert set(res["per_object"]) == {"ball", "teapot"}                     # per task / object
    assert report["episodes"] == {"ball": [3], "teapot": [7]}               # only episode_split == 1
    for r in res["per_object"].values():
        assert r["n_samples"] == 6 and r["noise_mse"] > 0 and r["action_mse"] > 0
    assert "| DP-U3R |" in (tmp_path / "a" / "mse.md").read_text()
    cfg.out_dir = str(tmp_path / "b")  # seeded: a second run gives the same numbers
    run(cfg)
    assert json.loads((tmp_path / "b" / "mse.json").read_text())["policies"] == report["policies"]
