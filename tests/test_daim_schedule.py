"""DAIM's schedule against the paper's equations at hand-computed points (Eqs. 11-14)."""
import math

import numpy as np
import pytest
import torch

from lerobot_telecatch.daim.schedule import (DAIMConfig, alpha_from_velocity, alpha_k, alpha_max, cosine_ramp,
                                             dynamic_factor, dynamics_gains, mix, sigmoid, step_weight, switch_alpha,
                                             mixer_weights)

CFG = DAIMConfig()  # paper defaults


def test_paper_defaults():
    assert (CFG.beta_v, CFG.beta_w, CFG.u0, CFG.v0, CFG.w0) == (10.0, 0.1, 1.0, 1.0, 10.0)
    assert CFG.mixer == "daim" and CFG.forward_ratio == 0.45


def test_eq14_dynamic_factor_hand_computed():
    # u = 10 * |v| / 1 + 0.1 * |w| / 10
    assert dynamic_factor(0.0, 0.0, CFG) == 0.0
    assert dynamic_factor(0.5, 0.0, CFG) == pytest.approx(5.0)
    assert dynamic_factor(0.0, 20.0, CFG) == pytest.approx(0.2)
    assert dynamic_factor(0.1, 10.0, CFG) == pytest.approx(1.0 + 0.1)


def test_eq13_object_at_rest_gives_sigmoid_one():
    assert alpha_max(0.0, 0.0, CFG) == pytest.approx(1.0 / (1.0 + math.exp(-1.0)))  # 0.7311
    assert alpha_max(0.0, 0.0, CFG) == pytest.approx(0.7310585786, abs=1e-9)


def test_eq13_fast_fall_gives_almost_zero():
    # an object ~30 cm into free fall moves at ~2.4 m/s: u = 24, alpha_max = sigmoid(-23) ~ 1e-10
    v = math.sqrt(2 * 9.81 * 0.3)
    a = alpha_max(v, 3.0, CFG)
    assert a < 1e-9
    assert a == pytest.approx(1.0 / (1.0 + math.exp(-(1.0 - 10 * v - 0.03))), rel=1e-6)


def test_eq13_hand_computed_middle_point():
    # |v| = 0.1 m/s, |w| = 0: u = 1 -> alpha_max = sigmoid(0) = 0.5
    assert alpha_max(0.1, 0.0, CFG) == pytest.approx(0.5)
    assert alpha_from_velocity(np.array([0.06, 0.08, 0.0]), np.zeros(3), CFG) == pytest.approx(0.5)


def test_eq12_cosine_schedule_points_and_direction_of_k():
    K = 10
    assert cosine_ramp(0, K) == 0.0
    assert cosine_ramp(K, K) == pytest.approx(1.0)
    assert cosine_ramp(5, K) == pytest.approx(1.0 - math.cos(math.pi / 4))  # 0.2929
    a_max = alpha_max(0.0, 0.0, CFG)
    alphas = [float(alpha_k(k, K, a_max)) for k in range(1, K + 1)]
    # k = 1 is the first (noisiest) denoising step, k = K the last: influence grows as denoising proceeds
    assert all(b > a for a, b in zip(alphas, alphas[1:]))
    assert alphas[0] == pytest.approx(a_max * (1 - math.cos(math.pi / 20)))  # smallest, ~0.009
    assert alphas[-1] == pytest.approx(a_max)                                # largest, alpha_max
    with pytest.raises(ValueError):
        cosine_ramp(K + 1, K)


def test_eq11_mix_endpoints_exact():
    g = torch.Generator().manual_seed(0)
    x_hat, x_ref = torch.randn(4, 7, generator=g), torch.randn(4, 7, generator=g)
    assert torch.equal(mix(x_hat, x_ref, 0.0), x_hat)
    assert torch.equal(mix(x_hat, x_ref, 1.0), x_ref)
    assert torch.allclose(mix(x_hat, x_ref, 0.25), x_hat + 0.25 * (x_ref - x_hat))
    # per-element weights (B, 1) as the hook passes them for a batch
    w = torch.tensor([[0.0], [1.0], [0.5], [0.1]])
    out = mix(x_hat, x_ref, w)
    assert torch.equal(out[0], x_hat[0]) and torch.equal(out[1], x_ref[1])
    assert torch.allclose(out[2:], x_hat[2:] + w[2:] * (x_ref[2:] - x_hat[2:]))


def test_step_weight_per_mixer():
    K = 10
    assert step_weight(10, K, 0.0, 0.0, DAIMConfig(mixer="none")) == 0.0
    assert step_weight(1, K, 3.0, 9.0, DAIMConfig(mixer="teleop")) == 1.0
    assert step_weight(10, K, 0.0, 0.0, DAIMConfig(mixer="daim")) == pytest.approx(alpha_max(0, 0, CFG))
    sw = DAIMConfig(mixer="switch")
    assert switch_alpha(5, K, 0.0, sw) == 0.0      # k/K = 0.5 is not past the switch fraction
    assert switch_alpha(6, K, 0.0, sw) == 1.0      # slow object, late step: teleop takes over
    assert switch_alpha(10, K, 1.5, sw) == 0.0     # u = 1.5 > switch_u: policy keeps control
    assert step_weight(10, K, 0.0, 0.0, DAIMConfig(mixer="forward_diffuse")) == 0.0


def test_config_validation():
    with pytest.raises(ValueError):
        DAIMConfig(mixer="blend")
    with pytest.raises(ValueError):
        DAIMConfig(v0=0.0)
    with pytest.raises(ValueError):
        DAIMConfig(forward_ratio=0.0)


def test_dynamics_gains_of_a_dynamics_row():
    # |v| = 0.1 (0.06, 0.08, 0), |w| = 5 (3, 4, 0): u = 10 * 0.1 + 0.1 * 5 / 10 = 1.05
    u, a = dynamics_gains([0.06, 0.08, 0.0, 3.0, 4.0, 0.0], CFG)
    assert u == pytest.approx(1.05)
    assert a == pytest.approx(1.0 / (1.0 + math.exp(0.05)))
    # a longer row: the last six values are the dynamics
    assert dynamics_gains([9.0, 9.0, 0.06, 0.08, 0.0, 3.0, 4.0, 0.0], CFG) == (u, a)


def test_unknown_dynamics_give_the_policy_alone():
    nan = float("nan")
    assert sigmoid(nan) == 0.0
    assert sigmoid(-1000.0) < 1e-300 and sigmoid(1000.0) == 1.0    # no overflow
    u, a = dynamics_gains([nan] * 6, CFG)
    assert math.isnan(u) and a == 0.0
    assert alpha_max(nan, 0.0, CFG) == 0.0
    for mixer in ("daim", "switch"):
        assert all(step_weight(k, 10, nan, nan, DAIMConfig(mixer=mixer)) == 0.0 for k in range(1, 11))
    assert step_weight(10, 10, nan, nan, DAIMConfig(mixer="teleop")) == 1.0  # teleop ignores the dynamics


def test_mixer_weights_hand_computed_per_mixer():
    K, valid = 4, [True, False, True]
    u = [0.0, 0.0, 2.0]                      # at rest, (invalid), fast enough to stop the switch
    a_max = [0.7, 0.7, 0.25]
    ramp = [1 - math.cos(math.pi * k / 8) for k in range(1, K + 1)]
    daim = mixer_weights(DAIMConfig(mixer="daim"), K, valid, u, a_max)  # B x K
    assert np.allclose(daim, [[0.7 * r for r in ramp], [0.0] * K, [0.25 * r for r in ramp]], rtol=1e-12, atol=0)
    assert mixer_weights(DAIMConfig(mixer="teleop"), K, valid, u, a_max) == [[1.0] * K, [0.0] * K, [1.0] * K]
    # switch: k / K > 0.5 from k = 3 on, only where u < 1 and valid
    assert mixer_weights(DAIMConfig(mixer="switch"), K, valid, u, a_max) == [[0.0, 0.0, 1.0, 1.0], [0.0] * K,
                                                                             [0.0] * K]
    for mixer in ("none", "forward_diffuse"):
        assert mixer_weights(DAIMConfig(mixer=mixer), K, valid, u, a_max) == [[0.0] * K] * 3
    with pytest.raises(ValueError):
        step_weight(0, K, 0.0, 0.0, CFG)
