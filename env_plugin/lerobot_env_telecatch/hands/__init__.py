"""Dexterous hands: each described once (joints, actuators, palm and fingertip sites). Importing this
package registers the built-in ones: ``shadow`` (ShadowHand) and the parametric LinkerHand-class
``linker16`` / ``linker20``."""
from .base import FINGER_NAMES, HandModel, get_hand, hand_names, register_hand
from . import linker, shadow  # noqa: F401  (each registers its hands with base)

__all__ = ["FINGER_NAMES", "HandModel", "get_hand", "hand_names", "register_hand"]
