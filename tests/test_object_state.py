"""The env's ``object_state`` settings (privileged | tracked | none) and the tracker behind ``tracked``."""
from __future__ import annotations

import numpy as np
import pytest
from lerobot_env_telecatch.catch_env import ENV_STATE_NAMES, TelecatchEnv
from lerobot_env_telecatch.object_state import ObjectTracker, TrackerConfig, env_state_names

DT = 1.0 / 60


class _Draws:
    """A stand-in generator with scripted dropout draws (random()) and zero noise draws."""

    def __init__(self, dropouts: list[bool]):
        self.dropouts = list(dropouts)

    def random(self):
        return 0.0 if self.dropouts.pop(0) else 1.0

    def standard_normal(self, n):
        return np.zeros(n)


def _line(t: int) -> np.ndarray:
    """A straight flight at (1, -2, 0.5) m/s from (0.1, 0.2, 0.7)."""
    return np.array([0.1, 0.2, 0.7]) + t * DT * np.array([1.0, -2.0, 0.5])


def test_tracker_reports_the_position_of_latency_steps_ago_and_its_finite_difference_velocity():
    tracker = ObjectTracker(TrackerConfig(latency_steps=2, position_noise=0.0, dropout=0.0, velocity_smoothing=0.0), DT)
    tracker.reset(np.random.default_rng(0), _line(0))
    seen = []
    for t in range(1, 8):
        tracker.update(_line(t))
        seen.append((tracker.position.copy(), tracker.velocity.copy()))
    np.testing.assert_allclose(seen[0][0], _line(0))            # t = 1, 2: the start position (seen at reset)
    np.testing.assert_allclose(seen[1][0], _line(0))
    np.testing.assert_allclose(seen[1][1], 0.0, atol=1e-12)     # no motion seen yet
    for t in range(3, 8):                                        # from t = 3: the position of t - 2
        np.testing.assert_allclose(seen[t - 1][0], _line(t - 2), atol=1e-12)
    np.testing.assert_allclose(seen[4][1], [1.0, -2.0, 0.5], atol=1e-9)  # exact differences of a line


def test_a_dropped_frame_holds_the_estimate_and_the_next_difference_spans_the_gap():
    # frames 1..5: the 3rd is lost
    tracker = ObjectTracker(TrackerConfig(latency_steps=0, position_noise=0.0, dropout=0.5, velocity_smoothing=0.0), DT)
    tracker.reset(_Draws([False, False, True, False, False]), _line(0))
    positions = []
    for t in range(1, 6):
        tracker.update(_line(t) + (np.array([0.0, 0.0, 0.3]) if t >= 4 else 0.0))  # a 0.3 m jump at t = 4
        positions.append(tracker.position.copy())
    np.testing.assert_allclose(positions[2], positions[1])   # t = 3 dropped: t = 2 held
    # t = 4 spans two steps: (p4 + jump - p2) / (2 dt)
    expected = (_line(4) + [0.0, 0.0, 0.3] - _line(2)) / (2 * DT)
    tracker2 = ObjectTracker(tracker.cfg, DT)
    tracker2.reset(_Draws([False, False, True, False]), _line(0))
    for t in range(1, 5):
        tracker2.update(_line(t) + (np.array([0.0, 0.0, 0.3]) if t >= 4 else 0.0))
    np.testing.assert_allclose(tracker2.velocity, expected, atol=1e-9)


def test_tracker_noise_has_the_configured_spread():
    tracker = ObjectTracker(TrackerConfig(latency_steps=0, position_noise=0.004, dropout=0.0), DT)
    tracker.reset(np.random.default_rng(3), np.zeros(3))
    errors = []
    for _ in range(3000):
        tracker.update(np.zeros(3))
        errors.append(tracker.position.copy())
    assert np.std(errors) == pytest.approx(0.004, rel=0.05)


@pytest.mark.parametrize("field,value", [("latency_steps", -1), ("position_noise", -0.1), ("dropout", 1.0),
                                         ("velocity_smoothing", 1.0)])
def test_bad_tracker_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"tracker.{field}"):
        TrackerConfig(**{field: value})


def test_env_rejects_an_unknown_object_state():
    with pytest.raises(ValueError, match="object_state='gps'.*privileged"):
        TelecatchEnv(object_state="gps", point_cloud=False)


def _rollout(object_state: str, seed: int = 11, steps: int = 25):
    env = TelecatchEnv(object="cookie", object_state=object_state, point_cloud=True, render_mode=None)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    observed, privileged, clouds = [obs["environment_state"]], [env.environment_state()], [obs["point_cloud"]]
    for _ in range(steps):
        obs, *_ = env.step(rng.uniform(-0.3, 0.3, env.n_actions).astype(np.float32))
        observed.append(obs["environment_state"])
        privileged.append(env.environment_state())
        clouds.append(obs["point_cloud"])
    env.close()
    return env, np.array(observed), np.array(privileged), np.array(clouds)


def test_every_setting_gives_the_same_episode_and_only_the_observation_differs():
    runs = {m: _rollout(m) for m in ("privileged", "tracked", "none")}
    _, obs_p, priv_p, clouds_p = runs["privileged"]
    np.testing.assert_array_equal(obs_p, priv_p.astype(np.float32))
    for mode, (env, obs, priv, clouds) in runs.items():
        np.testing.assert_array_equal(priv, priv_p)         # the same launch, randomisation and physics
        np.testing.assert_array_equal(clouds, clouds_p)     # the same cloud draws
        assert obs.shape[1] == len(env.env_state_names) == env.observation_space["environment_state"].shape[0]
        np.testing.assert_array_equal(obs[:, -18:], priv_p[:, 13:31].astype(np.float32))  # palm + tips
    tracked = runs["tracked"][1]
    assert runs["none"][1].shape[1] == 18 and tracked.shape[1] == 24
    err = tracked[3:, 0:3] - priv_p[1:-2, 0:3]     # 2 steps late: compare with the position of t - 2 ...
    held = np.all(np.diff(tracked[:, 0:3], axis=0) == 0, axis=1)[2:]  # ... where that frame was not dropped
    assert np.abs(err[~held]).max() < 0.02 and 0.001 < np.abs(err[~held]).mean() < 0.008  # 4 mm noise


def test_setting_names_and_lerobot_features():
    from lerobot_env_telecatch.configuration_telecatch import TelecatchEnvConfig

    assert env_state_names("privileged") == tuple(ENV_STATE_NAMES)
    assert env_state_names("tracked")[:3] == ("tracked_object_pos_x", "tracked_object_pos_y",
                                                               "tracked_object_pos_z")
    assert env_state_names("none") == tuple(ENV_STATE_NAMES[13:])
    for mode, size in (("privileged", 31), ("tracked", 24), ("none", 18)):
        cfg = TelecatchEnvConfig(object_state=mode)
        assert cfg.features["environment_state"].shape == (size,) and cfg.gym_kwargs["object_state"] == mode
    with pytest.raises(ValueError, match="--env.object_state='x'"):
        TelecatchEnvConfig(object_state="x")


def test_a_policy_setting_is_read_from_its_environment_state_input_size():
    from lerobot.configs import FeatureType, PolicyFeature

    from lerobot_telecatch.policies.runtime import object_state_of

    def feats(n):
        return {"observation.environment_state": PolicyFeature(FeatureType.ENV, (n,))}

    assert [object_state_of(feats(n)) for n in (31, 24, 18)] == ["privileged", "tracked", "none"]
    assert object_state_of({}) == "privileged" and object_state_of(feats(7)) == "privileged"
