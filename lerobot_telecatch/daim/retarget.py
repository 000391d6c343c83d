"""Retargeting: a human glove frame (20 finger joint angles + wrist pose) -> a robot hand's actuator
targets, then the env's normalised action.

Human side (``HUMAN_JOINTS``, radians, the glove protocol's order): per finger, thumb first, four
angles. Thumb: CMC spread (opposition swing), CMC flexion, MCP flexion, IP flexion. Index, middle,
ring, little: MCP spread (+ toward the thumb), MCP flexion, PIP flexion, DIP flexion.

Calibration (``HumanCalibration``) turns each angle into a normalised value ``n``: 0 at the operator's
open hand, 1 at the operator's fist (spreads: 0 neutral, 1 fully spread / thumb fully opposed),
captured with ``HumanCalibration.from_poses(open_frame, fist_frame)``.

Robot side (``HAND_MAPS``): each hand actuator gets ``target = at_0 + (at_1 - at_0) * sum_i w_i n_i``
(``ActuatorMap``), then the actuator's ``ctrlrange`` clips it (the limits). The wrist pose drives the
6-DoF base: position offset from the calibrated neutral (m, times ``motion_scale``) -> base x, y, z;
orientation relative to neutral -> base roll, pitch, yaw (rad); each clipped to its joint range.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core.geometry import quat_conj, quat_mul, quat_to_rpy, rpy_to_quat

FINGERS = ("thumb", "index", "middle", "ring", "little")
THUMB_JOINTS = ("cmc_spread", "cmc_flex", "mcp_flex", "ip_flex")
FINGER_JOINTS = ("mcp_spread", "mcp_flex", "pip_flex", "dip_flex")
HUMAN_JOINTS = tuple(f"thumb_{j}" for j in THUMB_JOINTS) + tuple(
    f"{f}_{j}" for f in FINGERS[1:] for j in FINGER_JOINTS)
N_HUMAN = len(HUMAN_JOINTS)  # 20
JOINT_INDEX = {name: i for i, name in enumerate(HUMAN_JOINTS)}
N_BASE = 6


def _default_open() -> np.ndarray:
    return np.zeros(N_HUMAN)


def _default_fist() -> np.ndarray:
    """A typical adult fist (rad); spreads: fully spread fingers / fully opposed thumb."""
    fist = np.zeros(N_HUMAN)
    fist[JOINT_INDEX["thumb_cmc_spread"]] = 0.9
    fist[JOINT_INDEX["thumb_cmc_flex"]] = 0.8
    fist[JOINT_INDEX["thumb_mcp_flex"]] = 0.9
    fist[JOINT_INDEX["thumb_ip_flex"]] = 1.1
    for f in FINGERS[1:]:
        fist[JOINT_INDEX[f"{f}_mcp_spread"]] = 0.35
        fist[JOINT_INDEX[f"{f}_mcp_flex"]] = 1.45
        fist[JOINT_INDEX[f"{f}_pip_flex"]] = 1.6
        fist[JOINT_INDEX[f"{f}_dip_flex"]] = 1.1
    return fist


@dataclass
class HumanCalibration:
    """Per-joint angles of the operator's open hand (n = 0) and fist (n = 1), radians."""

    open: np.ndarray = field(default_factory=_default_open)
    fist: np.ndarray = field(default_factory=_default_fist)

    def __post_init__(self) -> None:
        self.open = np.asarray(self.open, dtype=np.float64).reshape(N_HUMAN)
        self.fist = np.asarray(self.fist, dtype=np.float64).reshape(N_HUMAN)
        if np.any(np.abs(self.fist - self.open) < 1e-3):
            bad = [HUMAN_JOINTS[i] for i in np.flatnonzero(np.abs(self.fist - self.open) < 1e-3)]
            raise ValueError(f"calibration: open and fist angles coincide for {bad}; recapture the poses")

    @classmethod
    def from_poses(cls, open_frame: np.ndarray, fist_frame: np.ndarray) -> "HumanCalibration":
        """Calibrate from captured glove angles; spreads keep the default span around the open value."""
        open_frame, fist_frame = np.asarray(open_frame, float), np.asarray(fist_frame, float)
        default = _default_fist() - _default_open()
        fist = fist_frame.copy()
        for i, name in enumerate(HUMAN_JOINTS):
            if name.endswith("spread") or abs(fist[i] - open_frame[i]) < 1e-3:
                fist[i] = open_frame[i] + default[i]
        return cls(open=open_frame, fist=fist)

    def normalise(self, angles: np.ndarray) -> np.ndarray:
        """n = (angle - open) / (fist - open), clipped to [-0.5, 1.5] (a glove can over-read a little)."""
        n = (np.asarray(angles, dtype=np.float64) - self.open) / (self.fist - self.open)
        return np.clip(n, -0.5, 1.5)

    def angles(self, n: np.ndarray) -> np.ndarray:
        """Inverse of ``normalise`` (a pose described in normalised units -> this operator's angles)."""
        return self.open + np.asarray(n, dtype=np.float64) * (self.fist - self.open)


@dataclass(frozen=True)
class ActuatorMap:
    """target = at_0 + (at_1 - at_0) * sum(w * n[source]) for one robot actuator (ctrl units)."""

    actuator: str                       # suffix of the env's actuator name, e.g. "A_FFJ2", "index_pip"
    sources: tuple[tuple[str, float], ...]  # (human joint, weight); empty = constant at_0
    at_0: float
    at_1: float = 0.0


def _shadow_map() -> tuple[ActuatorMap, ...]:
    m = [ActuatorMap("A_WRJ1", (), 0.0), ActuatorMap("A_WRJ0", (), 0.0)]
    for finger, code in (("index", "FF"), ("middle", "MF"), ("ring", "RF")):
        side = {"index": 1.0, "middle": 0.0, "ring": -1.0}[finger]
        m += [ActuatorMap(f"A_{code}J3", ((f"{finger}_mcp_spread", 1.0),), 0.0, -0.25 * side if side else 0.0),
              ActuatorMap(f"A_{code}J2", ((f"{finger}_mcp_flex", 1.0),), 0.0, 1.571),
              ActuatorMap(f"A_{code}J1", ((f"{finger}_pip_flex", 0.6), (f"{finger}_dip_flex", 0.4)), 0.0, 1.571)]
    m += [ActuatorMap("A_LFJ4", (("little_mcp_flex", 1.0),), 0.0, 0.5),
          ActuatorMap("A_LFJ3", (("little_mcp_spread", 1.0),), 0.0, 0.3),
          ActuatorMap("A_LFJ2", (("little_mcp_flex", 1.0),), 0.0, 1.571),
          ActuatorMap("A_LFJ1", (("little_pip_flex", 0.6), ("little_dip_flex", 0.4)), 0.0, 1.571),
          ActuatorMap("A_THJ4", (("thumb_cmc_spread", 1.0),), 0.0, 1.0),
          ActuatorMap("A_THJ3", (("thumb_cmc_flex", 1.0),), 0.0, 1.222),
          ActuatorMap("A_THJ2", (("thumb_mcp_flex", 1.0),), 0.0, 0.15),
          ActuatorMap("A_THJ1", (("thumb_mcp_flex", 1.0),), 0.0, 0.5),
          ActuatorMap("A_THJ0", (("thumb_ip_flex", 1.0),), 0.0, -1.2)]
    return tuple(m)


def _linker_map(dof: int) -> tuple[ActuatorMap, ...]:
    m = [ActuatorMap("thumb_cmc_rot", (("thumb_cmc_spread", 1.0),), 0.0, 1.4),
         ActuatorMap("thumb_cmc_abd", (("thumb_cmc_flex", 1.0),), 0.0, 0.8),
         ActuatorMap("thumb_mcp", (("thumb_mcp_flex", 1.0),), 0.0, 1.2),
         ActuatorMap("thumb_ip", (("thumb_ip_flex", 1.0),), 0.0, 1.4)]
    for finger, side in (("index", 1.0), ("middle", 0.3), ("ring", -0.3), ("little", -1.0)):
        m += [ActuatorMap(f"{finger}_mcp_abd", ((f"{finger}_mcp_spread", 1.0),), 0.0, 0.25 * side),
              ActuatorMap(f"{finger}_mcp_flex", ((f"{finger}_mcp_flex", 1.0),), 0.0, 1.57)]
        if dof == 16:  # the DIP follows the PIP passively: fold the human DIP into the PIP servo
            m.append(ActuatorMap(f"{finger}_pip", ((f"{finger}_pip_flex", 0.8), (f"{finger}_dip_flex", 0.2)),
                                 0.0, 1.6))
        else:
            m += [ActuatorMap(f"{finger}_pip", ((f"{finger}_pip_flex", 1.0),), 0.0, 1.6),
                  ActuatorMap(f"{finger}_dip", ((f"{finger}_dip_flex", 1.0),), 0.0, 1.2)]
    return tuple(m)


HAND_MAPS: dict[str, tuple[ActuatorMap, ...]] = {
    "shadow": _shadow_map(), "linker16": _linker_map(16), "linker20": _linker_map(20)}


@dataclass(frozen=True)
class WristPose:
    """Wrist position (m) and orientation (unit quaternion w, x, y, z) in the tracker frame."""

    pos: np.ndarray
    quat: np.ndarray

    @staticmethod
    def neutral() -> "WristPose":
        return WristPose(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))


@dataclass
class WristCalibration:
    """The tracker pose that means "base at zero", and how tracker metres map to base metres."""

    neutral: WristPose = field(default_factory=WristPose.neutral)
    motion_scale: float = 1.0
    tracker_to_base: np.ndarray = field(default_factory=lambda: np.eye(3))  # rotation, tracker axes -> base axes

    def base_targets(self, wrist: WristPose) -> np.ndarray:
        """(6,) base joint targets (x, y, z in m; roll, pitch, yaw in rad), before clipping."""
        offset = self.tracker_to_base @ (np.asarray(wrist.pos, float) - self.neutral.pos) * self.motion_scale
        rel = quat_mul(quat_conj(self.neutral.quat), np.asarray(wrist.quat, float) / np.linalg.norm(wrist.quat))
        rpy = self.tracker_to_base @ quat_to_rpy(rel)
        return np.concatenate([offset, rpy])

    def wrist_pose(self, base_targets: np.ndarray) -> WristPose:
        """Inverse of ``base_targets``: the tracker pose that commands these (6,) base targets."""
        t = np.asarray(base_targets, dtype=np.float64).reshape(N_BASE)
        back = self.tracker_to_base.T  # a rotation: its inverse is its transpose
        pos = self.neutral.pos + back @ t[:3] / self.motion_scale
        quat = quat_mul(self.neutral.quat, rpy_to_quat(back @ t[3:]))
        return WristPose(pos=pos, quat=quat / np.linalg.norm(quat))


def _suffix_index(action_names: list[str]) -> dict[str, int]:
    """Actuator names are prefixed by the model ("robot0:A_FFJ2", "linker:index_pip"): index by suffix."""
    return {name.rsplit(":", 1)[-1]: i for i, name in enumerate(action_names)}


class Retargeter:
    """Glove frame -> the env's (6 + A,) actuator targets and normalised action, for one robot hand."""

    def __init__(self, hand: str, action_names: list[str], ctrl_low: np.ndarray, ctrl_high: np.ndarray,
                 calibration: HumanCalibration | None = None, wrist: WristCalibration | None = None):
        if hand not in HAND_MAPS:
            raise ValueError(f"no retargeting map for hand {hand!r}; expected one of {sorted(HAND_MAPS)}")
        self.hand = hand
        self.action_names = list(action_names)
        self.low, self.high = np.asarray(ctrl_low, float), np.asarray(ctrl_high, float)
        self.calibration = calibration or HumanCalibration()
        self.wrist = wrist or WristCalibration()
        index = _suffix_index(self.action_names)
        n = len(self.action_names)
        maps = HAND_MAPS[hand]
        missing = [m.actuator for m in maps if m.actuator not in index]
        unmapped = sorted(set(range(N_BASE, n)) - {index[m.actuator] for m in maps if m.actuator in index})
        if missing or unmapped:
            raise ValueError(f"retargeting map of {hand!r} does not match the env's actuators: missing "
                             f"{missing}, unmapped {[self.action_names[i] for i in unmapped]}")
        # linear map as matrices: targets[hand] = at0 + (at1 - at0) * (W @ n)
        self._rows = np.array([index[m.actuator] for m in maps])
        self._at0 = np.array([m.at_0 for m in maps])
        self._span = np.array([m.at_1 - m.at_0 for m in maps])
        self._weights = np.zeros((len(maps), N_HUMAN))
        for r, m in enumerate(maps):
            for joint, w in m.sources:
                self._weights[r, JOINT_INDEX[joint]] = w
        self._inverse = _inverse_matrix(self._span[:, None] * self._weights)

    @classmethod
    def for_env(cls, env, **kwargs) -> "Retargeter":
        base = env.unwrapped
        return cls(base.cfg.hand, base.action_names, base.idx.ctrl_low, base.idx.ctrl_high, **kwargs)

    def hand_targets(self, angles: np.ndarray) -> np.ndarray:
        """(A,) hand actuator targets in ctrl units, clipped to the actuators' ranges."""
        n = self.calibration.normalise(angles)
        out = np.empty(len(self.action_names) - N_BASE)
        out[self._rows - N_BASE] = self._at0 + self._span * (self._weights @ n)
        return np.clip(out, self.low[N_BASE:], self.high[N_BASE:])

    def targets(self, angles: np.ndarray, wrist: WristPose | None = None) -> np.ndarray:
        """(6 + A,) actuator targets (base then hand), clipped to every ctrlrange."""
        base = self.wrist.base_targets(wrist) if wrist is not None else np.zeros(N_BASE)
        base = np.clip(base, self.low[:N_BASE], self.high[:N_BASE])
        return np.concatenate([base, self.hand_targets(angles)])

    def action(self, angles: np.ndarray, wrist: WristPose | None = None) -> np.ndarray:
        """The env's normalised action in [-1, 1] (float32)."""
        from lerobot_env_telecatch.actions import from_ctrl

        return from_ctrl(self.targets(angles, wrist), self.low, self.high).astype(np.float32)

    # ---- the inverse mapping: robot targets -> the human pose that commands them ----------------------
    def robot_to_human_normalised(self, hand_targets: np.ndarray) -> np.ndarray:
        """(A,) hand actuator targets (ctrl units) -> (20,) normalised human pose ``n`` whose forward
        mapping reproduces them as closely as the map allows (see ``_inverse_matrix``); clipped to the
        glove's [-0.5, 1.5] like ``HumanCalibration.normalise``."""
        t = np.clip(np.asarray(hand_targets, dtype=np.float64).reshape(-1), self.low[N_BASE:], self.high[N_BASE:])
        rhs = t[self._rows - N_BASE] - self._at0
        return np.clip(self._inverse @ rhs, -0.5, 1.5)

    def robot_to_human(self, hand_targets: np.ndarray, calibration: HumanCalibration | None = None) -> np.ndarray:
        """(A,) hand actuator targets -> (20,) glove angles (rad) of the hand calibrated by ``calibration``
        (default: this retargeter's). ``hand_targets(robot_to_human(t)) == t`` wherever the map can
        express ``t`` (see ``robot_to_human_normalised``)."""
        return (calibration or self.calibration).angles(self.robot_to_human_normalised(hand_targets))

    def inverse(self, targets: np.ndarray, calibration: HumanCalibration | None = None
                ) -> tuple[np.ndarray, WristPose]:
        """(6 + A,) actuator targets (base then hand, ctrl units) -> (glove angles, wrist pose)."""
        targets = np.asarray(targets, dtype=np.float64).reshape(-1)
        return self.robot_to_human(targets[N_BASE:], calibration), self.wrist.wrist_pose(targets[:N_BASE])

    def action_to_human(self, action: np.ndarray, calibration: HumanCalibration | None = None
                        ) -> tuple[np.ndarray, WristPose]:
        """The env's normalised action -> (glove angles, wrist pose) that retarget back to it."""
        from lerobot_env_telecatch.actions import to_ctrl

        return self.inverse(to_ctrl(np.asarray(action, dtype=np.float64), self.low, self.high), calibration)


# Human synergies that pin down what a robot map leaves free: each finger's DIP follows its PIP (the
# tendon coupling of a human finger) -- e.g. ShadowHand drives J1 from 0.6 PIP + 0.4 DIP, so the robot
# target alone does not say how the human split it. Human joints nothing maps (Shadow's middle spread)
# stay at the open / neutral pose.
_SYNERGIES = tuple((f"{f}_pip_flex", f"{f}_dip_flex") for f in FINGERS[1:])
_PRIOR_WEIGHT = 1e-6  # within the null space: the synergies first, then the open hand


def _inverse_matrix(a: np.ndarray) -> np.ndarray:
    """(20, M) matrix X with n = X @ (targets - at_0) for the map targets - at_0 = A n.

    n = A+ b (least squares: a human joint that drives two actuators, e.g. Shadow's little MCP -> LFJ4
    and LFJ2, fits both as well as it can), then moved within A's null space -- which leaves A n, the
    robot targets, unchanged -- to the pose that best follows the synergies (``_SYNERGIES``) and, last,
    stays nearest the open hand. Exact on the map's image: forward(inverse(t)) == t there."""
    u, sv, vt = np.linalg.svd(a, full_matrices=True)
    rank = int((sv > 1e-9 * max(sv.max(initial=0.0), 1.0)).sum())
    pinv = np.linalg.pinv(a, rcond=1e-9)
    null = vt[rank:].T                                   # (20, k) orthonormal basis of A's null space
    if null.shape[1] == 0:
        return pinv
    reg = _PRIOR_WEIGHT * np.eye(N_HUMAN)
    for i, j in _SYNERGIES:
        d = np.zeros(N_HUMAN)
        d[JOINT_INDEX[i]], d[JOINT_INDEX[j]] = 1.0, -1.0
        reg += np.outer(d, d)
    # n = n0 + N y with y = argmin (n0 + N y)' R (n0 + N y)
    y_of_n0 = -np.linalg.solve(null.T @ reg @ null, null.T @ reg)
    return (np.eye(N_HUMAN) + null @ y_of_n0) @ pinv


# ---- known poses, in normalised units (open hand, fist, pinch), for tests and calibration prompts --

def pose_open() -> np.ndarray:
    return np.zeros(N_HUMAN)


def pose_fist() -> np.ndarray:
    n = np.ones(N_HUMAN)
    for f in FINGERS[1:]:
        n[JOINT_INDEX[f"{f}_mcp_spread"]] = 0.0
    return n


def pose_pinch() -> np.ndarray:
    """Thumb-index pinch: thumb opposed and half flexed, index half flexed, the other fingers open."""
    n = np.zeros(N_HUMAN)
    n[JOINT_INDEX["thumb_cmc_spread"]] = 1.0
    n[JOINT_INDEX["thumb_cmc_flex"]] = 0.6
    n[JOINT_INDEX["thumb_mcp_flex"]] = 0.4
    n[JOINT_INDEX["thumb_ip_flex"]] = 0.3
    n[JOINT_INDEX["index_mcp_flex"]] = 0.55
    n[JOINT_INDEX["index_pip_flex"]] = 0.5
    n[JOINT_INDEX["index_dip_flex"]] = 0.3
    return n
