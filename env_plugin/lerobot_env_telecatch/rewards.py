"""The paper's catching reward (Eq. 3) with the Appendix terms and coefficients.

Each term is a pure function of arrays. Batched inputs work too: the last axis is the vector axis
(positions ``(..., 3)``, fingertips ``(..., M, 3)``). Rewards are returned as positive "reward" or
"penalty" magnitudes exactly as in the Appendix; ``total_reward`` applies the signs of Eq. 3.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class RewardCoefficients:
    """Appendix table 'Reward components and coefficients'."""

    dist: float = 10.0          # lambda_dist,      hand-object distance reward
    rot: float = 0.1            # lambda_rot,       object orientation reward
    ftip_dist: float = 10.0     # lambda_ftip-dist, fingertip-object distance reward
    lin: float = 0.3            # lambda_lin,       fingertip linear velocity penalty
    ang: float = 0.03           # lambda_ang,       fingertip angular velocity penalty
    act: float = 2e-4           # lambda_act,       action penalty
    torque: float = 2e-4        # lambda_torque,    torque penalty
    power: float = 2e-4         # lambda_power,     power (work) penalty
    drop: float = 1.0           # lambda_drop,      one-time drop penalty

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


DROP_PENALTY = 100.0  # P_drop (Appendix)


def hand_object_distance(palm_pos, object_pos):
    """R_dist = -||p_hand - p_obj||_2."""
    return -np.linalg.norm(np.asarray(palm_pos) - np.asarray(object_pos), axis=-1)


def object_orientation(object_quat, target_quat):
    """R_rot = -||q_obj - q_target||, taking the sign of q that is closer (q and -q are one rotation)."""
    q, t = np.asarray(object_quat), np.asarray(target_quat)
    return -np.minimum(np.linalg.norm(q - t, axis=-1), np.linalg.norm(q + t, axis=-1))


def fingertip_object_distance(fingertip_pos, object_pos):
    """R_ftip-dist = -(1/M) sum_i ||p_tip,i - p_obj||_2; fingertip_pos (..., M, 3)."""
    tips, obj = np.asarray(fingertip_pos), np.asarray(object_pos)
    return -np.linalg.norm(tips - obj[..., None, :], axis=-1).mean(axis=-1)


def fingertip_lin_vel_penalty(fingertip_lin_vel):
    """P_ftip-linvel = (1/M) sum_i ||v_tip,i||_2."""
    return np.linalg.norm(np.asarray(fingertip_lin_vel), axis=-1).mean(axis=-1)


def fingertip_ang_vel_penalty(fingertip_ang_vel):
    """P_ftip-angvel = (1/M) sum_i ||w_tip,i||_2."""
    return np.linalg.norm(np.asarray(fingertip_ang_vel), axis=-1).mean(axis=-1)


def action_penalty(action):
    """P_action = ||a_t||_2^2."""
    return np.square(np.asarray(action)).sum(axis=-1)


def torque_penalty(torque):
    """P_torque = ||tau_t||_2^2."""
    return np.square(np.asarray(torque)).sum(axis=-1)


def power_penalty(torque, joint_vel):
    """P_power (the Appendix's work penalty) = sum_j |tau_j * theta_dot_j|."""
    return np.abs(np.asarray(torque) * np.asarray(joint_vel)).sum(axis=-1)


def drop_penalty(dropped_this_step):
    """P_drop = 100, paid once: on the step the object is first dropped."""
    return np.where(np.asarray(dropped_this_step, dtype=bool), DROP_PENALTY, 0.0)


def reward_terms(*, palm_pos, object_pos, object_quat, target_quat, fingertip_pos, fingertip_lin_vel,
                 fingertip_ang_vel, action, torque, joint_vel, dropped_this_step) -> dict[str, np.ndarray]:
    """Every term of Eq. 3, unweighted, keyed by the coefficient names of ``RewardCoefficients``."""
    return {
        "dist": hand_object_distance(palm_pos, object_pos),
        "rot": object_orientation(object_quat, target_quat),
        "ftip_dist": fingertip_object_distance(fingertip_pos, object_pos),
        "lin": fingertip_lin_vel_penalty(fingertip_lin_vel),
        "ang": fingertip_ang_vel_penalty(fingertip_ang_vel),
        "act": action_penalty(action),
        "torque": torque_penalty(torque),
        "power": power_penalty(torque, joint_vel),
        "drop": drop_penalty(dropped_this_step),
    }


REWARD_SIGNS = {"dist": 1.0, "rot": 1.0, "ftip_dist": 1.0, "lin": -1.0, "ang": -1.0,
                "act": -1.0, "torque": -1.0, "power": -1.0, "drop": -1.0}


def weighted_terms(terms: dict, coeffs: RewardCoefficients = RewardCoefficients()) -> dict[str, np.ndarray]:
    """lambda * (+R or -P) for each term: the summands of Eq. 3."""
    c = coeffs.as_dict()
    return {k: REWARD_SIGNS[k] * c[k] * np.asarray(v) for k, v in terms.items()}


def total_reward(terms: dict, coeffs: RewardCoefficients = RewardCoefficients()):
    """Eq. 3: R = sum of the weighted terms."""
    return sum(weighted_terms(terms, coeffs).values())
