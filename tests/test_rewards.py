"""The catching reward (the paper's Eq. 3 with the Appendix terms and coefficients): every term against
a hand-computed value, the coefficients, the sign convention of the total, and the env's per-step
reward against the same terms recomputed from the simulator state."""
from __future__ import annotations

import math
from dataclasses import fields

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from lerobot_env_telecatch import ENV_ID
from lerobot_env_telecatch import sim_state as S
from lerobot_env_telecatch.rewards import (DROP_PENALTY, REWARD_SIGNS, RewardCoefficients, action_penalty,
                                           drop_penalty, fingertip_ang_vel_penalty, fingertip_lin_vel_penalty,
                                           fingertip_object_distance, hand_object_distance, object_orientation,
                                           power_penalty, reward_terms, torque_penalty, total_reward,
                                           weighted_terms)
from lerobot_env_telecatch.scene import N_BASE

PAPER = {"dist": 10.0, "rot": 0.1, "ftip_dist": 10.0, "lin": 0.3, "ang": 0.03, "act": 2e-4, "torque": 2e-4,
         "power": 2e-4, "drop": 1.0}
REWARDS = ("dist", "rot", "ftip_dist")                            # + lambda * R  (R <= 0)
PENALTIES = ("lin", "ang", "act", "torque", "power", "drop")       # - lambda * P  (P >= 0)

# five fingertips at distances 1, 2, 3, 4, 5 m from the object at the origin (mean 3)
TIPS = np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 3.0], [-4.0, 0, 0], [0, -3.0, 4.0]])


def test_coefficients_are_the_papers():
    assert RewardCoefficients().as_dict() == PAPER
    assert [f.name for f in fields(RewardCoefficients)] == list(PAPER)
    assert DROP_PENALTY == 100.0
    assert REWARD_SIGNS == {**{k: 1.0 for k in REWARDS}, **{k: -1.0 for k in PENALTIES}}


def test_hand_object_distance():
    assert hand_object_distance([1.0, 2.0, 3.0], [4.0, 6.0, 3.0]) == pytest.approx(-5.0)
    assert hand_object_distance([0.2, 0.0, 0.5], [0.2, 0.0, 0.5]) == 0.0


def test_object_orientation_is_sign_invariant():
    q = np.array([1.0, 0.0, 0.0, 0.0])
    half = math.radians(60) / 2  # 60 degrees about x
    t = np.array([math.cos(half), math.sin(half), 0.0, 0.0])
    expected = -math.sqrt((1 - math.cos(half)) ** 2 + math.sin(half) ** 2)
    assert object_orientation(q, t) == pytest.approx(expected)
    assert object_orientation(q, -t) == pytest.approx(expected)   # -t is the same rotation
    assert object_orientation(-q, q) == 0.0
    assert object_orientation(q, [0.0, 1.0, 0.0, 0.0]) == pytest.approx(-math.sqrt(2))  # 180 degrees


def test_fingertip_object_distance_is_the_mean_over_fingertips():
    assert fingertip_object_distance(TIPS, [0.0, 0.0, 0.0]) == pytest.approx(-3.0)
    assert fingertip_object_distance(TIPS + 0.5, [0.5, 0.5, 0.5]) == pytest.approx(-3.0)


def test_fingertip_velocity_penalties_are_mean_norms():
    assert fingertip_lin_vel_penalty(TIPS) == pytest.approx(3.0)
    assert fingertip_ang_vel_penalty(2 * TIPS) == pytest.approx(6.0)
    assert fingertip_lin_vel_penalty(np.zeros((5, 3))) == 0.0


def test_action_torque_and_power_penalties():
    assert action_penalty([1.0, -2.0, 2.0]) == pytest.approx(9.0)        # ||a||^2
    assert torque_penalty([3.0, 4.0]) == pytest.approx(25.0)             # ||tau||^2
    assert power_penalty([1.0, -2.0, 0.5], [3.0, 4.0, -2.0]) == pytest.approx(3.0 + 8.0 + 1.0)  # sum |tau qd|


def test_drop_penalty_is_paid_once_on_the_drop_step():
    assert drop_penalty(True) == 100.0 and drop_penalty(False) == 0.0
    np.testing.assert_array_equal(drop_penalty(np.array([False, True, False])), [0.0, 100.0, 0.0])


def test_batched_inputs_keep_the_batch_axis():
    rng = np.random.default_rng(0)
    palm, obj = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    tips = rng.normal(size=(4, 5, 3))
    np.testing.assert_allclose(hand_object_distance(palm, obj), [hand_object_distance(p, o) for p, o in zip(palm, obj)])
    np.testing.assert_allclose(fingertip_object_distance(tips, obj),
                               [fingertip_object_distance(t, o) for t, o in zip(tips, obj)])
    assert fingertip_lin_vel_penalty(tips).shape == (4,) and action_penalty(tips[:, 0]).shape == (4,)


def _example_terms(dropped: bool = True) -> dict:
    q = np.array([1.0, 0.0, 0.0, 0.0])
    return reward_terms(
        palm_pos=[0.0, 0.0, 0.0], object_pos=[0.0, 0.3, 0.4], object_quat=q, target_quat=[0.0, 1.0, 0.0, 0.0],
        fingertip_pos=TIPS + [0.0, 0.3, 0.4], fingertip_lin_vel=TIPS, fingertip_ang_vel=2 * TIPS,
        action=[1.0, -2.0, 2.0], torque=[3.0, 4.0], joint_vel=[1.0, -1.0], dropped_this_step=dropped)


def test_total_reward_is_eq3_by_hand():
    terms = _example_terms()
    # unweighted: R_dist -0.5, R_rot -sqrt2, R_ftip -3, P_lin 3, P_ang 6, P_act 9, P_torque 25, P_power 7, P_drop 100
    expected = (10.0 * -0.5 + 0.1 * -math.sqrt(2) + 10.0 * -3.0
                - 0.3 * 3.0 - 0.03 * 6.0 - 2e-4 * 9.0 - 2e-4 * 25.0 - 2e-4 * 7.0 - 1.0 * 100.0)
    assert total_reward(terms) == pytest.approx(expected)
    weighted = weighted_terms(terms)
    assert set(weighted) == set(PAPER)
    assert weighted["drop"] == pytest.approx(-100.0) and weighted["dist"] == pytest.approx(-5.0)
    assert weighted["power"] == pytest.approx(-2e-4 * 7.0)
    assert total_reward(terms) == pytest.approx(sum(weighted.values()))
    # other coefficients are honoured
    only_dist = RewardCoefficients(**{k: (1.0 if k == "dist" else 0.0) for k in PAPER})
    assert total_reward(terms, only_dist) == pytest.approx(-0.5)


def test_sign_convention_every_summand_is_non_positive_and_zero_is_perfect():
    for dropped in (False, True):
        for key, value in weighted_terms(_example_terms(dropped)).items():
            assert value <= 0.0, key
    q = [0.0, 0.0, 0.0, 1.0]
    perfect = reward_terms(palm_pos=[0.1, 0.2, 0.5], object_pos=[0.1, 0.2, 0.5], object_quat=q, target_quat=q,
                           fingertip_pos=np.tile([0.1, 0.2, 0.5], (5, 1)), fingertip_lin_vel=np.zeros((5, 3)),
                           fingertip_ang_vel=np.zeros((5, 3)), action=np.zeros(20), torque=np.zeros(20),
                           joint_vel=np.zeros(20), dropped_this_step=False)
    assert total_reward(perfect) == 0.0
    # moving away, spinning, pushing or dropping each lowers the reward
    base = _example_terms(dropped=False)
    for key in PAPER:
        worse = dict(base)
        worse[key] = base[key] - 1.0 if key in REWARDS else base[key] + 1.0
        assert total_reward(worse) < total_reward(base), key


# ---- the env's reward is Eq. 3 of its own state

def _tip_velocities(model, data, idx):
    lin, ang = [], []
    res = np.zeros(6)
    for site in idx.fingertip_sites:
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, int(site), res, 0)
        ang.append(res[:3].copy())
        lin.append(res[3:].copy())
    return np.array(lin), np.array(ang)


def test_env_reward_terms_match_the_simulator_state():
    env = gym.make(ENV_ID, hand="linker20", object="teapot", point_cloud=False, render_mode=None)
    env.reset(seed=2)
    u = env.unwrapped
    rng = np.random.default_rng(1)
    for _ in range(12):
        action = rng.uniform(-1.2, 1.2, size=env.action_space.shape)  # some entries outside [-1, 1]
        _, reward, terminated, _, info = env.step(action)
        m, d, idx = u.model, u.data, u.idx
        palm, obj = d.site_xpos[idx.palm_site], d.qpos[idx.object_qpos: idx.object_qpos + 3]
        tips = d.site_xpos[idx.fingertip_sites]
        quat = d.qpos[idx.object_qpos + 3: idx.object_qpos + 7]
        lin, ang = _tip_velocities(m, d, idx)
        force, vel = d.actuator_force[N_BASE:], d.actuator_velocity[N_BASE:]
        t = u.target_quat
        expected = {
            "dist": -10.0 * np.linalg.norm(palm - obj),
            "rot": -0.1 * min(np.linalg.norm(quat - t), np.linalg.norm(quat + t)),
            "ftip_dist": -10.0 * np.mean(np.linalg.norm(tips - obj, axis=1)),
            "lin": -0.3 * np.mean(np.linalg.norm(lin, axis=1)),
            "ang": -0.03 * np.mean(np.linalg.norm(ang, axis=1)),
            "act": -2e-4 * np.sum(action[N_BASE:] ** 2),   # the hand actuators' commands
            "torque": -2e-4 * np.sum(force ** 2),
            "power": -2e-4 * np.sum(np.abs(force * vel)),
            "drop": -100.0 if (terminated and info["dropped"]) else 0.0,
        }
        got = info["reward_terms"]
        assert set(got) == set(expected)
        for key, value in expected.items():
            assert got[key] == pytest.approx(value, rel=1e-6, abs=1e-9), key
        assert reward == pytest.approx(sum(got.values()), rel=1e-9, abs=1e-9)
        assert got["dist"] == pytest.approx(-10.0 * info["object_palm_distance"])
        if terminated:
            break
    env.close()


def test_env_pays_the_drop_penalty_exactly_once():
    env = gym.make(ENV_ID, hand="shadow", object="cookie", launch_mode="drop", point_cloud=False,
                   randomize=False, render_mode=None)
    env.reset(seed=0)
    u = env.unwrapped
    u._place_object(S.palm_pos(u.data, u.idx) + [0.25, 0.0, 0.0], [1, 0, 0, 0], np.zeros(3), np.zeros(3))
    drops = []
    for _ in range(u.cfg.episode_steps):
        _, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        drops.append(info["reward_terms"]["drop"])
        if terminated or truncated:
            break
    assert terminated and info["dropped"]
    assert drops[-1] == -100.0 and all(x == 0.0 for x in drops[:-1])
    assert reward < -100.0  # the drop step's total includes the penalty (plus the negative distance terms)
    env.close()
