"""A synthetic operator that plays the human for benchmarks (seeded, reproducible).

Each control tick it watches the object through a reaction delay and perception noise, predicts where
and when the object reaches catching height above the palm (ballistic fit), moves the wrist there at a
human speed, pre-shapes the hand and closes it around the predicted contact time. Its output is a
HUMAN-side glove frame (20 finger angles + wrist pose, see ``retarget.HUMAN_JOINTS``), turned into the
env's action by the same ``Retargeter`` a real glove goes through.

The paper's four failure modes (Fig. 1 "challenges") are explicit, per-episode seeded errors:
  timing     ``timing_bias_s`` / ``timing_std_s``: closing starts early (< 0) or late (> 0) relative
             to the predicted contact;
  pose       ``pose_std_m`` (catch-point offset in the horizontal plane) and ``orientation_std_rad``
             (palm tilt), plus the reaction delay and perception noise behind the prediction;
  force      ``grip_std`` / ``grip_bias``: the grip level (how far the fingers close, how hard they
             squeeze) is too weak (< 1: slip) or too strong (> 1: over-squeeze, fast slam);
  retarget   ``retarget_scale_std`` / ``retarget_offset_std``: the glove calibration the retargeter
             uses differs from the operator's real hand (a human/robot mapping mismatch);
and physiological tremor (``tremor_*``) on the wrist and fingers, every tick.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from .retarget import (FINGERS, HUMAN_JOINTS, JOINT_INDEX, N_HUMAN, HumanCalibration, Retargeter, WristPose,
                       rpy_to_quat)

GRAVITY = 9.81
PROFILE_DIR = Path(__file__).resolve().parents[2] / "configs" / "operators"
# indices into the env's environment_state (catch_env.ENV_STATE_NAMES)
OBJ_POS, OBJ_VEL, OBJ_ANG, PALM_POS = slice(0, 3), slice(7, 10), slice(10, 13), slice(13, 16)


@dataclass
class OperatorProfile:
    """How good the simulated human is. Times in s, lengths in m, angles in rad; ``*_std`` are Gaussian
    standard deviations drawn once per episode (biases are constant)."""

    name: str = "ideal"
    # perception and prediction
    reaction_delay_s: float = 0.0      # the operator sees the scene this late (and nothing before it)
    perception_pos_std_m: float = 0.0   # per-tick noise on the perceived object position
    perception_vel_std_mps: float = 0.0  # per-tick noise on the perceived object velocity
    catch_height_m: float = 0.04        # object centre height above the palm at which contact is expected
    # wrist motion (the base follows the wrist)
    wrist_time_constant_s: float = 0.01  # first-order tracking lag of the arm
    max_wrist_speed_mps: float = 3.0
    # the catching skill: wait a little above, then "give" with the object (match its velocity at
    # contact and decelerate to rest over cushion_time_s), starting cushion_lead_s before contact
    raise_m: float = -0.02
    cushion_time_s: float = 0.25
    cushion_lead_s: float = 0.06
    lead_gain: float = 0.0              # the arm overshoots its command by lead_gain x the remaining error (fast reach)
    palm_pitch_rad: float = 0.15        # tilt the fingertips down (+) so the object rolls into the fingers
    # failure mode: timing
    close_offset_s: float = -0.08        # the skilled closing time relative to the predicted contact
    timing_bias_s: float = 0.0          # error on top of it: > 0 closes late, < 0 early
    timing_std_s: float = 0.0
    close_duration_s: float = 0.20      # open -> closed at grip level 1
    # failure mode: pose
    pose_std_m: float = 0.0             # catch-point offset (x and y each)
    orientation_std_rad: float = 0.0    # palm roll / pitch offset
    # failure mode: force (grip level 1 = the calibrated fist)
    grip_level: float = 1.0
    grip_bias: float = 0.0
    grip_std: float = 0.0
    preshape: float = 0.2              # flexion held while waiting (0 open, 1 fist)
    # failure mode: retargeting (glove calibration mismatch, per joint)
    retarget_scale_std: float = 0.0
    retarget_offset_std: float = 0.0    # rad
    # tremor
    tremor_pos_m: float = 0.0           # amplitude of the 8-12 Hz wrist tremor, per axis
    tremor_angle_rad: float = 0.0       # amplitude on every finger angle
    tremor_hz: tuple[float, float] = (8.0, 12.0)

    @classmethod
    def from_dict(cls, data: dict) -> "OperatorProfile":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known - {"description", "seed"})
        if unknown:
            raise ValueError(f"unknown operator profile fields {unknown}; known: {sorted(known)}")
        kwargs = {k: v for k, v in data.items() if k in known}
        if "tremor_hz" in kwargs:
            kwargs["tremor_hz"] = tuple(kwargs["tremor_hz"])
        return cls(**kwargs)

    def to_dict(self) -> dict:
        return asdict(self)


def load_profile(name_or_path: str) -> OperatorProfile:
    """A profile by name (``configs/operators/<name>.json``), by JSON path, or ``ideal`` (no errors)."""
    if name_or_path == "ideal":
        return OperatorProfile()
    path = Path(name_or_path)
    if not path.suffix:
        path = PROFILE_DIR / f"{name_or_path}.json"
    if not path.is_file():
        available = sorted(p.stem for p in PROFILE_DIR.glob("*.json")) if PROFILE_DIR.is_dir() else []
        raise FileNotFoundError(f"operator profile {name_or_path!r} not found (looked for {path}); "
                                f"available: {['ideal'] + available}")
    return OperatorProfile.from_dict(json.loads(path.read_text()))


@dataclass
class EpisodeErrors:
    """The errors drawn for one episode (what makes this trial succeed or fail)."""

    timing_s: float
    pose_xy_m: np.ndarray          # (2,)
    orientation_rad: np.ndarray    # (2,) roll, pitch
    grip: float
    retarget_scale: np.ndarray     # (20,)
    retarget_offset: np.ndarray    # (20,)
    tremor_hz: float
    tremor_phase: np.ndarray       # (3 + 20,)

    def summary(self) -> dict:
        return {"timing_s": round(self.timing_s, 4), "pose_xy_m": np.round(self.pose_xy_m, 4).tolist(),
                "orientation_rad": np.round(self.orientation_rad, 4).tolist(), "grip": round(self.grip, 3),
                "retarget_scale_mean_abs_err": round(float(np.abs(self.retarget_scale - 1).mean()), 4)}


def time_to_height(pos_z: float, vel_z: float, height: float) -> float:
    """Seconds until a ballistic object at ``pos_z`` (m) moving at ``vel_z`` (m/s) falls to ``height``;
    0 when it is already at or below it."""
    drop = pos_z - height
    if drop <= 0.0:
        return 0.0
    return (vel_z + math.sqrt(vel_z * vel_z + 2.0 * GRAVITY * drop)) / GRAVITY


def cushion_distance(s: float, duration: float) -> float:
    """Seconds-of-velocity travelled s seconds into a cushion that starts at the object's speed and
    decelerates uniformly to rest over ``duration``: s - s^2 / (2 T), saturating at T / 2."""
    if s <= 0.0 or duration <= 0.0:
        return 0.0
    s = min(s, duration)
    return s - s * s / (2.0 * duration)


def closing_level(t: float, t_close: float, duration: float, grip: float, preshape: float) -> float:
    """Finger flexion (normalised) at time t: ``preshape`` until t_close, then a smooth ramp to ``grip``
    (a harder grip closes proportionally faster: the same finger speed per unit of grip)."""
    if t < t_close:
        return preshape
    span = max(grip - preshape, 0.0)
    ramp_time = max(duration * max(grip, 1e-3), 1e-3)
    x = min((t - t_close) / ramp_time, 1.0)
    return preshape + span * (0.5 - 0.5 * math.cos(math.pi * x))


def hand_pose_from_level(level: float, thumb_opposition: float) -> np.ndarray:
    """Normalised human pose: every flexion at ``level``, spreads neutral, the thumb opposed."""
    n = np.zeros(N_HUMAN)
    for f in FINGERS[1:]:
        for j in ("mcp_flex", "pip_flex", "dip_flex"):
            n[JOINT_INDEX[f"{f}_{j}"]] = level
    n[JOINT_INDEX["thumb_cmc_spread"]] = thumb_opposition
    for j in ("cmc_flex", "mcp_flex", "ip_flex"):
        n[JOINT_INDEX[f"thumb_{j}"]] = level
    return n


class SyntheticOperator:
    """``act(env_observation) -> normalised env action``; ``frame`` holds the human glove frame behind it."""

    def __init__(self, profile: OperatorProfile | str, hand: str, action_names: list[str], ctrl_low, ctrl_high,
                 seed: int = 0, control_hz: float = 60.0, calibration: HumanCalibration | None = None):
        self.profile = load_profile(profile) if isinstance(profile, str) else profile
        self.hand = hand
        self.dt = 1.0 / control_hz
        self.true_calibration = calibration or HumanCalibration()
        self._action_names, self._low, self._high = list(action_names), np.asarray(ctrl_low), np.asarray(ctrl_high)
        self.retargeter = Retargeter(hand, self._action_names, self._low, self._high, self.true_calibration)
        self.base_low, self.base_high = self._low[:6], self._high[:6]
        self.seed = seed
        self.reset(seed)

    @classmethod
    def for_env(cls, profile: OperatorProfile | str, env, seed: int = 0, **kwargs) -> "SyntheticOperator":
        base = env.unwrapped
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
        # the glove's calibration as the retargeter sees it: the real hand's, mis-scaled and offset
        true = self.true_calibration
        span = (true.fist - true.open) * self.errors.retarget_scale
        self.retargeter.calibration = HumanCalibration(open=true.open + self.errors.retarget_offset,
                                                       fist=true.open + self.errors.retarget_offset + span)
        self.t = 0.0
        self.tick = 0
        self.history: list[np.ndarray] = []
        self.wrist = np.zeros(6)           # commanded base pose (x, y, z, roll, pitch, yaw), tremor-free
        self.t_close: float | None = None  # planned closing time (s, episode clock)
        self.t_contact: float | None = None
        self.level = self.profile.preshape
        self.frame_angles = self.true_calibration.angles(hand_pose_from_level(self.level, 0.5))
        self.frame_wrist = WristPose.neutral()
        self.target_xy: np.ndarray | None = None
        self.contact_vel = np.zeros(3)

    # ---- one control tick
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
        """Update the catch point and the planned contact/closing time from one perceived state."""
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

    def act(self, observation: dict) -> np.ndarray:
        env_state = np.asarray(observation["environment_state"], dtype=np.float64).reshape(-1)
        agent_pos = np.asarray(observation["agent_pos"], dtype=np.float64).reshape(-1)
        self.history.append(env_state.copy())
        seen = self.perceive()
        if seen is not None:
            self.plan(seen, env_state[PALM_POS], agent_pos[:6])
        self._move_wrist(agent_pos[:6])
        self._move_fingers()
        action = self.retargeter.action(self.frame_angles, self.frame_wrist)
        self.t += self.dt
        self.tick += 1
        return action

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

    def info(self) -> dict:
        """Diagnostics of the current episode (for logs: which failure mode a trial had)."""
        return {"profile": self.profile.name, "seed": self.seed, "t_contact": self.t_contact, "t_close": self.t_close,
                "grip_level_now": self.level, **self.errors.summary()}


__all__ = ["OperatorProfile", "SyntheticOperator", "load_profile", "time_to_height", "closing_level",
           "HUMAN_JOINTS"]
