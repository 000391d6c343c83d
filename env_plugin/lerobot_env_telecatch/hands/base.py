"""What the env needs to know about a hand, described once per hand.

A hand is a function that builds an ``mujoco.MjSpec`` holding exactly one top-level body (the
hand's root), plus a ``HandModel`` record naming its palm site and fingertip sites. The env attaches
the root body to a 6-DoF position-controlled base with ``mount_quat`` so that, at zero base pose,
the palm faces world +z (palm-up) and the fingers point along world +x. Every joint and actuator of
the hand spec belongs to the hand; all actuators must be position servos with a ``ctrlrange``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import mujoco

FINGER_NAMES = ("thumb", "index", "middle", "ring", "little")


@dataclass(frozen=True)
class HandModel:
    name: str                                   # registry key, e.g. "shadow"
    label: str                                  # human-readable, e.g. "ShadowHand (OpenAI, 24 joints)"
    build_spec: Callable[[], mujoco.MjSpec]     # fresh spec of the hand alone, one top-level body
    root_body: str                              # name of that top-level body inside the spec
    palm_site: str                              # site at the palm centre, on the palm surface
    fingertip_sites: tuple[str, ...]            # one site per finger, order of FINGER_NAMES
    mount_quat: tuple[float, float, float, float]  # (w, x, y, z): hand root frame -> base frame
    mount_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)  # hand root in base frame
    # "cup" pose as normalised actuator targets in [-1, 1] (used by the still-hand baseline and as
    # the zero-action pose when `action_offset` is used); None = all zeros = mid-range.
    cup_pose: tuple[float, ...] | None = None
    # geom groups holding the hand's collision geoms (what the depth camera ray-casts against)
    collision_groups: tuple[int, ...] = (1, 2)
    # Human-readable description of each actuator (for docs / dataset names). Filled from the spec
    # when empty.
    notes: str = ""
    licence: str = ""
    extra: dict = field(default_factory=dict)


_REGISTRY: dict[str, HandModel] = {}


def register_hand(hand: HandModel) -> HandModel:
    if hand.name in _REGISTRY:
        raise ValueError(f"hand {hand.name!r} is already registered")
    _REGISTRY[hand.name] = hand
    return hand


def get_hand(name: str) -> HandModel:
    """The registered hand ``name`` (the built-in ones register when the ``hands`` package is imported)."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown hand {name!r}; expected one of {sorted(_REGISTRY)}"
        ) from None


def hand_names() -> list[str]:
    return sorted(_REGISTRY)
