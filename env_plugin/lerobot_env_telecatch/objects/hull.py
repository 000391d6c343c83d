"""Convex hull of a point set, computed by MuJoCo's own qhull (no scipy needed).

MuJoCo builds the convex hull of every mesh it compiles; a face-less mesh asset is compiled as
the hull of its vertices, and ``model.mesh_graph`` then lists the hull's vertices and faces as
indices into the vertices we passed in.
"""
from __future__ import annotations

import mujoco
import numpy as np

from .geometry import mesh_volume_and_centroid

MIN_HULL_VOLUME = 1e-12  # m^3 (a 0.1 mm cube): anything flatter is treated as degenerate


def convex_hull(points) -> tuple[np.ndarray, np.ndarray]:
    """Hull of ``points`` (N, 3) in m: (vertices (V, 3), faces (F, 3)), outward wound.

    Raises ValueError for fewer than 4 distinct points or a flat / degenerate point set.
    """
    unique = np.unique(np.asarray(points, dtype=float).reshape(-1, 3), axis=0)
    if len(unique) < 4:
        raise ValueError(f"a convex hull needs >= 4 distinct points, got {len(unique)}")
    model = _compile_point_cloud(unique)
    used, faces = _hull_from_graph(model.mesh_graph, len(unique))
    vertices = unique[used]
    faces = np.searchsorted(used, faces)
    volume, _ = mesh_volume_and_centroid(vertices, faces)
    if abs(volume) < MIN_HULL_VOLUME:
        raise ValueError(f"points are flat or degenerate (hull volume {volume:.3g} m^3)")
    if volume < 0:
        faces = faces[:, ::-1]
    return vertices, np.ascontiguousarray(faces, dtype=np.int32)


def _compile_point_cloud(points: np.ndarray) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    mesh = spec.add_mesh()
    mesh.name = "hull"
    mesh.uservert = points.ravel().tolist()
    geom = spec.worldbody.add_body().add_geom()
    geom.type = mujoco.mjtGeom.mjGEOM_MESH
    geom.meshname = "hull"
    try:
        model = spec.compile()
    except ValueError as error:
        raise ValueError(f"points are flat or degenerate ({str(error).splitlines()[0]})") from None
    if model.nmeshvert != len(points) or model.mesh_graphadr[0] < 0:
        raise ValueError("MuJoCo did not produce a convex hull for these points")
    return model


def _hull_from_graph(graph: np.ndarray, point_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Sorted used vertex ids and (F, 3) faces (global ids) from a MuJoCo mesh graph.

    Layout: numvert, numface, vert_edgeadr[numvert], vert_globalid[numvert],
    edge_localid[numvert + 3 numface], face_globalid[3 numface].
    """
    vert_count, face_count = int(graph[0]), int(graph[1])
    face_start = 2 + 3 * vert_count + 3 * face_count
    faces = np.asarray(graph[face_start:face_start + 3 * face_count]).reshape(-1, 3)
    if faces.size == 0 or faces.max() >= point_count:
        raise ValueError("MuJoCo returned an unexpected hull graph")
    return np.unique(faces), faces
