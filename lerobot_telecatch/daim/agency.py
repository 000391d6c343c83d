"""How much the robot follows the operator: agency metrics per episode and per method (``eval-teleop``).

Per episode, from the executed action, the operator's reference and the contact/hold flags of each step:

  ``ref_distance_flight``  mean per-step L2 distance between the executed action and the reference, in the
                           policy's normalised action space, over the *flight*: the steps whose action was
                           chosen before the hand had touched the object (no contact in any earlier step);
  ``ref_distance_hold``    the same over the *hold*: the steps after the first step at which the object was
                           held (``info["holding"]``: touching the hand, near the palm);
  ``intent_error``         (with ``--intent``) the distance to the operator's goal at the episode's end
                           (``intent.intent_error``), judged over successful episodes only.

Steps without a valid reference (a silent glove) count in neither phase. Steps between the first contact
and the first hold (the catch itself) belong to neither phase. NaN where a phase has no step.
"""
from __future__ import annotations

import math

import numpy as np


def phase_masks(in_contact, holding) -> tuple[np.ndarray, np.ndarray]:
    """(flight, hold) boolean masks (T,) over the actions of an episode from the per-step flags (T,) that
    followed each action: action t is in flight if no step before t ended in contact, in hold if some step
    before t ended with the object held."""
    contact = np.asarray(in_contact, dtype=bool).reshape(-1)
    held = np.asarray(holding, dtype=bool).reshape(-1)
    seen_contact = np.concatenate([[False], np.cumsum(contact)[:-1] > 0])  # (T,) contact before step t
    seen_hold = np.concatenate([[False], np.cumsum(held)[:-1] > 0])         # (T,) held before step t
    return ~seen_contact, seen_hold


def masked_mean_distance(executed, reference, mask) -> float:
    """Mean over the masked steps of ||executed_t - reference_t||_2 (each (T, A)); NaN when none."""
    mask = np.asarray(mask, dtype=bool).reshape(-1)
    if not mask.any():
        return float("nan")
    diff = np.asarray(executed, dtype=np.float64)[mask] - np.asarray(reference, dtype=np.float64)[mask]
    return float(np.linalg.norm(diff, axis=-1).mean())


def episode_agency(executed, reference, valid, in_contact, holding) -> dict[str, float]:
    """``ref_distance_flight`` / ``ref_distance_hold`` of one episode: ``executed`` and ``reference`` (T, A)
    already in the policy's normalised action space; ``valid`` (T,) whether the step's reference was fresh."""
    flight, hold = phase_masks(in_contact, holding)
    ok = np.asarray(valid, dtype=bool).reshape(-1)
    return {"ref_distance_flight": masked_mean_distance(executed, reference, flight & ok),
            "ref_distance_hold": masked_mean_distance(executed, reference, hold & ok)}


def mean_finite(values) -> tuple[float, int]:
    """(mean, count) of the finite entries (NaN and None skipped); (NaN, 0) when there are none."""
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return (float(np.mean(vals)) if vals else float("nan")), len(vals)


def summarise(episodes: list[dict]) -> dict:
    """Per-method agency: the mean of each metric over the episodes where it is defined (intent_error over
    successful episodes), with the count it is a mean of."""
    out = {}
    for key in ("ref_distance_flight", "ref_distance_hold"):
        mean, n = mean_finite(e.get(key) for e in episodes)
        out[key] = {"mean": mean, "n": n}
    if any("intent_error" in e for e in episodes):
        mean, n = mean_finite(e.get("intent_error") for e in episodes if e.get("success"))
        out["intent_error"] = {"mean": mean, "n": n}
    if any("arm" in e for e in episodes):  # the adaptive mixer: how often it ran each arm
        arms = [e["arm"] for e in episodes if "arm" in e]
        out["arms"] = {arm: arms.count(arm) for arm in dict.fromkeys(arms)}
    return out


__all__ = ["episode_agency", "mean_finite", "phase_masks", "masked_mean_distance", "summarise"]
