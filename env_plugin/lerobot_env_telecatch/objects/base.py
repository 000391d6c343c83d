"""An object to catch, described as a compound of convex parts, and how it enters an MjSpec.

Frame convention: the object frame is the body frame of the env's free-floating "object" body;
+z is "up" for objects with a natural upright pose (cup, teapot, vase, bottle). ``ObjectModel``
re-centres its parts on construction so that the compound's centre of mass (uniform density) is
at the body origin.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from .geometry import (
    PART_KINDS,
    SIZE_LENGTHS,
    mesh_volume_and_centroid,
    primitive_half_extents,
    primitive_volume,
    quat_to_matrix,
)

SPLITS = ("train", "unseen", "user")
GEOM_GROUP = 2
FRICTION = (1.0, 0.005, 0.0001)
CONDIM = 4
_GEOM_TYPES = {
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


def _frozen_array(values, dtype) -> np.ndarray:
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Part:
    """One convex piece of an object.

    kind: "sphere" | "capsule" | "box" | "cylinder" | "ellipsoid" | "mesh".
    size: MuJoCo geom half-sizes in m (sphere (r,), capsule/cylinder (r, half_length),
        box (hx, hy, hz), ellipsoid (a, b, c), mesh ()).
    pos: part frame origin in the object frame (m); quat: its orientation (w, x, y, z).
    rgba: colour in [0, 1]. vertices (V, 3) in m and faces (F, 3) vertex indices, outward
        wound, describe a convex mesh part in the part frame (mesh parts only).
    """

    kind: str
    size: tuple[float, ...] = ()
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    def __post_init__(self):
        if self.kind not in PART_KINDS:
            raise ValueError(f"part kind {self.kind!r} is not one of {PART_KINDS}")
        if len(self.size) != SIZE_LENGTHS[self.kind] or any(s <= 0 for s in self.size):
            raise ValueError(f"{self.kind} part needs {SIZE_LENGTHS[self.kind]} positive sizes, "
                             f"got {self.size}")
        for field_name, length in (("pos", 3), ("quat", 4), ("rgba", 4)):
            if len(getattr(self, field_name)) != length:
                raise ValueError(f"part {field_name} needs {length} numbers, got "
                                 f"{getattr(self, field_name)}")
        object.__setattr__(self, "size", tuple(float(s) for s in self.size))
        object.__setattr__(self, "pos", tuple(float(p) for p in self.pos))
        object.__setattr__(self, "quat", tuple(float(q) for q in self.quat))
        object.__setattr__(self, "rgba", tuple(float(c) for c in self.rgba))
        if self.kind == "mesh":
            self._freeze_mesh()

    def _freeze_mesh(self):
        if self.vertices is None or self.faces is None:
            raise ValueError("a mesh part needs vertices and faces")
        vertices = _frozen_array(self.vertices, float)
        faces = _frozen_array(self.faces, np.int32)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 4:
            raise ValueError(f"mesh part vertices must be (V>=4, 3), got {vertices.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= len(vertices):
            raise ValueError("mesh part faces must be (F, 3) indices into vertices")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Part):
            return NotImplemented
        same_mesh = (self.kind != "mesh" or (np.array_equal(self.vertices, other.vertices)
                                             and np.array_equal(self.faces, other.faces)))
        return (self.kind, self.size, self.pos, self.quat, self.rgba) == (
            other.kind, other.size, other.pos, other.quat, other.rgba) and same_mesh

    def __hash__(self) -> int:
        mesh_key = b"" if self.kind != "mesh" else self.vertices.tobytes() + self.faces.tobytes()
        return hash((self.kind, self.size, self.pos, self.quat, self.rgba, mesh_key))

    @property
    def rotation(self) -> np.ndarray:
        """3x3 rotation of the part frame in the object frame."""
        return quat_to_matrix(self.quat)

    @property
    def volume(self) -> float:
        """Volume in m^3 (what MuJoCo's compiler integrates for this geom)."""
        if self.kind == "mesh":
            return mesh_volume_and_centroid(self.vertices, self.faces)[0]
        return primitive_volume(self.kind, self.size)

    @property
    def centroid(self) -> np.ndarray:
        """Volume centroid in the object frame (m)."""
        if self.kind == "mesh":
            local = mesh_volume_and_centroid(self.vertices, self.faces)[1]
            return np.asarray(self.pos) + self.rotation @ local
        return np.asarray(self.pos, dtype=float)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned (lower, upper) corners in the object frame (m)."""
        if self.kind == "mesh":
            points = np.asarray(self.pos) + self.vertices @ self.rotation.T
            return points.min(axis=0), points.max(axis=0)
        half = primitive_half_extents(self.kind, self.size, self.rotation)
        return np.asarray(self.pos) - half, np.asarray(self.pos) + half

    def moved(self, offset) -> "Part":
        """The same part translated by ``offset`` (m)."""
        return replace(self, pos=tuple(np.asarray(self.pos) + np.asarray(offset, dtype=float)))

    def scaled(self, factor: float) -> "Part":
        """The part scaled uniformly about the object origin by ``factor``."""
        if self.kind == "mesh":
            return replace(self, pos=tuple(np.asarray(self.pos) * factor),
                           vertices=self.vertices * factor)
        return replace(self, size=tuple(s * factor for s in self.size),
                       pos=tuple(np.asarray(self.pos) * factor))


def compound_centroid(parts) -> np.ndarray:
    """Volume-weighted centroid (m) of parts, overlaps counted twice as MuJoCo does."""
    volumes = np.array([p.volume for p in parts])
    centroids = np.array([p.centroid for p in parts])
    return volumes @ centroids / volumes.sum()


@dataclass(frozen=True)
class ObjectModel:
    """A catchable object: convex parts plus nominal physical and task data.

    name: registry key; label: human-readable noun; split: "train" | "unseen" | "user";
    parts: convex pieces (re-centred so the centre of mass is at the origin);
    mass: total mass in kg; task: natural-language task text.
    size_m (computed): largest side of the axis-aligned bounding box, in m.
    """

    name: str
    label: str
    split: str
    parts: tuple[Part, ...]
    mass: float
    task: str = ""
    size_m: float = field(init=False)

    def __post_init__(self):
        if self.split not in SPLITS:
            raise ValueError(f"split {self.split!r} is not one of {SPLITS}")
        if not self.parts or self.mass <= 0:
            raise ValueError(f"object {self.name!r} needs at least one part and a positive mass")
        parts = tuple(self.parts)
        if self.total_volume_of(parts) <= 0:
            raise ValueError(f"object {self.name!r} has no volume")
        offset = -compound_centroid(parts)
        object.__setattr__(self, "parts", tuple(p.moved(offset) for p in parts))
        object.__setattr__(self, "task", self.task or f"catch the falling {self.label}")
        object.__setattr__(self, "size_m", float(self.extents_m.max()))

    @staticmethod
    def total_volume_of(parts) -> float:
        return float(sum(p.volume for p in parts))

    @property
    def volume(self) -> float:
        """Sum of part volumes in m^3 (overlaps counted twice, as in MuJoCo)."""
        return self.total_volume_of(self.parts)

    @property
    def density(self) -> float:
        """Uniform density in kg/m^3 that gives the parts a total mass of ``mass``."""
        return self.mass / self.volume

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned (lower, upper) corners of all parts in the object frame (m)."""
        lows, highs = zip(*(p.bounds() for p in self.parts))
        return np.min(lows, axis=0), np.max(highs, axis=0)

    @property
    def extents_m(self) -> np.ndarray:
        """Side lengths (m) of the axis-aligned bounding box along x, y, z."""
        low, high = self.bounds()
        return high - low

    def scaled(self, factor: float, mass: float | None = None) -> "ObjectModel":
        """A copy scaled by ``factor``; mass defaults to ``mass * factor**3`` (same density)."""
        new_mass = self.mass * factor ** 3 if mass is None else mass
        return replace(self, parts=tuple(p.scaled(factor) for p in self.parts), mass=new_mass)

    def add_to(self, spec: mujoco.MjSpec, body: mujoco.MjsBody) -> list[str]:
        """Add one geom per part to ``body``; returns the geom names "object/<i>".

        Geoms: group 2, contype = conaffinity = 1, condim 4, friction (1, 0.005, 1e-4), and one
        uniform density so that the compiled body mass equals ``self.mass``. Mesh parts add a
        mesh asset named "object_mesh/<name>/<i>" (suffixed if that name is taken).
        """
        density = self.density
        names = []
        for index, part in enumerate(self.parts):
            geom = body.add_geom()
            geom.name = f"object/{index}"
            geom.type = _GEOM_TYPES[part.kind]
            geom.size = list(part.size) + [0.0] * (3 - len(part.size))
            geom.pos = list(part.pos)
            geom.quat = list(part.quat)
            geom.rgba = list(part.rgba)
            geom.group = GEOM_GROUP
            geom.contype = 1
            geom.conaffinity = 1
            geom.condim = CONDIM
            geom.friction = list(FRICTION)
            geom.density = density
            if part.kind == "mesh":
                geom.meshname = _add_mesh_asset(spec, f"object_mesh/{self.name}/{index}", part)
            names.append(geom.name)
        return names


def _add_mesh_asset(spec: mujoco.MjSpec, base_name: str, part: Part) -> str:
    """Add ``part``'s convex mesh to ``spec`` under a name not yet used; returns the name."""
    name, suffix = base_name, 1
    while spec.mesh(name) is not None:
        name, suffix = f"{base_name}#{suffix}", suffix + 1
    mesh = spec.add_mesh()
    mesh.name = name
    mesh.uservert = part.vertices.ravel().tolist()
    mesh.userface = part.faces.ravel().tolist()
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
    return name
