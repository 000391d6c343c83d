"""A synthetic operator that plays the human for benchmarks (seeded, reproducible).

Its output is a HUMAN-side glove frame (20 finger angles + wrist pose, see ``retarget.HUMAN_JOINTS``),
turned into the env's action by the same ``Retargeter`` a real glove goes through. Two catching skills
(``OperatorProfile.skill``):

``expert`` (default): the operator's skill is the trained RL expert (``lerobot_telecatch.expert``), i.e.
  a human who knows how to catch, seen through human limitations. Each tick:
  1. perception: the expert's privileged observation is built from the env, then its object entries
     (object - palm, object quaternion, velocities, fingertips - object) are overwritten by the object
     state the operator perceives: ``reaction_delay_s`` old (a history buffer), the part
     ``delay_compensation`` of that delay predicted away ballistically, plus per-tick noise and a
     per-episode misjudgement of where the object is (``perception_bias_std_m``);
  2. intent = the expert's action on that perceived observation;
  3. the intent becomes a human motion: the hand part -> robot joint targets -> glove angles through
     ``Retargeter.robot_to_human`` (the inverse of the retargeting map, in the operator's real
     calibration), the base part -> the wrist pose (``WristCalibration.wrist_pose``);
  4. the human error models act in human space (below);
  5. the glove frame is retargeted forward to the env action (the code path of a real glove).
``heuristic``: the original hand-written skill (ballistic landing prediction, wrist to the catch point,
  pre-shape, close around the predicted contact). It rarely catches (~10% on throws); it is kept as the
  fallback when no expert checkpoint exists for the hand (``skill_fallback``) and for comparisons.

The paper's four failure modes (Fig. 1 "challenges") are explicit, per-episode seeded errors:
  timing     ``timing_bias_s`` / ``timing_std_s`` (< 0 early, > 0 late). Expert skill: the finger
             motion is played time-shifted against the wrist -- late: the finger intent of ``timing_s``
             ago (history); early: the finger intent on the scene anticipated ``|timing_s|`` ahead
             (ballistic). Heuristic: closing starts early/late relative to the predicted contact;
  pose       ``pose_std_m`` (x, y wrist offset), ``pose_z_std_m`` and ``orientation_std_rad`` (palm
             roll / pitch) as a per-episode offset of the wrist pose; the expert skill also has
             ``perception_bias_std_m`` (the object is believed elsewhere, so the hand goes elsewhere);
  force      ``grip_level`` / ``grip_bias`` / ``grip_std``: finger flexion scaled relative to the open
             pose -- too weak (< 1: slip) or too strong (> 1: over-squeeze);
  retarget   ``retarget_scale_std`` / ``retarget_offset_std``: the glove calibration the retargeter
             uses differs from the operator's real hand (a human/robot mapping mismatch);
and physiological tremor (``tremor_*``) on the wrist and fingers, every tick, and a first-order arm lag
(``wrist_time_constant_s``, ``max_wrist_speed_mps``).
"""
from __future__ import annotations

import logging

import numpy as np

from .intent import IntentFollower
from .operator_models import OBJ_POS, OBJ_VEL, PALM_POS, EpisodeErrors, hand_pose_from_level
from .operator_profile import OperatorProfile, expert_candidates, load_profile, resolve_expert
from .operator_skills import ExpertObservation, ExpertSkill, HeuristicSkill
from .retarget import N_BASE, N_HUMAN, HumanCalibration, Retargeter, WristPose

_log = logging.getLogger(__name__)


class SyntheticOperator(ExpertSkill, HeuristicSkill):
    """``act(env_observation) -> normalised env action``; ``frame`` holds the human glove frame behind it.

    ``expert``: an ``ExpertPolicy`` or checkpoint folder for the expert skill (default: the shipped one,
    then the profile's ``expert_checkpoint``); ``env``: the ``TelecatchEnv`` whose observations ``act``
    receives (``for_env`` passes it) -- the expert's observation is then read from the simulator exactly
    as in training; without it it is rebuilt from the observation dict (joint velocities by finite
    differences). ``object_name`` picks the expert's object slot (-1: an object it was not trained on).
    """

    def __init__(self, profile: OperatorProfile | str, hand: str, action_names: list[str], ctrl_low, ctrl_high,
                 seed: int = 0, control_hz: float = 60.0, calibration: HumanCalibration | None = None,
                 expert=None, env=None, object_name: str | None = None, episode_steps: int | None = None):
        self.profile = load_profile(profile) if isinstance(profile, str) else profile
        self.hand = hand
        self.dt = 1.0 / control_hz
        self.true_calibration = calibration or HumanCalibration()
        self._action_names, self._low, self._high = list(action_names), np.asarray(ctrl_low), np.asarray(ctrl_high)
        self.retargeter = Retargeter(hand, self._action_names, self._low, self._high, self.true_calibration)
        self.base_low, self.base_high = self._low[:6], self._high[:6]
        self.env = env
        self.object_name = object_name
        if episode_steps is None:
            from lerobot_env_telecatch.config import CatchConfig

            episode_steps = env.cfg.episode_steps if env is not None else CatchConfig().episode_steps
        self.episode_steps = int(episode_steps)
        self.expert = None
        self.skill = self.profile.skill
        if self.skill == "expert":
            self.expert = resolve_expert(hand, self.profile, expert)
            if self.expert is None:
                where = [str(p) for p in expert_candidates(hand, self.profile)]
                if self.profile.skill_fallback == "error":
                    raise FileNotFoundError(f"operator {self.profile.name!r}: no expert checkpoint for hand {hand!r} "
                                            f"(looked in {where}); pass expert=... or train one (telecatch train-rl)")
                _log.warning("operator %r: no expert checkpoint for hand %r (looked in %s); using the heuristic "
                             "catching skill", self.profile.name, hand, where)
                self.skill = "heuristic"
        if self.expert is not None:
            meta = self.expert.meta
            n_joints = meta.obs_dim - (N_BASE + 31 + meta.num_actions + 1 + len(meta.objects))
            if n_joints % 2 or meta.num_actions != len(self._action_names):
                raise ValueError(f"expert checkpoint (obs_dim {meta.obs_dim}, {meta.num_actions} actions) does not "
                                 f"fit hand {hand!r} with {len(self._action_names)} actuators")
            self.layout = ExpertObservation(n_joints // 2, meta.num_actions, len(meta.objects))
            self.slot = meta.objects.index(object_name) if object_name in meta.objects else -1
        self.seed = seed
        self.reset(seed)

    @classmethod
    def for_env(cls, profile: OperatorProfile | str, env, seed: int = 0, **kwargs) -> "SyntheticOperator":
        base = env.unwrapped
        kwargs.setdefault("env", base)
        kwargs.setdefault("object_name", base.cfg.object)
        return cls(profile, base.cfg.hand, base.action_names, base.idx.ctrl_low, base.idx.ctrl_high, seed=seed,
                   control_hz=base.cfg.control_hz, **kwargs)

    # ---- episode state
    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.seed = seed
        if seed is not None or not hasattr(self, "rng"):
            self.rng = np.random.default_rng(self.seed)
        p, rng = self.profile, self.rng
        self.errors = EpisodeErrors(
            timing_s=p.timing_bias_s + p.timing_std_s * rng.standard_normal(),
            pose_xy_m=p.pose_std_m * rng.standard_normal(2),
            orientation_rad=p.orientation_std_rad * rng.standard_normal(2),
            grip=max(0.0, p.grip_level * (1.0 + p.grip_bias + p.grip_std * rng.standard_normal())),
            retarget_scale=1.0 + p.retarget_scale_std * rng.standard_normal(N_HUMAN),
            retarget_offset=p.retarget_offset_std * rng.standard_normal(N_HUMAN),
            tremor_hz=rng.uniform(*p.tremor_hz),
            tremor_phase=rng.uniform(0, 2 * np.pi, size=3 + N_HUMAN),
        )
        # drawn after the original fields so the heuristic skill's episodes stay what they were
        self.errors.pose_z_m = p.pose_z_std_m * rng.standard_normal() if p.pose_z_std_m else 0.0
        self.errors.perception_bias_m = (p.perception_bias_std_m * rng.standard_normal(3)
                                         if p.perception_bias_std_m else np.zeros(3))
        # the glove's calibration as the retargeter sees it: the real hand's, mis-scaled and offset
        true = self.true_calibration
        span = (true.fist - true.open) * self.errors.retarget_scale
        self.retargeter.calibration = HumanCalibration(open=true.open + self.errors.retarget_offset,
                                                       fist=true.open + self.errors.retarget_offset + span)
        self.t = 0.0
        self.tick = 0
        self.history: list[np.ndarray] = []
        self.agent_history: list[np.ndarray] = []
        self.wrist = np.zeros(6)           # commanded base pose (x, y, z, roll, pitch, yaw), tremor-free
        self.t_close: float | None = None  # planned closing time (s, episode clock)
        self.t_contact: float | None = None
        self.level = self.profile.preshape
        self.frame_angles = self.true_calibration.angles(hand_pose_from_level(self.level, 0.5))
        self.frame_wrist = WristPose.neutral()
        self.target_xy: np.ndarray | None = None
        self.contact_vel = np.zeros(3)
        # expert skill
        self.intent = np.zeros(len(self._action_names))  # the expert's last action (its prev_action input)
        self.intent_history: list[np.ndarray] = []        # normalised human finger poses of the intent
        self.finger_intent = np.zeros(N_HUMAN)            # the finger pose played this tick (before grip)
        self.perceived: np.ndarray | None = None          # the object state (13,) the operator believes now
        self.last_action: np.ndarray | None = None
        self.pursuit: IntentFollower | None = None        # this episode's goal (``set_intent``), if any

    def set_intent(self, follower: IntentFollower | None) -> None:
        """Pursue ``follower``'s goal this episode (``intent.py``; call after ``reset``; None: no intent)."""
        self.pursuit = follower

    def intent_height(self, commanded_z: float) -> float:
        """The wrist height target after the intent: ``commanded_z`` (the skill's) until the operator believes
        the object secure, then the intent's ramp to the goal. The belief is judged on the scene of
        ``reaction_delay_s`` ago: the object's position and velocity against the palm's at that moment (no
        ballistic prediction: a held object does not fly)."""
        if self.pursuit is None:
            return commanded_z
        i = max(self.tick - int(round(self.profile.reaction_delay_s / self.dt)), 0)
        seen, before = self.history[i], self.history[max(i - 1, 0)]
        palm_vel = (seen[PALM_POS] - before[PALM_POS]) / self.dt
        self.pursuit.update(seen[OBJ_POS], seen[OBJ_VEL], seen[PALM_POS], palm_vel)
        return self.pursuit.wrist_height(commanded_z)

    # ---- one control tick
    def act(self, observation: dict) -> np.ndarray:
        env_state = np.asarray(observation["environment_state"], dtype=np.float64).reshape(-1)
        agent_pos = np.asarray(observation["agent_pos"], dtype=np.float64).reshape(-1)
        self.history.append(env_state.copy())
        self.agent_history.append(agent_pos.copy())
        if self.skill == "expert":
            self._expert_tick(env_state, agent_pos)
        else:
            seen = self.perceive()
            if seen is not None:
                self.plan(seen, env_state[PALM_POS], agent_pos[:6])
            self._move_wrist(agent_pos[:6])
            self._move_fingers()
        action = self.retargeter.action(self.frame_angles, self.frame_wrist)
        self.last_action = action
        self.t += self.dt
        self.tick += 1
        return action

    def info(self) -> dict:
        """Diagnostics of the current episode (for logs: which failure mode a trial had)."""
        out = {"profile": self.profile.name, "skill": self.skill, "seed": self.seed, "t_contact": self.t_contact,
               "t_close": self.t_close, "grip_level_now": self.level, **self.errors.summary()}
        if self.expert is not None:
            out["expert_iterations"] = self.expert.meta.train.get("iterations")
        return out


__all__ = ["OperatorProfile", "SyntheticOperator", "load_profile", "resolve_expert"]
