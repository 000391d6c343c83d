"""Success and drop tests (pure functions; thresholds live in ``config.SuccessConfig``)."""
from __future__ import annotations

import numpy as np

from .config import SuccessConfig


def object_palm_distance(object_pos: np.ndarray, palm_pos: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(object_pos) - np.asarray(palm_pos)))


def is_dropped(object_z: float, palm_z_at_reset: float, touches_floor: bool, cfg: SuccessConfig) -> bool:
    """The object fell past the hand (below the reset palm height minus ``drop_below``) or hit the floor."""
    return bool(touches_floor or object_z < palm_z_at_reset - cfg.drop_below)


def is_holding(n_hand_contacts: int, distance: float, cfg: SuccessConfig) -> bool:
    """One step of holding: the object touches the hand and is within ``tolerance`` of the palm."""
    return bool(n_hand_contacts > 0 and distance < cfg.tolerance)


def update_hold_streak(streak: int, holding: bool) -> int:
    """Consecutive holding steps, reset to zero by any non-holding step."""
    return streak + 1 if holding else 0


def is_success(hold_streak: int, dropped: bool, step: int, episode_steps: int, cfg: SuccessConfig) -> bool:
    """Success at the end of the episode: held through each of the final ``hold_steps`` steps."""
    return bool(not dropped and step >= episode_steps and hold_streak >= cfg.hold_steps)
