"""The synthetic operator's two catching skills (see ``synthetic_operator.py``), as mixins of
``SyntheticOperator``: they read its profile and episode errors and update its episode state (the fields
``SyntheticOperator.reset`` sets), ending each tick with ``frame_angles`` / ``frame_wrist`` set.

- ``ExpertSkill``: the trained RL expert acting on the scene as the operator perceives it;
- ``HeuristicSkill``: ballistic landing prediction, wrist to the catch point, pre-shape, close on time.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.geometry import rpy_to_quat
from .operator_models import (FLEX_MASK, GRAVITY, OBJ_ANG, OBJ_POS, OBJ_QUAT, OBJ_VEL, PALM_POS, TIPS, ballistic,
                              closing_level, cushion_distance, hand_pose_from_level, time_to_height)
from .retarget import N_BASE, WristPose


class ExpertObservation:
    """Entries of the expert's privileged observation (``expert.observations``) for one hand: where the
    object-dependent parts are, and how to build the vector from an env observation dict."""

    def __init__(self, n_hand_joints: int, n_actions: int, n_objects: int):
        self.j, self.a, self.n_objects = n_hand_joints, n_actions, n_objects
        o = N_BASE + 2 * n_hand_joints
        self.obj_palm, self.quat, self.lin, self.ang = slice(o, o + 3), slice(o + 3, o + 7), slice(o + 7, o + 10), \
            slice(o + 10, o + 13)
        self.palm_base, self.tips = slice(o + 13, o + 16), slice(o + 16, o + 31)
        self.prev = slice(o + 31, o + 31 + n_actions)
        self.time = o + 31 + n_actions
        self.dim = self.time + 1 + n_objects

    def from_dict(self, env_state: np.ndarray, agent_pos: np.ndarray, hand_qvel: np.ndarray, prev_action: np.ndarray,
                  time_fraction: float, slot: int) -> np.ndarray:
        """The same vector as ``privileged_observation(env, ...)`` from what the env observation carries
        (``hand_qvel`` is not in it: the caller estimates it)."""
        from lerobot_env_telecatch.scene import BASE_POS

        obj, palm = env_state[OBJ_POS], env_state[PALM_POS]
        one_hot = np.zeros(self.n_objects)
        if 0 <= slot < self.n_objects:
            one_hot[slot] = 1.0
        parts = [agent_pos[:N_BASE], agent_pos[N_BASE:], 0.1 * hand_qvel, 5.0 * (obj - palm), env_state[OBJ_QUAT],
                 env_state[OBJ_VEL], 0.1 * env_state[OBJ_ANG], 5.0 * (palm - BASE_POS),
                 5.0 * (env_state[TIPS].reshape(5, 3) - obj).ravel(), prev_action, [time_fraction], one_hot]
        return np.concatenate(parts)

    def with_object(self, obs: np.ndarray, env_state_now: np.ndarray, obj_pos: np.ndarray, obj_quat: np.ndarray,
                    obj_vel: np.ndarray, obj_ang: np.ndarray) -> np.ndarray:
        """``obs`` (unclipped or clipped) with every object entry replaced by the given object state, the
        hand (palm, fingertips) staying where it is now."""
        from lerobot_telecatch.expert.observations import OBS_CLIP

        out = np.array(obs, dtype=np.float64)
        out[self.obj_palm] = 5.0 * (obj_pos - env_state_now[PALM_POS])
        out[self.quat] = obj_quat
        out[self.lin] = obj_vel
        out[self.ang] = 0.1 * obj_ang
        out[self.tips] = 5.0 * (env_state_now[TIPS].reshape(5, 3) - obj_pos).ravel()
        return np.clip(out, -OBS_CLIP, OBS_CLIP)


class ExpertSkill:
    """The expert skill: perception -> the expert's intent -> human motion with the error models."""

    def _perceived_object(self, env_state: np.ndarray) -> np.ndarray:
        """(13,) object pos, quat, lin vel, ang vel as the operator believes it now: the state of
        ``reaction_delay_s`` ago (the earliest one before that), ``delay_compensation`` of the delay
        predicted away, per-tick noise and the episode's misjudgement on top."""
        p = self.profile
        delay_ticks = int(round(p.reaction_delay_s / self.dt))
        old = self.history[max(self.tick - delay_ticks, 0)]
        pos, vel = ballistic(old[OBJ_POS], old[OBJ_VEL], p.delay_compensation * delay_ticks * self.dt,
                             floor_z=env_state[PALM_POS][2] + p.catch_height_m)
        pos = pos + self.errors.perception_bias_m
        if p.perception_pos_std_m:
            pos = pos + p.perception_pos_std_m * self.rng.standard_normal(3)
        if p.perception_vel_std_mps:
            vel = vel + p.perception_vel_std_mps * self.rng.standard_normal(3)
        return np.concatenate([pos, old[OBJ_QUAT], vel, old[OBJ_ANG]])

    def expert_observation(self, env_state: np.ndarray, agent_pos: np.ndarray) -> np.ndarray:
        """The expert's observation of the true current scene (no perception model), float64."""
        lay = self.layout
        if self.env is not None:
            from lerobot_telecatch.expert.observations import privileged_observation

            return privileged_observation(self.env, self.intent, self.slot, lay.n_objects).astype(np.float64)
        from lerobot_telecatch.expert.observations import OBS_CLIP

        if len(self.agent_history) >= 2:
            qvel = (self.agent_history[-1][N_BASE:] - self.agent_history[-2][N_BASE:]) / self.dt
        else:
            qvel = np.zeros(lay.j)
        obs = lay.from_dict(env_state, agent_pos, qvel, self.intent, self.tick / self.episode_steps, self.slot)
        return np.clip(obs, -OBS_CLIP, OBS_CLIP)

    def _expert_tick(self, env_state: np.ndarray, agent_pos: np.ndarray) -> None:
        p, e, lay = self.profile, self.errors, self.layout
        true_obs = self.expert_observation(env_state, agent_pos)
        seen = self._perceived_object(env_state)
        self.perceived = seen
        obs = lay.with_object(true_obs, env_state, seen[0:3], seen[3:7], seen[7:10], seen[10:13])
        intent = self.expert.act(obs.astype(np.float32))
        self.intent = intent
        from lerobot_env_telecatch.actions import to_ctrl

        ctrl = to_ctrl(intent, self._low, self._high)
        n_now = self.retargeter.robot_to_human_normalised(ctrl[N_BASE:])
        self.intent_history.append(n_now)
        # timing: the finger motion is played shifted against the wrist
        if e.timing_s > 0.0:        # late: what the operator meant timing_s ago
            k = e.timing_s / self.dt
            i0 = self.tick - int(math.floor(k))
            i1 = i0 - 1
            w = k - math.floor(k)
            a = self.intent_history[max(i0, 0)]
            b = self.intent_history[max(i1, 0)]
            fingers = (1.0 - w) * a + w * b
        elif e.timing_s < 0.0:      # early: what the operator will mean |timing_s| from now (anticipated)
            tau = -e.timing_s
            pos, vel = ballistic(seen[0:3], seen[7:10], tau, floor_z=env_state[PALM_POS][2] + p.catch_height_m)
            ahead = lay.with_object(true_obs, env_state, pos, seen[3:7], vel, seen[10:13])
            ahead[lay.time] = min(ahead[lay.time] + tau / (self.episode_steps * self.dt), 1.0)
            ctrl_ahead = to_ctrl(self.expert.act(ahead.astype(np.float32)), self._low, self._high)
            fingers = self.retargeter.robot_to_human_normalised(ctrl_ahead[N_BASE:])
        else:
            fingers = n_now
        self.finger_intent = fingers
        # force: flexion scaled relative to the open pose (spreads / opposition keep their value)
        n = np.where(FLEX_MASK, e.grip * fingers, fingers)
        self.level = float(n[FLEX_MASK].mean())
        tremor = p.tremor_angle_rad * np.sin(2 * np.pi * e.tremor_hz * self.t + e.tremor_phase[3:])
        self.frame_angles = self.true_calibration.angles(n) + tremor
        # wrist: the intent's base targets, the episode's pose offset, the arm's lag, tremor
        target = ctrl[:N_BASE].copy()
        target[:2] += e.pose_xy_m
        target[2] += e.pose_z_m
        target[2] = self.intent_height(target[2])
        target[3:5] += e.orientation_rad
        gain = min(self.dt / max(p.wrist_time_constant_s, 1e-6), 1.0)
        step = (target - self.wrist) * gain
        vmax = p.max_wrist_speed_mps * self.dt
        step[:3] = np.clip(step[:3], -vmax, vmax)
        self.wrist = np.clip(self.wrist + step, self.base_low, self.base_high)
        tremor_pos = p.tremor_pos_m * np.sin(2 * np.pi * e.tremor_hz * self.t + e.tremor_phase[:3])
        base = self.wrist.copy()
        base[:3] += tremor_pos
        self.frame_wrist = self.retargeter.wrist.wrist_pose(base)


class HeuristicSkill:
    """The hand-written skill: plan a catch point and a closing time from each perceived state."""

    def perceive(self) -> np.ndarray | None:
        """The object state the operator believes now: delayed and noisy (None before the first view)."""
        delay_ticks = int(round(self.profile.reaction_delay_s / self.dt))
        seen = self.tick - delay_ticks
        if seen < 0:
            return None
        state = self.history[seen].copy()
        p = self.profile
        state[OBJ_POS] += p.perception_pos_std_m * self.rng.standard_normal(3)
        state[OBJ_VEL] += p.perception_vel_std_mps * self.rng.standard_normal(3)
        return state

    def plan(self, seen: np.ndarray, palm_now: np.ndarray, base_now: np.ndarray) -> None:
        """Heuristic skill: update the catch point and the planned contact/closing time from one
        perceived state."""
        delay = self.profile.reaction_delay_s
        pos, vel = seen[OBJ_POS], seen[OBJ_VEL]
        height = palm_now[2] + self.profile.catch_height_m
        if pos[2] <= height + 0.005:  # at or below catching height: nothing left to predict
            return
        if self.t_close is not None and self.t >= self.t_close:  # committed: the hand is closing
            return
        tau = time_to_height(pos[2], vel[2], height)
        landing = pos[:2] + vel[:2] * tau
        palm_offset = palm_now[:2] - base_now[:2]   # where the palm sits relative to the base origin
        self.target_xy = landing - palm_offset + self.errors.pose_xy_m
        self.contact_vel = np.array([vel[0], vel[1], vel[2] - GRAVITY * tau])
        self.t_contact = (self.t - delay) + tau
        self.t_close = self.t_contact + self.profile.close_offset_s + self.errors.timing_s

    def _move_wrist(self, base_now: np.ndarray) -> None:
        p, e = self.profile, self.errors
        target = np.zeros(6)
        if self.target_xy is not None:
            target[:2] = self.target_xy
            target[2] = p.raise_m
            target[:3] += self.contact_vel * cushion_distance(
                self.t - (self.t_contact - p.cushion_lead_s), p.cushion_time_s)
        target[3:5] = e.orientation_rad
        target[4] += p.palm_pitch_rad
        target[2] = self.intent_height(target[2])
        gain = min(self.dt / max(p.wrist_time_constant_s, 1e-6), 1.0)
        step = (target - self.wrist) * gain
        step[:3] = np.clip(step[:3], -p.max_wrist_speed_mps * self.dt, p.max_wrist_speed_mps * self.dt)
        self.wrist = np.clip(self.wrist + step, self.base_low, self.base_high)
        tremor = p.tremor_pos_m * np.sin(2 * np.pi * e.tremor_hz * self.t + e.tremor_phase[:3])
        pos = self.wrist[:3] + p.lead_gain * (self.wrist[:3] - base_now[:3]) + tremor
        self.frame_wrist = WristPose(pos=pos, quat=rpy_to_quat(self.wrist[3:]))

    def _move_fingers(self) -> None:
        p, e = self.profile, self.errors
        if self.t_close is None:
            self.level = p.preshape
        else:
            self.level = closing_level(self.t, self.t_close, p.close_duration_s, e.grip, p.preshape)
        opposition = 0.5 + 0.5 * min(self.level / max(e.grip, 1e-3), 1.0) if self.t_close is not None else 0.5
        n = hand_pose_from_level(self.level, opposition)
        tremor = p.tremor_angle_rad * np.sin(2 * np.pi * e.tremor_hz * self.t + e.tremor_phase[3:])
        self.frame_angles = self.true_calibration.angles(n) + tremor
