"""Q(tau), the paper's Eq. 5, on crafted trajectories."""
from __future__ import annotations

import numpy as np
import pytest

from lerobot_env_telecatch.catch_env import ENV_STATE_NAMES
from lerobot_env_telecatch.config import SuccessConfig
from lerobot_telecatch.expert.quality import (DEFAULT_DELTA, Q, final_distance, no_drop, quality,
                                              quality_from_env_states)

PALM = np.array([0.02, -0.01, 0.55])


def test_default_delta_is_the_papers_success_tolerance():
    assert DEFAULT_DELTA == pytest.approx(0.10)
    assert DEFAULT_DELTA == SuccessConfig().tolerance


def test_held_object_is_accepted():
    v = quality([False] * 50, PALM + [0.0, 0.03, 0.04], PALM)
    assert v.accepted and not v.dropped and v.reason == "kept"
    assert v.final_distance == pytest.approx(0.05)
    assert Q([False] * 50, PALM + [0.0, 0.03, 0.04], PALM) == 1


def test_a_drop_at_any_step_rejects_even_if_the_object_ends_near_the_palm():
    for step in (0, 17, 49):
        flags = [False] * 50
        flags[step] = True
        v = quality(flags, PALM, PALM)  # final distance 0
        assert not v.accepted and v.dropped and v.reason == "dropped"
    # a drop terminates the episode early: a short dropped trajectory is rejected too
    assert Q([False] * 20 + [True], PALM, PALM) == 0


def test_final_distance_threshold_is_strict():
    delta = 0.125  # exactly representable, so "on the threshold" is exact
    palm = np.array([0.25, -0.5, 0.5])
    end_just_inside = palm + [delta - 1e-6, 0.0, 0.0]
    end_on_threshold = palm + [0.0, 0.0, delta]
    end_far = PALM + [0.3, 0.2, -0.05]
    assert quality([False] * 10, end_just_inside, palm, delta).accepted
    assert final_distance(end_on_threshold, palm) == delta
    assert not quality([False] * 10, end_on_threshold, palm, delta).accepted
    v = quality([False] * 10, end_far, PALM, delta)
    assert not v.accepted and not v.dropped and v.reason == "too_far"
    assert v.final_distance == pytest.approx(np.linalg.norm([0.3, 0.2, -0.05]))
    # the same trajectory passes with a looser delta
    assert quality([False] * 10, end_far, PALM, delta=0.5).accepted


def test_only_the_final_position_matters():
    """A trajectory that passes far from the palm mid-way but ends in it is kept (Eq. 5 looks at T only)."""
    T = 40
    traj_obj = np.linspace(PALM + [0.5, 0.0, 0.4], PALM + [0.0, 0.0, 0.03], T)
    flags = [False] * T
    assert quality(flags, traj_obj[-1], PALM).accepted
    assert not quality(flags, traj_obj[T // 2], PALM).accepted


def test_from_environment_state_uses_the_named_entries():
    s = np.zeros(len(ENV_STATE_NAMES))
    s[ENV_STATE_NAMES.index("palm_pos_x"):ENV_STATE_NAMES.index("palm_pos_z") + 1] = PALM
    obj = PALM + [0.06, 0.0, 0.0]
    s[ENV_STATE_NAMES.index("object_pos_x"):ENV_STATE_NAMES.index("object_pos_z") + 1] = obj
    # fingertips / velocities far away must not matter
    s[ENV_STATE_NAMES.index("thumb_tip_pos_x")] = 9.0
    s[ENV_STATE_NAMES.index("object_lin_vel_z")] = -3.0
    v = quality_from_env_states([False] * 5, s)
    assert v.accepted and v.final_distance == pytest.approx(0.06)
    assert not quality_from_env_states([False] * 5, s, delta=0.05).accepted
    with pytest.raises(ValueError):
        quality_from_env_states([False], s[:30])


def test_edge_cases():
    assert not no_drop([])  # no frames: nothing was caught
    assert no_drop(np.zeros(3, bool)) and not no_drop(np.array([0, 0, 1], bool))
    assert final_distance([1, 2, 3], [1, 2, 3]) == 0.0
    with pytest.raises(ValueError):
        quality([False], PALM, PALM, delta=0.0)
    with pytest.raises(ValueError):
        quality([False], PALM, PALM, delta=-0.1)
    assert quality([False], PALM, PALM).as_dict()["reason"] == "kept"
