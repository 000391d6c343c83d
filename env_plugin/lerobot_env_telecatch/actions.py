"""Action validation and the normalised-action <-> actuator-target mapping."""
from __future__ import annotations

import numpy as np


def validate_action(action, n_actions: int) -> np.ndarray:
    """Return ``action`` as float64 (n_actions,), or raise ValueError naming what is wrong.

    Guarantees that nothing non-finite reaches the simulator.
    """
    try:
        arr = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"action must be a numeric array of shape ({n_actions},); got {type(action).__name__}") from err
    if arr.shape != (n_actions,):
        raise ValueError(f"action has shape {arr.shape}; expected ({n_actions},) normalised targets in [-1, 1] "
                         f"(6 base + {n_actions - 6} hand actuators)")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(f"action has non-finite entries (NaN/inf) at indices {np.flatnonzero(bad).tolist()}; "
                         f"expected finite values in [-1, 1]")
    return arr


def to_ctrl(action: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map normalised [-1, 1] targets (clipped) to actuator ctrl: -1 -> low, 0 -> mid-range, 1 -> high."""
    a = np.clip(action, -1.0, 1.0)
    return low + (a + 1.0) * 0.5 * (high - low)


def from_ctrl(ctrl: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Inverse of ``to_ctrl`` (for expressing a joint target, e.g. a retargeted glove pose, as an action)."""
    span = np.where(high > low, high - low, 1.0)
    return np.clip(2.0 * (np.asarray(ctrl) - low) / span - 1.0, -1.0, 1.0)
