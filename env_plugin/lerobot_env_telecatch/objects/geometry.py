"""Closed-form geometry of one convex part: volume, centre of mass and bounding box.

All lengths are in metres, volumes in m^3. Primitive sizes follow MuJoCo's geom ``size``
semantics (half-sizes; capsule and cylinder axes along the part's local z). The volumes are the
ones MuJoCo's compiler uses, so ``density = mass / total_volume`` reproduces ``mass`` exactly.
"""
from __future__ import annotations

import math

import numpy as np

PRIMITIVE_KINDS = ("sphere", "capsule", "box", "cylinder", "ellipsoid")
PART_KINDS = PRIMITIVE_KINDS + ("mesh",)
SIZE_LENGTHS = {"sphere": 1, "capsule": 2, "box": 3, "cylinder": 2, "ellipsoid": 3, "mesh": 0}


def quat_to_matrix(quat) -> np.ndarray:
    """3x3 rotation matrix of a (w, x, y, z) quaternion (normalised first)."""
    w, x, y, z = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_z_to(axis) -> tuple[float, float, float, float]:
    """(w, x, y, z) quaternion rotating local +z onto the direction ``axis``."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    cos_angle = float(a[2])
    if cos_angle < -1 + 1e-12:
        return (0.0, 1.0, 0.0, 0.0)
    half = np.array([1.0 + cos_angle, -a[1], a[0], 0.0])  # (1 + z.a, z x a)
    half /= np.linalg.norm(half)
    return tuple(float(v) for v in half)


def mesh_volume_and_centroid(vertices: np.ndarray, faces: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed volume (m^3) and volume centroid (m) of a closed, outward-wound triangle mesh."""
    tri = vertices[faces]
    six_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    volume = six_vol.sum() / 6.0
    if abs(volume) < 1e-18:
        return 0.0, vertices.mean(axis=0)
    centroid = (six_vol[:, None] * tri.sum(axis=1)).sum(axis=0) / (24.0 * volume)
    return float(volume), centroid


def primitive_volume(kind: str, size) -> float:
    """Volume (m^3) of a MuJoCo primitive from its half-size vector."""
    if kind == "sphere":
        return 4.0 / 3.0 * math.pi * size[0] ** 3
    if kind == "capsule":
        return math.pi * size[0] ** 2 * 2.0 * size[1] + 4.0 / 3.0 * math.pi * size[0] ** 3
    if kind == "box":
        return 8.0 * size[0] * size[1] * size[2]
    if kind == "cylinder":
        return math.pi * size[0] ** 2 * 2.0 * size[1]
    if kind == "ellipsoid":
        return 4.0 / 3.0 * math.pi * size[0] * size[1] * size[2]
    raise ValueError(f"not a primitive kind: {kind!r}")


def primitive_half_extents(kind: str, size, rotation: np.ndarray) -> np.ndarray:
    """Half-widths (m) along the parent x, y, z axes of a rotated primitive centred at 0."""
    axis = rotation[:, 2]
    if kind == "sphere":
        return np.full(3, size[0])
    if kind == "capsule":
        return np.abs(axis) * size[1] + size[0]
    if kind == "cylinder":
        return np.abs(axis) * size[1] + size[0] * np.sqrt(np.clip(1.0 - axis ** 2, 0.0, 1.0))
    if kind == "box":
        return np.abs(rotation) @ np.asarray(size, dtype=float)
    if kind == "ellipsoid":
        return np.sqrt((rotation ** 2) @ np.asarray(size, dtype=float) ** 2)
    raise ValueError(f"not a primitive kind: {kind!r}")
