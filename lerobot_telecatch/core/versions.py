"""The package versions a measured number depends on (physics, numerics, LeRobot), recorded beside results.

A MuJoCo release changes the outcome of some seeded throws (4.2.0 against the pinned 4.1.0: 15 of 300
Tele-Pure episodes, measured in session 11), so every ``results.json`` of ``eval-teleop`` and every pipeline
report says which versions made it.
"""
from __future__ import annotations

from importlib import metadata

PACKAGES = ("mujoco", "torch", "numpy", "lerobot", "gymnasium-robotics")


def stack_versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """``{"mujoco": "4.1.0", ...}``: the installed version of each package, or ``"not installed"``."""
    versions = {}
    for name in packages:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


__all__ = ["PACKAGES", "stack_versions"]
