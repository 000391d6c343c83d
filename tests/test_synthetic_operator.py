"""The synthetic operator: deterministic per seed; each of the four failure modes (and tremor) visible."""
import numpy as np
import pytest

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_telecatch.daim.synthetic_operator import (OperatorProfile, SyntheticOperator, closing_level,
                                                       load_profile, time_to_height)


@pytest.fixture(scope="module")
def env():
    return TelecatchEnv(hand="shadow", object="ball", point_cloud=False, render_mode=None)


def _rollout(env, profile, seed, env_seed=7, steps=30):
    op = SyntheticOperator.for_env(profile, env, seed=seed)
    obs, _ = env.reset(seed=env_seed)
    op.reset(seed=seed)
    actions, frames, levels = [], [], []
    for _ in range(steps):
        a = op.act(obs)
        actions.append(a)
        frames.append(op.frame_angles.copy())
        levels.append(op.level)
        obs, *_ = env.step(a)
    return np.array(actions), np.array(frames), np.array(levels), op


def test_profiles_load():
    for name in ("novice", "expert"):
        p = load_profile(name)
        assert p.name == name
    assert load_profile("novice").timing_std_s > load_profile("expert").timing_std_s
    with pytest.raises(FileNotFoundError):
        load_profile("nobody")
    with pytest.raises(ValueError):
        OperatorProfile.from_dict({"name": "x", "typo_field": 1})


def test_deterministic_per_seed(env):
    a1, f1, _, op1 = _rollout(env, "novice", seed=3)
    a2, f2, _, op2 = _rollout(env, "novice", seed=3)
    a3, _, _, _ = _rollout(env, "novice", seed=4)
    assert np.array_equal(a1, a2) and np.array_equal(f1, f2)
    assert not np.array_equal(a1, a3)
    assert op1.info() == op2.info()


def test_ballistic_prediction():
    assert time_to_height(1.0, 0.0, 1.0) == 0.0
    assert time_to_height(0.5 + 4.905, 0.0, 0.5) == pytest.approx(1.0, rel=1e-4)
    assert closing_level(0.0, 0.1, 0.1, 1.0, 0.2) == 0.2
    assert closing_level(1.0, 0.1, 0.1, 0.7, 0.2) == pytest.approx(0.7)


def _with(**kw):
    return OperatorProfile(name="probe", **kw)


def test_timing_error_shifts_closing(env):
    _, _, early, op_e = _rollout(env, _with(timing_bias_s=-0.08), seed=0)
    _, _, late, op_l = _rollout(env, _with(timing_bias_s=+0.08), seed=0)
    assert op_l.t_close - op_e.t_close == pytest.approx(0.16, abs=0.02)
    first = lambda lv: int(np.argmax(lv > lv[0] + 1e-6))  # noqa: E731
    assert first(late) - first(early) >= 8   # ~0.16 s = ~10 ticks later


def test_pose_error_moves_wrist(env):
    a0, *_ = _rollout(env, _with(), seed=0)
    a1, *_ = _rollout(env, _with(pose_std_m=0.03, orientation_std_rad=0.1), seed=0)
    assert np.abs(a1[-1, :2] - a0[-1, :2]).max() > 0.05     # base x/y targets (normalised) differ
    assert np.abs(a1[-1, 3:5] - a0[-1, 3:5]).max() > 0.02    # palm tilt differs


def test_grip_error_changes_closure(env):
    _, _, weak, _ = _rollout(env, _with(grip_level=1.0, grip_bias=-0.5), seed=0, steps=45)
    _, _, strong, _ = _rollout(env, _with(grip_level=1.0, grip_bias=0.3), seed=0, steps=45)
    assert weak.max() == pytest.approx(0.5, abs=0.01) and strong.max() == pytest.approx(1.3, abs=0.01)


def test_retargeting_error_same_human_different_robot(env):
    a0, f0, _, _ = _rollout(env, _with(), seed=0, steps=8)  # before contact: same human input
    a1, f1, _, _ = _rollout(env, _with(retarget_scale_std=0.2, retarget_offset_std=0.1), seed=0, steps=8)
    assert np.allclose(f0, f1)                      # the human hand did the same thing ...
    assert np.abs(a1[:, 6:] - a0[:, 6:]).max() > 0.05  # ... the robot hand did not


def test_tremor_visible_in_glove_angles(env):
    _, f0, _, _ = _rollout(env, _with(), seed=0)
    _, f1, _, _ = _rollout(env, _with(tremor_angle_rad=0.05, tremor_pos_m=0.003), seed=0)
    d = f1 - f0
    assert 0.01 < np.abs(d).max() < 0.1


@pytest.mark.parametrize("hand", ["linker16", "linker20"])
def test_drives_other_hands(hand):
    e = TelecatchEnv(hand=hand, object="ball", point_cloud=False, render_mode=None)
    a, *_ = _rollout(e, "expert", seed=1, steps=10)
    assert a.shape == (10, e.n_actions) and np.isfinite(a).all()
