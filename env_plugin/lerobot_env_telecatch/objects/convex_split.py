"""Split one closed triangle mesh into a few convex hulls by axis-aligned cuts.

A piece is the triangle soup of the mesh clipped to one side of some cutting planes. Its hull is
the hull of the clipped triangles' corners (the missing cap lies inside it), and its solid volume
is exact without the cap: by the divergence theorem, V = sum over surface of x_j n_j dA for any
axis j, and every cap lies in a plane normal to a cut axis, so choosing j among the axes not yet
cut makes all caps contribute zero. At most two cut axes are ever used (at most 4 pieces).
"""
from __future__ import annotations

import numpy as np

from .geometry import mesh_volume_and_centroid
from .hull import convex_hull

EXCESS_LIMIT = 1.5  # split a piece while hull volume > 1.5 x its solid volume


def split_into_hulls(triangles: np.ndarray, max_pieces: int = 4) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex hulls (vertices (V, 3), faces (F, 3)) covering the solid bounded by ``triangles``.

    triangles: (T, 3, 3) corners of an outward-wound closed surface, in m.
    """
    return _split(np.asarray(triangles, dtype=float), frozenset(), max_pieces)


def _split(triangles: np.ndarray, cut_axes: frozenset, budget: int):
    hull = convex_hull(triangles.reshape(-1, 3))
    free_axes = [axis for axis in range(3) if axis not in cut_axes]
    if budget < 2 or not free_axes:
        return [hull]
    solid = _solid_volume(triangles, free_axes[0])
    hull_volume = mesh_volume_and_centroid(*hull)[0]
    if solid <= 0 or hull_volume <= EXCESS_LIMIT * solid:
        return [hull]
    points = triangles.reshape(-1, 3)
    low, high = points.min(axis=0), points.max(axis=0)
    axis = int(np.argmax(high - low))
    if len(cut_axes | {axis}) > 2:  # keep a free axis for the volume formula
        axis = max(cut_axes, key=lambda a: (high - low)[a])
    middle = 0.5 * (low[axis] + high[axis])
    below = _clip(triangles, axis, middle, keep_below=True)
    above = _clip(triangles, axis, middle, keep_below=False)
    if len(below) == 0 or len(above) == 0:
        return [hull]
    axes = cut_axes | {axis}
    half = budget // 2
    try:
        return _split(below, axes, half) + _split(above, axes, budget - half)
    except ValueError:  # a sliver piece without volume: keep the unsplit hull
        return [hull]


def _solid_volume(triangles: np.ndarray, axis: int) -> float:
    """Volume (m^3) enclosed by the surface plus planar caps normal to cut axes (see module)."""
    area_vectors = 0.5 * np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    mean_coordinate = triangles[:, :, axis].mean(axis=1)
    return float((area_vectors[:, axis] * mean_coordinate).sum())


def _clip(triangles: np.ndarray, axis: int, plane: float, keep_below: bool) -> np.ndarray:
    """Triangles clipped to the half-space x_axis <= plane (or >=), fan-triangulated."""
    signed = (triangles[:, :, axis] - plane) * (1.0 if keep_below else -1.0)
    inside = signed <= 0.0
    kept = [triangles[inside.all(axis=1)]]
    for triangle, distances in zip(triangles[inside.any(axis=1) & ~inside.all(axis=1)],
                                   signed[inside.any(axis=1) & ~inside.all(axis=1)]):
        polygon = _clip_polygon(triangle, distances)
        kept.extend(np.array([[polygon[0], polygon[k], polygon[k + 1]]])
                    for k in range(1, len(polygon) - 1))
    return np.concatenate(kept) if kept else np.zeros((0, 3, 3))


def _clip_polygon(corners: np.ndarray, distances: np.ndarray) -> list[np.ndarray]:
    """Sutherland-Hodgman: the part of a triangle with distance <= 0, corners in order."""
    polygon = []
    for k in range(3):
        a, b = corners[k], corners[(k + 1) % 3]
        da, db = distances[k], distances[(k + 1) % 3]
        if da <= 0.0:
            polygon.append(a)
        if (da < 0.0 < db) or (db < 0.0 < da):
            polygon.append(a + (b - a) * (da / (da - db)))
    return polygon
