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

import json
import logging
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from .retarget import (FINGERS, HUMAN_JOINTS, JOINT_INDEX, N_BASE, N_HUMAN, HumanCalibration, Retargeter,
                       WristPose, rpy_to_quat)

_log = logging.getLogger(__name__)
GRAVITY = 9.81
REPO_ROOT = Path(__file__).resolve().parents[2]
PROFILE_DIR = REPO_ROOT / "configs" / "operators"
SKILLS = ("expert", "heuristic")
# indices into the env's environment_state (catch_env.ENV_STATE_NAMES)
OBJ_POS, OBJ_QUAT, OBJ_VEL, OBJ_ANG, PALM_POS, TIPS = (slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13),
                                                       slice(13, 16), slice(16, 31))
FLEX_MASK = np.array([not j.endswith("spread") for j in HUMAN_JOINTS])  # the joints grip scales


@dataclass
class OperatorProfile:
    """How good the simulated human is. Times in s, lengths in m, angles in rad; ``*_std`` are Gaussian
    standard deviations drawn once per episode (biases are constant)."""

    name: str = "ideal"
    # the catching skill (see the module docstring)
    skill: str = "expert"               # "expert" | "heuristic"
    # where the expert checkpoint is when none is passed and none is shipped (``{hand}`` is replaced;
    # relative to the repository root, then the working directory)
    expert_checkpoint: str | None = "runs/expert_{hand}/expert"
    skill_fallback: str = "heuristic"   # no expert for this hand: "heuristic" (logged) or "error"
    # perception and prediction
    reaction_delay_s: float = 0.0      # the operator sees the scene this late (and nothing before it)
    delay_compensation: float = 0.0    # expert skill: fraction of the delay predicted away (ballistic)
    perception_pos_std_m: float = 0.0   # per-tick noise on the perceived object position
    perception_vel_std_mps: float = 0.0  # per-tick noise on the perceived object velocity
    perception_bias_std_m: float = 0.0  # expert skill: per-episode offset of the perceived object (x, y, z)
    catch_height_m: float = 0.04        # object centre height above the palm at which contact is expected
    # wrist motion (the base follows the wrist)
    wrist_time_constant_s: float = 0.01  # first-order tracking lag of the arm
    max_wrist_speed_mps: float = 3.0
    # heuristic skill: wait a little above, then "give" with the object (match its velocity at contact
    # and decelerate to rest over cushion_time_s), starting cushion_lead_s before contact
    raise_m: float = -0.02
    cushion_time_s: float = 0.25
    cushion_lead_s: float = 0.06
    lead_gain: float = 0.0              # the arm overshoots its command by lead_gain x the remaining error (fast reach)
    palm_pitch_rad: float = 0.15        # tilt the fingertips down (+) so the object rolls into the fingers
    # failure mode: timing
    close_offset_s: float = -0.08        # heuristic: the skilled closing time relative to the predicted contact
    timing_bias_s: float = 0.0          # error on top of it: > 0 closes late, < 0 early
    timing_std_s: float = 0.0
    close_duration_s: float = 0.20      # heuristic: open -> closed at grip level 1
    # failure mode: pose
    pose_std_m: float = 0.0             # wrist / catch-point offset (x and y each)
    pose_z_std_m: float = 0.0           # expert skill: wrist height offset
    orientation_std_rad: float = 0.0    # palm roll / pitch offset
    # failure mode: force (grip level 1 = the calibrated fist / the expert's own flexion)
    grip_level: float = 1.0
    grip_bias: float = 0.0
    grip_std: float = 0.0
    preshape: float = 0.2              # heuristic: flexion held while waiting (0 open, 1 fist)
    # failure mode: retargeting (glove calibration mismatch, per joint)
    retarget_scale_std: float = 0.0
    retarget_offset_std: float = 0.0    # rad
    # tremor
    tremor_pos_m: float = 0.0           # amplitude of the 8-12 Hz wrist tremor, per axis
    tremor_angle_rad: float = 0.0       # amplitude on every finger angle
    tremor_hz: tuple[float, float] = (8.0, 12.0)

    def __post_init__(self) -> None:
        if self.skill not in SKILLS:
            raise ValueError(f"operator profile {self.name!r}: skill={self.skill!r}; expected one of {SKILLS}")
        if self.skill_fallback not in ("heuristic", "error"):
            raise ValueError(f"operator profile {self.name!r}: skill_fallback={self.skill_fallback!r}; "
                             "expected 'heuristic' or 'error'")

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


# ---- the expert skill's checkpoint --------------------------------------------------------------------

_EXPERT_CACHE: dict[tuple[str, int], object] = {}


def _load_expert(folder: Path):
    """``ExpertPolicy.load`` cached per (folder, weights mtime): a running training run's new export is
    picked up by the next operator built."""
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy

    key = (str(folder.resolve()), (folder / "expert.safetensors").stat().st_mtime_ns)
    if key not in _EXPERT_CACHE:
        _EXPERT_CACHE.clear()
        _EXPERT_CACHE[key] = ExpertPolicy.load(folder)
    return _EXPERT_CACHE[key]


def expert_candidates(hand: str, profile: OperatorProfile) -> list[Path]:
    """Where an expert for ``hand`` is looked for, in order: the shipped one
    (``shipped_expert_dir(hand)``), then the profile's ``expert_checkpoint``."""
    from lerobot_telecatch.expert.checkpoint import shipped_expert_dir

    out = [shipped_expert_dir(hand)]
    if profile.expert_checkpoint:
        rel = Path(profile.expert_checkpoint.format(hand=hand))
        out += [rel] if rel.is_absolute() else [REPO_ROOT / rel, Path.cwd() / rel]
    return out


def resolve_expert(hand: str, profile: OperatorProfile, expert=None):
    """The expert policy the operator's skill uses, or None (then the profile's ``skill_fallback``).
    ``expert``: an ``ExpertPolicy`` or a checkpoint folder; given explicitly it must exist and match."""
    if expert is not None:
        if isinstance(expert, (str, Path)):
            expert = _load_expert(Path(expert))
        if expert.meta.hand != hand:
            raise ValueError(f"expert checkpoint is for hand {expert.meta.hand!r}, the operator drives {hand!r}")
        return expert
    for folder in expert_candidates(hand, profile):
        if (folder / "expert.json").is_file() and (folder / "expert.safetensors").is_file():
            policy = _load_expert(folder)
            if policy.meta.hand == hand:
                return policy
    return None


# ---- the errors of one episode -------------------------------------------------------------------------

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
    pose_z_m: float = 0.0
    perception_bias_m: np.ndarray | None = None  # (3,)

    def summary(self) -> dict:
        bias = self.perception_bias_m if self.perception_bias_m is not None else np.zeros(3)
        return {"timing_s": round(self.timing_s, 4), "pose_xy_m": np.round(self.pose_xy_m, 4).tolist(),
                "pose_z_m": round(self.pose_z_m, 4), "orientation_rad": np.round(self.orientation_rad, 4).tolist(),
                "grip": round(self.grip, 3), "perception_bias_m": np.round(bias, 4).tolist(),
                "retarget_scale_mean_abs_err": round(float(np.abs(self.retarget_scale - 1).mean()), 4)}


def time_to_height(pos_z: float, vel_z: float, height: float) -> float:
    """Seconds until a ballistic object at ``pos_z`` (m) moving at ``vel_z`` (m/s) falls to ``height``;
    0 when it is already at or below it."""
    drop = pos_z - height
    if drop <= 0.0:
        return 0.0
    return (vel_z + math.sqrt(vel_z * vel_z + 2.0 * GRAVITY * drop)) / GRAVITY


def ballistic(pos: np.ndarray, vel: np.ndarray, tau: float, floor_z: float | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """An object's (position, velocity) ``tau`` s later in free flight. With ``floor_z`` the prediction
    stops at that height (an object reaching the hand does not fall through it)."""
    pos, vel = np.asarray(pos, float), np.asarray(vel, float)
    if tau <= 0.0:
        return pos.copy(), vel.copy()
    if floor_z is not None:
        if pos[2] <= floor_z:
            return pos.copy(), vel.copy()
        if vel[2] - GRAVITY * tau < 0.0:  # descending at the end: stop at the floor
            tau = min(tau, time_to_height(pos[2], vel[2], floor_z))
    g = np.array([0.0, 0.0, -GRAVITY])
    return pos + vel * tau + 0.5 * g * tau * tau, vel + g * tau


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


class SyntheticOperator:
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

    # ---- the expert skill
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

    # ---- the heuristic skill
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
        out = {"profile": self.profile.name, "skill": self.skill, "seed": self.seed, "t_contact": self.t_contact,
               "t_close": self.t_close, "grip_level_now": self.level, **self.errors.summary()}
        if self.expert is not None:
            out["expert_iterations"] = self.expert.meta.train.get("iterations")
        return out


__all__ = ["OperatorProfile", "SyntheticOperator", "load_profile", "resolve_expert", "time_to_height",
           "closing_level", "ballistic", "HUMAN_JOINTS"]
