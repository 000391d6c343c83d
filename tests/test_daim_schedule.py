"""DAIM's schedule against the paper's equations at hand-computed points (Eqs. 11-14)."""
import math

import numpy as np
import pytest

from lerobot_telecatch.daim.schedule import (DAIMConfig, alpha_from_velocity, alpha_k, alpha_max, cosine_ramp,
                                             dynamic_factor, mix, step_weight, switch_alpha)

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
    rng = np.random.default_rng(0)
    x_hat, x_ref = rng.normal(size=(4, 7)), rng.normal(size=(4, 7))
    assert np.array_equal(mix(x_hat, x_ref, 0.0), x_hat)
    assert np.array_equal(mix(x_hat, x_ref, 1.0), x_ref)
    assert np.allclose(mix(x_hat, x_ref, 0.25), x_hat + 0.25 * (x_ref - x_hat))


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
