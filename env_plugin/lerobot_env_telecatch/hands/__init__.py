"""Dexterous hands: each described once (joints, actuators, palm and fingertip sites)."""
from .base import FINGER_NAMES, HandModel, get_hand, hand_names, register_hand

__all__ = ["FINGER_NAMES", "HandModel", "get_hand", "hand_names", "register_hand"]
