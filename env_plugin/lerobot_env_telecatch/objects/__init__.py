"""Objects to catch: the built-in catalogue (10 training + 3 unseen categories) and user meshes.

``get_object(name)`` returns an ``ObjectModel``; ``ObjectModel.add_to(spec, body)`` puts its convex
parts as geoms on the env's free "object" body. A name that is the path of an existing .obj / .stl
file is loaded with ``load_mesh_object``; ``register_object`` adds your own objects.
"""
from __future__ import annotations

from pathlib import Path

from .base import SPLITS, ObjectModel, Part
from .catalog import BUILDERS, TRAIN_BUILDERS, UNSEEN_BUILDERS
from .mesh import MESH_SUFFIXES, load_mesh_object

TRAIN_OBJECTS: tuple[str, ...] = tuple(b.__name__ for b in TRAIN_BUILDERS)
UNSEEN_OBJECTS: tuple[str, ...] = tuple(b.__name__ for b in UNSEEN_BUILDERS)

_REGISTRY: dict[str, ObjectModel] = {name: build() for name, build in BUILDERS.items()}


def register_object(obj: ObjectModel, overwrite: bool = False) -> ObjectModel:
    """Make ``obj`` available to ``get_object(obj.name)``; returns it."""
    if not isinstance(obj, ObjectModel):
        raise TypeError(f"expected an ObjectModel, got {type(obj).__name__}")
    if obj.name in _REGISTRY and not overwrite:
        raise ValueError(f"object {obj.name!r} is already registered (pass overwrite=True)")
    _REGISTRY[obj.name] = obj
    return obj


def get_object(name: str) -> ObjectModel:
    """The registered object ``name``, or the object loaded from an .obj / .stl file path."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if str(name).lower().endswith(MESH_SUFFIXES):
        return load_mesh_object(Path(name))
    raise ValueError(f"unknown object {name!r}; expected one of {object_names()} "
                     f"or the path of an .obj / .stl file")


def object_names(split: str | None = None) -> list[str]:
    """Registered names (catalogue order, then registration order), optionally of one split."""
    if split is not None and split not in SPLITS:
        raise ValueError(f"split {split!r} is not one of {SPLITS}")
    return [name for name, obj in _REGISTRY.items() if split is None or obj.split == split]


__all__ = [
    "ObjectModel", "Part", "TRAIN_OBJECTS", "UNSEEN_OBJECTS", "get_object", "load_mesh_object",
    "object_names", "register_object",
]
