"""The mixer inside LeRobot's diffusion denoising loop (attach_daim), on a small random-weight policy."""
import math

import pytest
import torch

from lerobot_telecatch.daim.denoise_hook import (OBJECT_DYNAMICS_KEY, TELEOP_ACTION_KEY, TELEOP_VALID_KEY,
                                                 action_normalizer_from_processor, action_normalizer_from_stats,
                                                 attach_daim)
from lerobot_telecatch.daim.schedule import DAIMConfig, alpha_max
from tiny_policy import tiny_diffusion_policy

torch.set_num_threads(1)
A, H, NOBS = 26, 16, 2


@pytest.fixture(scope="module")
def policy():
    return tiny_diffusion_policy(seed=0, action_dim=A, horizon=H, n_obs_steps=NOBS)


def _batch(speed=0.0, valid=1.0, ref=None, b=2):
    g = torch.Generator().manual_seed(1)
    batch = {"observation.state": torch.randn(b, NOBS, 30, generator=g),
             "observation.environment_state": torch.randn(b, NOBS, 31, generator=g),
             TELEOP_ACTION_KEY: ref if ref is not None else torch.rand(b, A, generator=g) * 2 - 1,
             TELEOP_VALID_KEY: torch.full((b, 1), valid),
             OBJECT_DYNAMICS_KEY: torch.tensor([[0.0, 0.0, -speed, 0.0, 0.0, 0.0]] * b)}
    return batch


def _noise(b=2):
    return torch.randn(b, H, A, generator=torch.Generator().manual_seed(7))


def _plain(policy, batch):
    handle = getattr(policy, "_daim_handle", None)
    if handle is not None:
        handle.detach()
        policy._daim_handle = None
    return policy.predict_action_chunk(batch, noise=_noise(batch["observation.state"].shape[0]))


def test_alpha_zero_reproduces_policy_exactly(policy):
    batch = _batch()
    expected = _plain(policy, batch)
    for cfg, b in ((DAIMConfig(mixer="none"), batch), (DAIMConfig(mixer="daim"), _batch(valid=0.0)),
                   (DAIMConfig(mixer="switch"), _batch(speed=3.0))):
        handle = attach_daim(policy, cfg)
        out = policy.predict_action_chunk(b, noise=_noise())
        assert torch.equal(out, expected), cfg.mixer
        handle.detach()
        policy._daim_handle = None


def test_alpha_one_every_step_returns_reference(policy):
    batch = _batch()
    attach_daim(policy, DAIMConfig(mixer="teleop"))
    out = policy.predict_action_chunk(batch, noise=_noise())
    ref = batch[TELEOP_ACTION_KEY]
    assert torch.equal(out, ref[:, None, :].expand_as(out))
    trace = policy._daim_handle.alpha_trace
    assert len(trace) == 10 and all(torch.equal(a, torch.ones(2)) for a in trace)
    _plain(policy, batch)


def test_daim_at_rest_schedule_inside_loop(policy):
    batch = _batch(speed=0.0)
    expected = _plain(policy, batch)
    handle = attach_daim(policy, DAIMConfig())
    out = policy.predict_action_chunk(batch, noise=_noise())
    trace = torch.stack(handle.alpha_trace)[:, 0]
    a_max = alpha_max(0.0, 0.0, DAIMConfig())
    K = 10
    want = torch.tensor([a_max * (1 - math.cos(math.pi * k / (2 * K))) for k in range(1, K + 1)], dtype=torch.float32)
    assert torch.allclose(trace, want, atol=1e-6)
    assert bool((trace[1:] > trace[:-1]).all())      # smallest at the first (noisiest) step, largest last
    assert handle.last_alpha[0].item() == pytest.approx(a_max, abs=1e-6)
    ref = batch[TELEOP_ACTION_KEY][:, None, :]
    # the executed chunk moved toward the reference
    assert (out - ref).abs().mean() < (expected - ref).abs().mean()
    _plain(policy, batch)


def test_fast_object_keeps_policy(policy):
    batch = _batch(speed=2.5)  # u = 25: alpha_max ~ 4e-11
    expected = _plain(policy, batch)
    attach_daim(policy, DAIMConfig())
    out = policy.predict_action_chunk(batch, noise=_noise())
    assert torch.allclose(out, expected, atol=1e-6)
    _plain(policy, batch)


def test_switch_slow_object_hands_over(policy):
    batch = _batch(speed=0.0)
    handle = attach_daim(policy, DAIMConfig(mixer="switch"))
    out = policy.predict_action_chunk(batch, noise=_noise())
    trace = torch.stack(handle.alpha_trace)[:, 0]
    assert trace.tolist() == [0.0] * 5 + [1.0] * 5
    assert torch.equal(out, batch[TELEOP_ACTION_KEY][:, None, :].expand_as(out))
    _plain(policy, batch)


def test_forward_diffuse_changes_output_and_falls_back(policy):
    batch = _batch()
    expected = _plain(policy, batch)
    attach_daim(policy, DAIMConfig(mixer="forward_diffuse"))
    torch.manual_seed(3)
    out1 = policy.predict_action_chunk(batch, noise=_noise())
    torch.manual_seed(3)
    out2 = policy.predict_action_chunk(batch, noise=_noise())
    assert torch.equal(out1, out2) and not torch.allclose(out1, expected)
    assert torch.equal(policy.predict_action_chunk(_batch(valid=0.0), noise=_noise()), expected)
    _plain(policy, batch)


def test_per_element_validity(policy):
    batch = _batch()
    batch[TELEOP_VALID_KEY] = torch.tensor([[1.0], [0.0]])
    expected = _plain(policy, batch)
    attach_daim(policy, DAIMConfig(mixer="teleop"))
    out = policy.predict_action_chunk(batch, noise=_noise())
    assert torch.equal(out[0], batch[TELEOP_ACTION_KEY][0].expand_as(out[0]))
    assert torch.equal(out[1], expected[1])
    _plain(policy, batch)


def test_nan_reference_is_ignored(policy):
    batch = _batch()
    batch[TELEOP_ACTION_KEY][0, 3] = float("nan")
    expected = _plain(policy, batch)
    attach_daim(policy, DAIMConfig(mixer="teleop"))
    out = policy.predict_action_chunk(batch, noise=_noise())
    assert torch.isfinite(out).all() and torch.equal(out[0], expected[0])
    _plain(policy, batch)


def test_silent_glove_flushes_queued_chunk_within_one_tick(policy):
    policy.reset()
    handle = attach_daim(policy, DAIMConfig(mixer="teleop"))
    ref = torch.full((1, A), 0.5)
    obs = _batch(b=1, ref=ref)
    obs = {k: (v[:, -1] if v.ndim == 3 else v) for k, v in obs.items()}
    a0 = policy.select_action(dict(obs))
    assert torch.allclose(a0, ref)  # teleop-only: the reference
    silent = dict(obs, **{TELEOP_VALID_KEY: torch.zeros(1, 1)})
    a1 = policy.select_action(silent)  # the very next tick: queue flushed, policy alone
    assert handle.n_flushes == 1 and not torch.allclose(a1, ref)
    a2 = policy.select_action(dict(obs))  # reconnect: reference again at once
    assert handle.n_flushes == 2 and torch.allclose(a2, ref)
    policy.reset()
    _plain(policy, _batch())


def test_action_normalizer_matches_lerobot_processor():
    from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors
    from lerobot.processor import PolicyAction  # noqa: F401  (import check)

    policy = tiny_diffusion_policy(action_dim=4, state_dim=3, env_dim=2)
    stats = {"action": {"min": torch.tensor([-1.0, -0.5, 0.0, 0.2]), "max": torch.tensor([1.0, 0.5, 2.0, 0.2]),
                        "mean": torch.zeros(4), "std": torch.ones(4)},
             "observation.state": {"min": -torch.ones(3), "max": torch.ones(3)},
             "observation.environment_state": {"min": -torch.ones(2), "max": torch.ones(2)}}
    pre, post = make_diffusion_pre_post_processors(policy.config, dataset_stats=stats)
    norm = action_normalizer_from_processor(pre)
    x = torch.tensor([[0.0, 0.25, 1.0, 0.2], [0.9, -0.4, 1.7, 0.2]])
    # LeRobot's own preprocessor normalising the same actions (the last dimension is constant: max == min)
    want = pre({"observation.state": torch.zeros(2, 3), "observation.environment_state": torch.zeros(2, 2),
                "action": x})["action"]
    assert torch.allclose(norm(x), want, atol=1e-6)
    assert torch.allclose(action_normalizer_from_stats(stats["action"], "MIN_MAX")(x), want, atol=1e-6)
    # round trip through the postprocessor's unnormaliser gives the env action back
    back = post(norm(x))
    assert torch.allclose(back[:, :3], x[:, :3], atol=1e-6)


def test_policy_alone_keeps_its_chunks_while_a_reference_is_present(policy):
    """Regression: with mixer "none" a valid reference in every observation must not flush the queue
    (it once did, so the "policy alone" re-planned every tick while DAIM executed whole chunks)."""
    policy.reset()
    handle = attach_daim(policy, DAIMConfig(mixer="none"))
    handle.n_chunks = handle.n_flushes = 0
    obs = _batch(b=1, ref=torch.full((1, A), 0.5))
    obs = {k: (v[:, -1] if v.ndim == 3 else v) for k, v in obs.items()}
    ticks = 2 * policy.config.n_action_steps
    for _ in range(ticks):
        policy.select_action(dict(obs))
    assert handle.n_flushes == 0 and handle.n_chunks == 2
    policy.reset()
    _plain(policy, _batch())


def test_mean_std_action_normalizer_matches_lerobot_formula():
    stats = {"mean": torch.tensor([0.3, -0.2, 0.0]), "std": torch.tensor([0.05, 2.0, 0.0])}
    x = torch.tensor([[0.31, 1.0, 0.0], [0.2, -3.0, 0.0]])
    want = (x - stats["mean"]) / (stats["std"] + 1e-8)   # LeRobot's MEAN_STD (the constant dimension at its mean: 0)
    assert torch.allclose(action_normalizer_from_stats(stats, "MEAN_STD")(x), want, atol=1e-5)


@pytest.mark.parametrize("mixer", ["daim", "teleop", "switch"])
def test_batch_of_one_mixes_like_each_element_of_a_batch(policy, mixer):
    """At B = 1 the weights are Python floats (the live loop's case), else (B, 1, 1) tensors: same blend."""
    two = _batch(speed=0.05)
    attach_daim(policy, DAIMConfig(mixer=mixer))
    out_two = policy.predict_action_chunk(two, noise=_noise())
    for i in range(2):
        one = {k: v[i: i + 1] for k, v in two.items()}
        out_one = policy.predict_action_chunk(one, noise=_noise()[i: i + 1])
        torch.testing.assert_close(out_one[0], out_two[i], rtol=0, atol=1e-6)
        if mixer == "teleop":  # alpha = 1 at every step: exactly the reference
            assert torch.equal(out_one[0], one[TELEOP_ACTION_KEY][0].expand_as(out_one[0]))
    _plain(policy, two)


@pytest.mark.parametrize("mixer", ["daim", "switch"])
def test_estimated_dynamics_keep_the_policy_alone_until_known(policy, mixer):
    """operator_dynamics="estimate": the wrapper's first observation has no velocity yet (NaN), and the hook
    then gives the reference weight 0 at every step (a zero velocity would mean "at rest": alpha_max 0.73)."""
    import numpy as np
    from lerobot.envs.utils import preprocess_observation

    from lerobot_telecatch.daim.operator_env import make_teleop_env

    env = make_teleop_env(operator="expert", operator_dynamics="estimate", hand="shadow", object="ball",
                          point_cloud=False, render_mode=None)
    first, _ = env.reset(seed=3)
    second, *_ = env.step(np.zeros(A))
    env.close()
    assert first["teleop_valid"][0] == 1.0 and np.isnan(first["object_dynamics"]).all()
    assert np.isfinite(second["object_dynamics"]).all()

    def batch_of(obs):
        batch = preprocess_observation({k: np.asarray(v)[None] for k, v in obs.items()})
        for key in ("observation.state", "observation.environment_state"):   # (1, NOBS, D): the policy's queue
            batch[key] = batch[key][:, None].expand(1, NOBS, -1)
        return batch

    unknown = batch_of(first)
    expected = _plain(policy, unknown)
    handle = attach_daim(policy, DAIMConfig(mixer=mixer))
    out = policy.predict_action_chunk(unknown, noise=_noise(1))
    assert handle.last_valid == [True] and handle.last_a_max == [0.0]
    assert all(a.item() == 0.0 for a in handle.alpha_trace) and torch.equal(out, expected)
    policy.predict_action_chunk(batch_of(second), noise=_noise(1))
    assert handle.last_a_max[0] > 0.0 and math.isfinite(handle.last_a_max[0])  # known: Eq. 13 applies again
    _plain(policy, unknown)


@pytest.mark.parametrize("clip", [None, 1.0, 0.5])
def test_reference_clip_bounds_what_the_mixer_pulls_toward(policy, clip):
    """``teleop`` (alpha = 1 every step) returns the normalised reference: clamped to [-clip, clip] when set."""
    ref = torch.tensor([[0.2, -0.9] + [0.5] * (A - 2), [0.9, -0.1] + [-0.6] * (A - 2)])  # (B, A), env space
    scale = lambda x: 3.0 * x    # an action normaliser that maps the reference out of [-1, 1]
    attach_daim(policy, DAIMConfig(mixer="teleop", reference_clip=clip), action_normalizer=scale)
    out = policy.predict_action_chunk(_batch(ref=ref), noise=_noise())   # (B, H, A)
    expected = (3.0 * ref) if clip is None else (3.0 * ref).clamp(-clip, clip)
    assert torch.allclose(out, expected[:, None, :].expand_as(out))
    _plain(policy, _batch())


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_reference_clip_must_be_positive(bad):
    with pytest.raises(ValueError, match="reference_clip"):
        DAIMConfig(reference_clip=bad)
