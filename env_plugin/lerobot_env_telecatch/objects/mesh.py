"""Load a user's OBJ / STL file as an object made of convex mesh parts.

Decomposition ("hulls", the default, deterministic): one convex hull per connected component; past
``max_parts`` components the smallest are merged into one hull. A single closed component whose
hull is over 1.5x its volume is cut along its longest axes into up to 4 hulls
(``convex_split``). ``decomposition="coacd"`` uses the optional ``coacd`` package instead.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .base import ObjectModel, Part
from .convex_split import split_into_hulls
from .geometry import mesh_volume_and_centroid
from .hull import convex_hull

MESH_SUFFIXES = (".obj", ".stl")
USER_RGBA = (0.65, 0.55, 0.75, 1.0)
MAX_SINGLE_SPLIT = 4


def load_mesh_object(path, name: str | None = None, scale: float = 1.0, mass: float = 0.1,
                     max_parts: int = 16, decomposition: str = "hulls") -> ObjectModel:
    """An ``ObjectModel`` (split "user") from a mesh file.

    path: .obj or .stl file; name: registry key (default: the file stem); scale: factor applied
    to the file's coordinates to get metres; mass: total mass in kg; max_parts: most convex
    parts; decomposition: "hulls" or "coacd". Raises ValueError naming the file when it is
    missing, unreadable, empty, has non-finite coordinates or encloses no volume.
    """
    path = Path(path)
    _check_arguments(path, scale, mass, max_parts, decomposition)
    mesh = _read_mesh(path)
    mesh.apply_scale(scale)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    try:
        hulls = _decompose(mesh, max_parts, decomposition)
    except ValueError as error:
        raise ValueError(f"mesh file {path}: {error}") from None
    parts = tuple(Part("mesh", vertices=v, faces=f, rgba=USER_RGBA) for v, f in hulls)
    label = name or path.stem
    return ObjectModel(name=label, label=label, split="user", parts=parts, mass=mass)


def _check_arguments(path: Path, scale: float, mass: float, max_parts: int, decomposition: str):
    if not path.is_file():
        raise ValueError(f"mesh file {path} does not exist (expected an .obj or .stl file)")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"mesh file {path}: expected a file ending in {MESH_SUFFIXES}")
    if not (np.isfinite(scale) and scale > 0 and np.isfinite(mass) and mass > 0):
        raise ValueError(f"mesh file {path}: scale and mass must be positive, got {scale}, {mass}")
    if max_parts < 1:
        raise ValueError(f"mesh file {path}: max_parts must be >= 1, got {max_parts}")
    if decomposition not in ("hulls", "coacd"):
        raise ValueError(f"mesh file {path}: decomposition must be 'hulls' or 'coacd', "
                         f"got {decomposition!r}")


def _read_mesh(path: Path) -> trimesh.Trimesh:
    """The file's triangle mesh, validated (>= 4 finite vertices, faces, non-zero hull volume)."""
    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as error:  # noqa: BLE001 - trimesh raises many kinds on bad input
        raise ValueError(f"mesh file {path} could not be read as a mesh: {error}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.vertices) < 4 or len(mesh.faces) < 4:
        raise ValueError(f"mesh file {path}: expected a triangle mesh with >= 4 vertices and "
                         f">= 4 faces, found none or too few")
    if not np.isfinite(mesh.vertices).all():
        raise ValueError(f"mesh file {path}: vertex coordinates must be finite (found NaN/inf)")
    mesh.merge_vertices()
    mesh.remove_unreferenced_vertices()
    try:
        convex_hull(mesh.vertices)
    except ValueError as error:
        raise ValueError(f"mesh file {path}: expected a solid with non-zero volume ({error})") from None
    return mesh


def _decompose(mesh: trimesh.Trimesh, max_parts: int, decomposition: str):
    if decomposition == "coacd":
        return _coacd_hulls(mesh, max_parts)
    components = mesh.split(only_watertight=False)
    if len(components) <= 1:
        return _single_component_hulls(mesh, max_parts)
    return _component_hulls(components, max_parts)


def _single_component_hulls(mesh: trimesh.Trimesh, max_parts: int):
    if not mesh.is_watertight or max_parts < 2:
        return [convex_hull(mesh.vertices)]
    if not mesh.is_winding_consistent or mesh.volume < 0:
        mesh.fix_normals()
    return split_into_hulls(mesh.triangles, max_pieces=min(MAX_SINGLE_SPLIT, max_parts))


def _component_hulls(components, max_parts: int):
    """One hull per component, largest first; the rest merged into one hull past max_parts."""
    hulls, flat_points = [], []
    for component in components:
        try:
            hulls.append(convex_hull(component.vertices))
        except ValueError:  # a flat sheet or a stray edge: merge it with the small ones
            flat_points.append(component.vertices)
    hulls.sort(key=lambda hull: -mesh_volume_and_centroid(*hull)[0])
    keep = max_parts - 1 if len(hulls) > max_parts or (flat_points and len(hulls) == max_parts) \
        else len(hulls)
    merged = [hull[0] for hull in hulls[keep:]] + flat_points
    hulls = hulls[:keep]
    if merged:
        try:
            hulls.append(convex_hull(np.concatenate(merged)))
        except ValueError:
            pass  # only flat leftovers: they carry no volume
    if not hulls:
        raise ValueError("no component encloses a volume")
    return hulls


def _coacd_hulls(mesh: trimesh.Trimesh, max_parts: int):
    try:
        import coacd
    except ImportError:
        raise ValueError("decomposition='coacd' needs the optional package coacd "
                         "(pip install coacd)") from None
    pieces = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), max_convex_hull=max_parts,
                             seed=0)
    return [convex_hull(np.asarray(vertices)) for vertices, _ in pieces]
