"""The simulated human's models: the errors drawn for one episode (``EpisodeErrors``), ballistic prediction
of the object, the heuristic skill's cushioning and closing profiles, and the human hand poses they shape."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .retarget import FINGERS, HUMAN_JOINTS, JOINT_INDEX, N_HUMAN

GRAVITY = 9.81
# indices into the env's environment_state (catch_env.ENV_STATE_NAMES)
OBJ_POS, OBJ_QUAT, OBJ_VEL, OBJ_ANG, PALM_POS, TIPS = (slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13),
                                                       slice(13, 16), slice(16, 31))
FLEX_MASK = np.array([not j.endswith("spread") for j in HUMAN_JOINTS])  # the joints grip scales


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
