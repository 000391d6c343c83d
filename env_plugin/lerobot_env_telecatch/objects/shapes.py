"""Short constructors for primitive parts (all lengths in metres, angles in radians)."""
from __future__ import annotations

import math

import numpy as np

from .base import Part
from .geometry import quat_z_to

Vec3 = tuple[float, float, float]
Rgba = tuple[float, float, float, float]


def about_axis(axis: Vec3, angle: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) quaternion of a rotation by ``angle`` about the unit ``axis``."""
    s = math.sin(angle / 2.0)
    return (math.cos(angle / 2.0), axis[0] * s, axis[1] * s, axis[2] * s)


def sphere(radius: float, pos: Vec3, rgba: Rgba) -> Part:
    return Part("sphere", (radius,), pos, rgba=rgba)


def ellipsoid(radii: Vec3, pos: Vec3, rgba: Rgba, quat=(1.0, 0.0, 0.0, 0.0)) -> Part:
    return Part("ellipsoid", tuple(radii), pos, quat, rgba)


def box(half: Vec3, pos: Vec3, rgba: Rgba, quat=(1.0, 0.0, 0.0, 0.0)) -> Part:
    return Part("box", tuple(half), pos, quat, rgba)


def cylinder(radius: float, half_height: float, pos: Vec3, rgba: Rgba,
             axis: Vec3 = (0.0, 0.0, 1.0)) -> Part:
    """Cylinder centred at ``pos`` whose axis points along ``axis``."""
    return Part("cylinder", (radius, half_height), pos, quat_z_to(axis), rgba)


def capsule_between(start: Vec3, end: Vec3, radius: float, rgba: Rgba) -> Part:
    """Capsule whose segment runs from ``start`` to ``end`` (hemispherical caps beyond them)."""
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    half_length = float(np.linalg.norm(b - a)) / 2.0
    return Part("capsule", (radius, half_length), tuple((a + b) / 2.0), quat_z_to(b - a), rgba)

