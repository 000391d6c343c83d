"""The ``handover`` mixer (ours): DAIM in flight; once the object is secure the operator has the arm and the
fingers get DAIM's weight on the object's speed relative to the palm. Pure functions against hand-computed
values, then inside the real denoising loop of a small random-weight diffusion policy."""
import math

import pytest
import torch

from lerobot_telecatch.core.daim_config import MIXERS
from lerobot_telecatch.daim.denoise_hook import (OBJECT_DYNAMICS_KEY, OBJECT_RELATIVE_KEY, TELEOP_ACTION_KEY,
                                                 TELEOP_VALID_KEY, attach_daim)
from lerobot_telecatch.daim.schedule import (DAIMConfig, handover_gains, handover_weights, is_secure)
from tiny_policy import tiny_diffusion_policy

torch.set_num_threads(1)
A, H, NOBS, K = 26, 16, 2, 10


def _sigmoid(x):
    return 1.0 / (1.0 + math.exp(-x))


def test_handover_is_a_mixer_and_its_config_is_checked():
    assert "handover" in MIXERS and DAIMConfig(mixer="handover").hold_arm_alpha == 1.0
    with pytest.raises(ValueError, match="hold_arm_alpha"):
        DAIMConfig(mixer="handover", hold_arm_alpha=1.5)
    with pytest.raises(ValueError, match="arm_dims"):
        DAIMConfig(mixer="handover", arm_dims=-1)


def test_secure_needs_near_and_slow_relative_to_the_palm():
    cfg = DAIMConfig()
    assert is_secure([0.05, 0.1, 0.0, 0.1], cfg)                 # 5 cm, 0.14 m/s
    assert not is_secure([0.11, 0.0, 0.0, 0.0], cfg)             # too far (0.10 m)
    assert not is_secure([0.05, 0.0, 0.3, 0.1], cfg)             # too fast (0.32 m/s)
    assert not is_secure([0.05, math.nan, math.nan, math.nan], cfg)  # unknown


def test_handover_gains_by_hand():
    cfg = DAIMConfig()
    flying = [0.0, 0.0, -2.0, 0.0, 0.0, 0.0]          # 2 m/s: u = 20
    held_moving = [0.0, 0.0, 0.4, 0.0, 0.0, 1.0]      # carried up at 0.4 m/s, turning at 1 rad/s
    # in flight both groups get DAIM's alpha_max = sigmoid(1 - 20)
    assert handover_gains(flying, [0.3, 0.0, 0.0, -2.0], cfg) == pytest.approx((_sigmoid(-19.0),) * 2)
    # secure: the arm is the operator's; fingers: u_rel = 10 * 0.1 / 1 + 0.1 * 1 / 10 = 1.01
    arm, hand = handover_gains(held_moving, [0.04, 0.0, 0.0, 0.1], cfg)
    assert arm == 1.0 and hand == pytest.approx(_sigmoid(1.0 - 1.01))
    # DAIM alone would give the carried object sigmoid(1 - 4.01) on every dimension
    assert handover_gains(held_moving, [0.12, 0.0, 0.0, 0.1], cfg)[0] == pytest.approx(_sigmoid(1.0 - 4.01))


def test_handover_weights_ramp_per_dimension():
    w = handover_weights(4, [True, False], [1.0, 1.0], [0.5, 0.5], arm_dims=2, n_actions=3)
    assert w.shape == (2, 4, 3) and w.dtype == torch.float64
    ramps = [1 - math.cos(math.pi * k / 8) for k in range(1, 5)]
    assert sum(w[0].tolist(), []) == pytest.approx(sum([[r, r, 0.5 * r] for r in ramps], []))
    assert w[1].tolist() == [[0.0] * 3] * 4              # no reference: the policy alone
    # the float32 weights the hook blends with are those of the float products, bit for bit
    as_lists = [[[a * r] * 2 + [h * r] for r in ramps] for a, h in ((0.3, 0.7), (0.9, 0.1))]
    again = handover_weights(4, [True, True], [0.3, 0.9], [0.7, 0.1], arm_dims=2, n_actions=3)
    assert torch.equal(again.float(), torch.tensor(as_lists, dtype=torch.float32))


@pytest.fixture(scope="module")
def policy():
    return tiny_diffusion_policy(seed=0, action_dim=A, horizon=H, n_obs_steps=NOBS)


def _batch(speed, relative, b=1):
    g = torch.Generator().manual_seed(3)
    return {"observation.state": torch.randn(b, NOBS, 30, generator=g),
            "observation.environment_state": torch.randn(b, NOBS, 31, generator=g),
            TELEOP_ACTION_KEY: torch.rand(b, A, generator=g) * 2 - 1, TELEOP_VALID_KEY: torch.ones(b, 1),
            OBJECT_DYNAMICS_KEY: torch.tensor([[0.0, 0.0, speed, 0.0, 0.0, 0.0]] * b),
            OBJECT_RELATIVE_KEY: torch.tensor([relative] * b)}


def _chunk(policy, cfg, batch):
    handle = attach_daim(policy, cfg)
    out = policy.predict_action_chunk(batch, noise=torch.randn(batch[TELEOP_ACTION_KEY].shape[0], H, A,
                                                               generator=torch.Generator().manual_seed(7)))
    return out, handle


@pytest.mark.parametrize("b", [1, 3])
def test_secure_object_gives_the_operator_the_arm(policy, b):
    batch = _batch(0.4, [0.04, 0.0, 0.0, 0.05], b)
    out, handle = _chunk(policy, DAIMConfig(mixer="handover"), batch)
    ref = batch[TELEOP_ACTION_KEY][:, None, :].expand_as(out)
    assert torch.equal(out[..., :6], ref[..., :6])        # the arm follows the operator exactly
    assert not torch.allclose(out[..., 6:], ref[..., 6:])  # the fingers are a blend, not the reference
    assert handle.last_alpha[0].item() == pytest.approx(_sigmoid(1.0 - 0.5), abs=1e-6)
    daim, _ = _chunk(policy, DAIMConfig(mixer="daim"), batch)
    # DAIM (carried object, u = 4) stays much closer to the policy on the fingers than handover (u_rel = 0.5)
    assert (out[..., 6:] - ref[..., 6:]).abs().mean() < (daim[..., 6:] - ref[..., 6:]).abs().mean()
    handle.detach()
    policy._daim_handle = None


def test_object_in_flight_handover_equals_daim_bit_for_bit(policy):
    batch = _batch(-0.15, [0.3, 0.0, 0.0, -0.15])        # slow enough that DAIM mixes (u = 1.5), not secure
    out, handle = _chunk(policy, DAIMConfig(mixer="handover"), batch)
    daim, _ = _chunk(policy, DAIMConfig(mixer="daim"), batch)
    assert torch.equal(out, daim)
    handle.detach()
    policy._daim_handle = None


def test_handover_without_the_relative_key_is_a_clear_error(policy):
    batch = _batch(0.0, [0.0] * 4)
    del batch[OBJECT_RELATIVE_KEY]
    with pytest.raises(KeyError, match="object_relative"):
        _chunk(policy, DAIMConfig(mixer="handover"), batch)
    policy._daim_handle.detach()
    policy._daim_handle = None


def test_mixer_spec_with_overrides():
    from lerobot_telecatch.core.daim_config import parse_mixer_spec

    assert parse_mixer_spec("daim") == DAIMConfig(mixer="daim")
    cfg = parse_mixer_spec("handover:hold_hand_alpha=0,hold_arm_alpha=0.9")
    assert cfg.mixer == "handover" and cfg.hold_hand_alpha == 0.0 and cfg.hold_arm_alpha == 0.9
    assert parse_mixer_spec("handover:hold_hand_alpha=none").hold_hand_alpha is None
    with pytest.raises(ValueError, match="'wobble=1' is not <field>=<value>"):
        parse_mixer_spec("handover:wobble=1")
    with pytest.raises(ValueError, match="mixer='blend'"):
        parse_mixer_spec("blend")
    # the policy keeps the grip once the object is secure: fingers weight 0, the arm the operator's
    arm, hand = handover_gains([0.0] * 6, [0.04, 0.0, 0.0, 0.0], parse_mixer_spec("handover:hold_hand_alpha=0"))
    assert (arm, hand) == (1.0, 0.0)
