"""The trajectory quality function Q(tau) of the paper's "Data Collection" (Eq. 5), as pure functions.

    Q(tau) = 1[ no_drop(tau)  and  || p_T^obj - p_T^palm ||_2 < delta ]

* ``no_drop(tau)``: the env's drop flag (``info["dropped"]``: the object fell ``SuccessConfig.drop_below``
  = 0.10 m below the palm's height at reset, or touched the floor) is false at every step.
* ``p_T^obj``, ``p_T^palm``: object centre and palm-centre site at the final timestep T, i.e. the state
  reached after the last action (the env's ``info["object_palm_distance"]`` of the last step).
* ``delta`` (DEFAULT_DELTA = 0.10 m): the paper gives no number for delta; we use its Isaac Gym table's
  ``successTolerance = 0.1`` m, the same radius the env's success test uses
  (``SuccessConfig.tolerance``). ``telecatch collect --delta`` overrides it; the value used is recorded in
  the dataset (``meta/telecatch_collection.json``) and its card.

A drop terminates the episode early, so a dropped trajectory is shorter than ``episode_steps``; it is
rejected by ``no_drop`` whatever its final distance.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Iterable, Sequence

import numpy as np

from lerobot_env_telecatch.catch_env import ENV_STATE_NAMES

DEFAULT_DELTA = 0.10  # m (paper's successTolerance; see the module docstring)

# where the object / palm positions sit in ``observation.environment_state``
OBJECT_POS = slice(ENV_STATE_NAMES.index("object_pos_x"), ENV_STATE_NAMES.index("object_pos_z") + 1)
PALM_POS = slice(ENV_STATE_NAMES.index("palm_pos_x"), ENV_STATE_NAMES.index("palm_pos_z") + 1)


@dataclass(frozen=True)
class QualityVerdict:
    """Q(tau) with its two ingredients, so a collector can say why it discarded a trajectory."""

    accepted: bool
    dropped: bool
    final_distance: float
    delta: float

    @property
    def reason(self) -> str:
        """'kept', 'dropped' or 'too_far' (a dropped trajectory is reported as dropped)."""
        if self.accepted:
            return "kept"
        return "dropped" if self.dropped else "too_far"

    def as_dict(self) -> dict:
        return {**asdict(self), "reason": self.reason}


def no_drop(dropped: Iterable[bool]) -> bool:
    """True when no step of the trajectory has the drop flag set (an empty trajectory counts as dropped)."""
    flags = np.asarray(list(dropped), dtype=bool)
    return bool(flags.size > 0 and not flags.any())


def final_distance(object_pos_T: Sequence[float], palm_pos_T: Sequence[float]) -> float:
    """|| p_T^obj - p_T^palm ||_2 in metres."""
    return float(np.linalg.norm(np.asarray(object_pos_T, dtype=np.float64) - np.asarray(palm_pos_T, dtype=np.float64)))


def quality(dropped: Iterable[bool], object_pos_T: Sequence[float], palm_pos_T: Sequence[float],
            delta: float = DEFAULT_DELTA) -> QualityVerdict:
    """Eq. 5: accept iff the object never dropped and ends strictly closer than ``delta`` to the palm."""
    if not delta > 0:
        raise ValueError(f"delta={delta}; expected a positive distance in metres")
    ok_drop = no_drop(dropped)
    dist = final_distance(object_pos_T, palm_pos_T)
    return QualityVerdict(accepted=bool(ok_drop and dist < delta), dropped=not ok_drop, final_distance=dist,
                          delta=float(delta))


def quality_from_env_states(dropped: Iterable[bool], final_environment_state: Sequence[float],
                            delta: float = DEFAULT_DELTA) -> QualityVerdict:
    """Q(tau) from the per-step drop flags and the final ``environment_state`` (31, ENV_STATE_NAMES)."""
    s = np.asarray(final_environment_state, dtype=np.float64)
    if s.shape != (len(ENV_STATE_NAMES),):
        raise ValueError(f"environment_state has shape {s.shape}; expected ({len(ENV_STATE_NAMES)},)")
    return quality(dropped, s[OBJECT_POS], s[PALM_POS], delta)


def Q(dropped: Iterable[bool], object_pos_T: Sequence[float], palm_pos_T: Sequence[float],
      delta: float = DEFAULT_DELTA) -> int:
    """The paper's indicator, 0 or 1."""
    return int(quality(dropped, object_pos_T, palm_pos_T, delta).accepted)
