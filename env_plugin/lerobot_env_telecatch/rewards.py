"""The paper's catching reward (Eq. 3) with the Appendix terms and coefficients.

Each term is a pure function of arrays. Batched inputs work too: the last axis is the vector axis
(positions ``(..., 3)``, fingertips ``(..., M, 3)``). Rewards are returned as positive "reward" or
"penalty" magnitudes exactly as in the Appendix; ``total_reward`` applies the signs of Eq. 3.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property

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
        return dict(self._as_dict)  # a fresh copy: callers may edit it

    @cached_property
    def _as_dict(self) -> dict[str, float]:  # dataclasses.asdict is slow; the dataclass is frozen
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


class FusedReward:
    """Eq. 3 for the env's step: the same numbers as ``total_reward`` / ``weighted_terms`` of
    ``reward_terms`` (bit for bit; tests/test_env_fast_paths.py), with far fewer numpy calls.

    The 3- and 4-vectors are handled as Python floats, in the order numpy evaluates them (a norm is
    ``sqrt(add.reduce(x * x))`` and numpy adds rows of fewer than 8 elements left to right; a mean
    is that sum divided by the count); the action-sized sums stay in numpy, on rows of one array.
    """

    def __init__(self, coeffs: RewardCoefficients = RewardCoefficients(), n_actions: int | None = None):
        c = coeffs.as_dict()
        self.names = tuple(REWARD_SIGNS)
        self.weights = tuple(REWARD_SIGNS[k] * c[k] for k in self.names)  # as weighted_terms multiplies
        self._size_buffers(0 if n_actions is None else n_actions)

    def _size_buffers(self, n_actions: int) -> None:
        self._n_act = n_actions
        self._act = np.empty((3, n_actions))  # rows: a^2, tau^2, |tau qdot|
        self._sq_action, self._sq_torque, self._power = self._act  # views of the rows

    def __call__(self, *, palm_pos, object_pos, object_quat, target_quat, fingertip_pos, fingertip_lin_vel,
                 fingertip_ang_vel, action, torque, joint_vel, dropped_this_step) -> tuple[float, dict[str, float]]:
        """(total reward, weighted terms as floats) for one step; arguments as ``reward_terms`` (numpy
        arrays or nested lists of floats; action, torque and joint_vel as 1-D numpy arrays)."""
        vecs = (v.tolist() if isinstance(v, np.ndarray) else v
                for v in (palm_pos, object_pos, object_quat, target_quat, fingertip_pos, fingertip_lin_vel,
                          fingertip_ang_vel))
        return self.from_lists(*vecs, np.asarray(action, dtype=float), np.asarray(torque, dtype=float),
                               np.asarray(joint_vel, dtype=float), dropped_this_step)

    def from_lists(self, palm, obj, quat, target, tips, lin, ang, action, torque, joint_vel,
                   dropped_this_step) -> tuple[float, dict[str, float]]:
        """``__call__`` with positional arguments: the small vectors as lists of floats (tips, lin,
        ang: one [x, y, z] per fingertip), action, torque and joint_vel as float64 numpy arrays."""
        sqrt = math.sqrt
        o0, o1, o2 = obj
        # sums of norms (>= 0): starting from 0.0 instead of the first element changes nothing
        s_tip = s_lin = s_ang = 0.0
        for (x, y, z), (u, v, w), (e, f, g) in zip(tips, lin, ang):
            x, y, z = x - o0, y - o1, z - o2
            s_tip += sqrt(x * x + y * y + z * z)
            s_lin += sqrt(u * u + v * v + w * w)
            s_ang += sqrt(e * e + f * f + g * g)
        return self._combine(palm, obj, quat, target, s_tip, s_lin, s_ang, len(tips), action, torque, joint_vel,
                             dropped_this_step)

    def from_tip_rows(self, palm, obj, quat, target, tips, cvel, com, action, torque, joint_vel,
                      dropped_this_step) -> tuple[float, dict[str, float]]:
        """``from_lists`` with the fingertip velocities computed on the way, as
        ``mj_objectVelocity`` computes them (the same float operations as ``mju_cross``): ``tips`` = the
        fingertip site positions as one flat list (x, y, z per tip), ``cvel`` = their bodies' ``cvel``
        rows as one flat list (6 per tip), ``com`` = [x, y, z], the subtree centre of mass of their
        common kinematic tree."""
        sqrt = math.sqrt
        o0, o1, o2 = obj
        c0, c1, c2 = com
        s_tip = s_lin = s_ang = 0.0
        n_tips = 0
        for (p0, p1, p2), (w0, w1, w2, v0, v1, v2) in zip(zip(*[iter(tips)] * 3), zip(*[iter(cvel)] * 6)):
            d0, d1, d2 = p0 - c0, p1 - c1, p2 - c2  # v_site = v_com - (p_site - p_com) x w
            u, v, w = v0 - (d1 * w2 - d2 * w1), v1 - (d2 * w0 - d0 * w2), v2 - (d0 * w1 - d1 * w0)
            x, y, z = p0 - o0, p1 - o1, p2 - o2
            s_tip += sqrt(x * x + y * y + z * z)
            s_lin += sqrt(u * u + v * v + w * w)
            s_ang += sqrt(w0 * w0 + w1 * w1 + w2 * w2)
            n_tips += 1
        return self._combine(palm, obj, quat, target, s_tip, s_lin, s_ang, n_tips, action, torque, joint_vel,
                             dropped_this_step)

    def _combine(self, palm, obj, quat, target, s_tip, s_lin, s_ang, n_tips, action, torque, joint_vel,
                 dropped_this_step) -> tuple[float, dict[str, float]]:
        """The terms from the palm, object and fingertip sums, weighted and added up."""
        sqrt = math.sqrt
        o0, o1, o2 = obj
        p0, p1, p2 = palm
        x, y, z = p0 - o0, p1 - o1, p2 - o2
        dist = -sqrt(x * x + y * y + z * z)
        q0, q1, q2, q3 = quat
        t0, t1, t2, t3 = target
        a0, a1, a2, a3 = q0 - t0, q1 - t1, q2 - t2, q3 - t3
        b0, b1, b2, b3 = q0 + t0, q1 + t1, q2 + t2, q3 + t3
        qn0 = sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
        qn1 = sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
        rot = -(qn0 if (qn0 < qn1 or qn0 != qn0) else qn1)  # np.minimum, NaN included
        if len(action) != self._n_act:
            self._size_buffers(len(action))
        multiply = np.multiply
        multiply(action, action, self._sq_action)
        multiply(torque, torque, self._sq_torque)
        multiply(torque, joint_vel, self._power)
        np.abs(self._power, self._power)
        sq_act, sq_torque, power = np.add.reduce(self._act, -1).tolist()
        terms = (dist, rot, -(s_tip / n_tips), s_lin / n_tips, s_ang / n_tips, sq_act, sq_torque, power,
                 DROP_PENALTY if dropped_this_step else 0.0)
        weighted = {}
        total = 0
        for name, wt, t in zip(self.names, self.weights, terms):
            x = wt * t
            weighted[name] = x
            total += x
        return float(total), weighted
