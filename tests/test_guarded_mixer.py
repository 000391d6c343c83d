"""The ``guarded`` mixer (ours, session 9): DAIM in flight; the operator earns a weight while the object is
secure in the hand (to 1 over ``authority_rise_s``), loses it while it is not (over ``authority_fall_s``).
Pure functions against hand-computed values, then through ``select_action`` of a small random-weight
diffusion policy, tick by tick."""
import math

import pytest
import torch

from lerobot_telecatch.core.daim_config import MIXERS, parse_mixer_spec
from lerobot_telecatch.daim.denoise_hook import (OBJECT_DYNAMICS_KEY, OBJECT_RELATIVE_KEY, TELEOP_ACTION_KEY,
                                                 TELEOP_VALID_KEY, attach_daim)
from lerobot_telecatch.daim.schedule import DAIMConfig, authority_step, guarded_alpha
from tiny_policy import tiny_diffusion_policy

torch.set_num_threads(1)
A, H, NOBS = 26, 16, 2
HELD = [0.04, 0.0, 0.0, 0.05]     # 4 cm from the palm, 0.05 m/s in its frame: secure
SLIPPING = [0.04, 0.0, 0.0, 0.5]  # 0.5 m/s relative to the palm: not secure
FLYING = [0.4, 0.0, 0.0, -3.0]


def _sigmoid(x):
    return 1.0 / (1.0 + math.exp(-x))


def test_guarded_is_a_mixer_and_its_config_is_checked():
    assert "guarded" in MIXERS
    cfg = parse_mixer_spec("guarded:authority_rise_s=0.25")
    assert cfg.mixer == "guarded" and cfg.authority_rise_s == 0.25 and cfg.authority_fall_s == 0.1
    with pytest.raises(ValueError, match="authority_fall_s"):
        DAIMConfig(mixer="guarded", authority_fall_s=-0.1)
    with pytest.raises(ValueError, match="control_hz"):
        DAIMConfig(mixer="guarded", control_hz=0.0)


def test_authority_rises_over_the_rise_time_and_falls_faster():
    cfg = DAIMConfig(mixer="guarded")       # 0.5 s up, 0.1 s down, 60 Hz: +1/30 and -1/6 per tick
    w = 0.0
    for tick in range(1, 31):
        w = authority_step(w, True, cfg)
        assert w == pytest.approx(min(1.0, tick / 30))
    assert authority_step(w, True, cfg) == 1.0                 # held at 1
    assert authority_step(1.0, False, cfg) == pytest.approx(5 / 6)
    assert authority_step(0.1, False, cfg) == 0.0               # held at 0
    jump = DAIMConfig(mixer="guarded", authority_rise_s=0.0, authority_fall_s=0.0)
    assert authority_step(0.0, True, jump) == 1.0 and authority_step(1.0, False, jump) == 0.0


def test_guarded_alpha_is_the_larger_of_daim_and_the_earned_weight():
    assert guarded_alpha(0.2, 0.7) == 0.7 and guarded_alpha(0.73, 0.1) == 0.73


@pytest.fixture()
def policy():
    p = tiny_diffusion_policy(seed=0, action_dim=A, horizon=H, n_obs_steps=NOBS, n_action_steps=1)
    yield p
    handle = getattr(p, "_daim_handle", None)
    if handle is not None:
        handle.detach()


def _tick(ref, relative, speed=-3.0, valid=1.0):
    """One control tick's batch (B = 1): the policy inputs and the operator's keys."""
    g = torch.Generator().manual_seed(3)
    return {"observation.state": torch.randn(1, 30, generator=g),
            "observation.environment_state": torch.randn(1, 31, generator=g),
            TELEOP_ACTION_KEY: ref, TELEOP_VALID_KEY: torch.tensor([[valid]]),
            OBJECT_DYNAMICS_KEY: torch.tensor([[0.0, 0.0, speed, 0.0, 0.0, 0.0]]),
            OBJECT_RELATIVE_KEY: torch.tensor([relative])}


def _run(policy, cfg, relatives, ref, speed=-3.0):
    """select_action over the ticks; returns (actions, the weight of each tick's last denoising step)."""
    handle = attach_daim(policy, cfg)
    policy.reset()
    torch.manual_seed(0)
    actions, alphas = [], []
    for rel in relatives:
        actions.append(policy.select_action(_tick(ref, rel, speed)))
        alphas.append(handle.last_alpha[0].item())
    return actions, alphas, handle


def test_in_flight_guarded_is_daim_bit_for_bit(policy):
    ref = torch.rand(1, A, generator=torch.Generator().manual_seed(5)) * 2 - 1
    ticks = [FLYING] * 3 + [SLIPPING] * 2            # never secure
    guarded, g_alpha, _ = _run(policy, DAIMConfig(mixer="guarded"), ticks, ref, speed=-0.15)
    daim, d_alpha, _ = _run(policy, DAIMConfig(mixer="daim"), ticks, ref, speed=-0.15)
    assert all(torch.equal(a, b) for a, b in zip(guarded, daim))
    assert g_alpha == pytest.approx([_sigmoid(1.0 - 1.5)] * 5, abs=1e-6)  # DAIM's alpha_max at 0.15 m/s


def test_a_secure_grasp_hands_the_robot_to_the_operator_and_a_slip_hands_it_back(policy):
    ref = torch.rand(1, A, generator=torch.Generator().manual_seed(5)) * 2 - 1
    ticks = [FLYING] * 2 + [HELD] * 31 + [SLIPPING] * 3
    actions, alphas, handle = _run(policy, DAIMConfig(mixer="guarded"), ticks, ref)
    daim_alpha = _sigmoid(1.0 - 30.0)                       # 3 m/s: DAIM gives the operator ~0
    expected = [daim_alpha] * 2 + [min(1.0, k / 30) for k in range(1, 32)] + [5 / 6, 4 / 6, 3 / 6]
    assert alphas == pytest.approx(expected, abs=1e-6)
    assert torch.equal(actions[32], ref)                    # full authority: exactly the operator's action
    assert not torch.allclose(actions[10], ref)             # a third of the way: still a blend
    # a new episode starts at 0 again
    policy.reset()
    policy.select_action(_tick(ref, FLYING))
    assert handle.last_alpha[0].item() == pytest.approx(daim_alpha, abs=1e-9) and handle.authority == [0.0]


def test_a_silent_glove_earns_nothing(policy):
    handle = attach_daim(policy, DAIMConfig(mixer="guarded"))
    policy.reset()
    for _ in range(5):
        policy.select_action(_tick(torch.zeros(1, A), HELD, valid=0.0))
    assert handle.authority == [0.0]


def test_guarded_without_the_relative_key_is_a_clear_error(policy):
    attach_daim(policy, DAIMConfig(mixer="guarded"))
    batch = _tick(torch.zeros(1, A), HELD)
    del batch[OBJECT_RELATIVE_KEY]
    with pytest.raises(KeyError, match="object_relative"):
        policy.select_action(batch)


def test_detach_restores_reset(policy):
    original = policy.reset
    handle = attach_daim(policy, DAIMConfig(mixer="guarded"))
    assert policy.reset != original
    handle.detach()
    policy._daim_handle = None
    assert policy.reset == original
