"""Success and drop: the pure threshold functions at their boundaries, the config's validation, and
scripted episodes in the real env (a ball resting in a closing ShadowHand succeeds; a ball released
beside the hand is a drop that ends the episode)."""
from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from lerobot_env_telecatch import ENV_ID
from lerobot_env_telecatch import sim_state as S
from lerobot_env_telecatch.actions import from_ctrl
from lerobot_env_telecatch.config import CatchConfig, LaunchConfig, SuccessConfig
from lerobot_env_telecatch.success import (is_dropped, is_holding, is_success, object_palm_distance,
                                           update_hold_streak)

CFG = SuccessConfig()
EPS = 1e-9


# ---- the thresholds, defined once

def test_success_thresholds_are_the_documented_ones():
    assert CFG.tolerance == 0.10   # the paper's successTolerance (m)
    assert CFG.contact_distance == 0.005  # a hand geom this close (m) counts as touching
    assert CFG.hold_steps == 10    # final control steps the object must be held
    assert CFG.drop_below == 0.10  # m below the palm's reset height
    assert CatchConfig().success == CFG and CatchConfig().episode_steps == 50 and CatchConfig().control_hz == 60


def test_object_palm_distance():
    assert object_palm_distance(np.array([0.0, 0.0, 0.0]), np.array([0.3, 0.4, 0.0])) == pytest.approx(0.5)
    assert object_palm_distance([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 0.0
    assert isinstance(object_palm_distance([0, 0, 1], [0, 0, 0]), float)


@pytest.mark.parametrize("object_z, floor, expected", [
    (0.40, False, False),               # exactly drop_below under the reset palm height: not yet
    (0.40 - EPS, False, True),          # just below: dropped
    (0.45, False, False),
    (0.80, False, False),               # high above (in flight) is not a drop
    (0.45, True, True),                 # touching the floor is a drop wherever the object is
])
def test_is_dropped_boundaries(object_z, floor, expected):
    assert is_dropped(object_z, palm_z_at_reset=0.50, touches_floor=floor, cfg=CFG) is expected


def test_is_dropped_uses_the_configured_margin():
    loose = replace(CFG, drop_below=0.3)
    assert not is_dropped(0.25, 0.5, False, loose) and is_dropped(0.2 - EPS, 0.5, False, loose)


@pytest.mark.parametrize("contacts, distance, expected", [
    (1, 0.0, True),
    (1, CFG.tolerance - EPS, True),
    (1, CFG.tolerance, False),          # strictly within the tolerance
    (5, CFG.tolerance + EPS, False),
    (0, 0.0, False),                    # near the palm but not touching the hand
    (0, 0.05, False),
])
def test_is_holding_boundaries(contacts, distance, expected):
    assert is_holding(contacts, distance, CFG) is expected


def test_hold_streak_counts_consecutive_holding_steps():
    streak = 0
    for holding, expected in [(True, 1), (True, 2), (False, 0), (True, 1), (True, 2), (True, 3)]:
        streak = update_hold_streak(streak, holding)
        assert streak == expected


@pytest.mark.parametrize("streak, dropped, step, expected", [
    (CFG.hold_steps, False, 50, True),
    (50, False, 50, True),
    (CFG.hold_steps - 1, False, 50, False),  # held one step too few
    (CFG.hold_steps, True, 50, False),       # dropped earlier: never a success
    (CFG.hold_steps, False, 49, False),      # decided only at the end of the episode
    (0, False, 50, False),
])
def test_is_success_boundaries(streak, dropped, step, expected):
    assert is_success(streak, dropped, step, episode_steps=50, cfg=CFG) is expected


def test_catch_config_validation_names_the_problem():
    with pytest.raises(ValueError, match="episode_steps=10 must exceed success.hold_steps=10"):
        CatchConfig(episode_steps=10)
    with pytest.raises(ValueError, match="launch.mode='sideways'"):
        CatchConfig(launch=LaunchConfig(mode="sideways"))
    with pytest.raises(ValueError, match="physics_dt"):
        CatchConfig(physics_dt=1.0 / 250.0)
    with pytest.raises(ValueError, match="n_points=0"):
        CatchConfig(n_points=0)
    assert CatchConfig().substeps == 5


# ---- scripted episodes in the real env

FINGERS = ("FF", "MF", "RF", "LF")
BALL_RADIUS = 0.035


def _closed_shadow_action(env) -> np.ndarray:
    """Normalised action: base at its mid pose, the four fingers' three flexion joints at 1.4 rad (a
    closed cup), thumb rotated across the palm (THJ4 = 1.0 rad); other hand actuators mid-range."""
    u = env.unwrapped
    ctrl = 0.5 * (u.idx.ctrl_low + u.idx.ctrl_high)
    names = u.action_names
    for finger in FINGERS:
        for joint in "321":
            ctrl[names.index(f"robot0:A_{finger}J{joint}")] = 1.4
    ctrl[names.index("robot0:A_THJ4")] = 1.0
    ctrl = np.clip(ctrl, u.idx.ctrl_low, u.idx.ctrl_high)
    return from_ctrl(ctrl, u.idx.ctrl_low, u.idx.ctrl_high)


@pytest.mark.parametrize("randomize, seed", [(False, 0), (True, 2), (True, 1)],
                         ids=["nominal", "randomised", "randomised-contact-flicker"])
def test_ball_resting_in_a_closing_shadow_hand_is_a_success(randomize, seed):
    """Reset, put the ball on the palm at rest, close the fingers, step to the end: success.

    "randomised-contact-flicker": the ball stays in the closed hand all episode (5 cm from the palm) but,
    counting only touching contacts, at one sampled instant near the end it is 0.01 mm off every hand
    geom and a 0-contact step would reset the hold streak (guards ``SuccessConfig.contact_distance``).
    """
    env = gym.make(ENV_ID, hand="shadow", object="ball", launch_mode="drop", point_cloud=False,
                   randomize=randomize, render_mode=None)
    env.reset(seed=seed)
    u = env.unwrapped
    palm = S.palm_pos(u.data, u.idx)
    u._place_object(palm + [0.0, 0.0, BALL_RADIUS + 0.001], [1, 0, 0, 0], np.zeros(3), np.zeros(3))
    closed = _closed_shadow_action(env)
    start = np.zeros(env.action_space.shape)
    trace = []
    for step in range(1, u.cfg.episode_steps + 1):
        action = start + (closed - start) * min(1.0, step / 5)  # close the fingers over 5 steps
        _, _, terminated, truncated, info = env.step(action)
        trace.append((info["n_hand_contacts"], round(info["object_palm_distance"], 3), info["dropped"]))
        assert not terminated, f"the ball was dropped at step {step}: {trace}"
        if step < u.cfg.episode_steps:
            assert not truncated and info["is_success"] is False
    assert truncated
    assert info["is_success"] is True, f"not held over the final steps: (contacts, distance, dropped) {trace[-12:]}"
    assert info["hold_streak"] >= u.cfg.success.hold_steps and not info["dropped"]
    env.close()


@pytest.mark.parametrize("hand", ["shadow", "linker16"])
def test_ball_released_beside_the_hand_is_a_drop(hand):
    env = gym.make(ENV_ID, hand=hand, object="ball", launch_mode="drop", point_cloud=False, randomize=False,
                   render_mode=None)
    env.reset(seed=0)
    u = env.unwrapped
    palm = S.palm_pos(u.data, u.idx)
    u._place_object(palm + [0.0, 0.25, 0.0], [1, 0, 0, 0], np.zeros(3), np.zeros(3))  # 25 cm to the side
    zero = np.zeros(env.action_space.shape)
    for step in range(1, u.cfg.episode_steps + 1):
        _, reward, terminated, truncated, info = env.step(zero)
        assert info["n_hand_contacts"] == 0
        assert info["dropped"] is terminated  # the drop ends the episode on the step it happens
        if terminated:
            break
    # free fall of drop_below = 0.1 m takes ~0.14 s, i.e. ~9 control steps at 60 Hz
    assert terminated and not truncated and 6 <= step <= 14, step
    assert info["dropped"] is True and info["is_success"] is False
    assert info["reward_terms"]["drop"] == pytest.approx(-100.0)
    env.close()


# ---- "touching": hand geoms within contact_distance count, but only real contact pushes

def _resting_env():
    env = gym.make(ENV_ID, hand="shadow", object="ball", launch_mode="drop", point_cloud=False, randomize=False,
                   render_mode=None)
    env.reset(seed=0)
    return env, env.unwrapped


def test_objects_rest_on_surfaces_without_an_air_gap():
    env, u = _resting_env()
    u._place_object([0.35, 0.35, 0.10], [1, 0, 0, 0], np.zeros(3), np.zeros(3))  # over the floor, far from the hand
    mujoco.mj_step(u.model, u.data, 300)
    height = u.data.qpos[u.idx.object_qpos + 2] - BALL_RADIUS
    assert abs(height) < 1e-3, f"the ball rests {height * 1000:.2f} mm above the floor"
    env.close()


def _gap_to_hand(u) -> float:
    og = int(u.idx.object_geoms[0])
    hand = np.flatnonzero(u.idx.hand_geom_mask & ((u.model.geom_contype | u.model.geom_conaffinity) > 0))
    return min(mujoco.mj_geomDistance(u.model, u.data, og, int(g), 0.05, None) for g in hand)


@pytest.mark.parametrize("gap, touching", [(0.003, True), (0.008, False)])
def test_a_near_contact_counts_as_touching_but_exerts_no_force(gap, touching):
    env, u = _resting_env()
    palm = S.palm_pos(u.data, u.idx)
    pos = palm + [0.0, 0.0, BALL_RADIUS + 0.01]
    for _ in range(6):  # raise / lower until the surface gap to the nearest hand geom is ``gap``
        u._place_object(pos, [1, 0, 0, 0], np.zeros(3), np.zeros(3))
        pos[2] += gap - _gap_to_hand(u)
    u._place_object(pos, [1, 0, 0, 0], np.zeros(3), np.zeros(3))
    assert _gap_to_hand(u) == pytest.approx(gap, abs=2e-4)
    n_hand, on_floor = S.contacts(u.data, u.idx)
    assert (n_hand > 0) is touching and not on_floor
    z_acc = u.data.qacc[u.idx.object_dof + 2]
    assert z_acc == pytest.approx(-9.81, abs=0.05), "a hand geom pushes the ball across an air gap"
    env.close()
