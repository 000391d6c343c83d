"""A fixed depth camera simulated by ray casting (``mj_multiRay``), unprojected to world points.

Rays are cast only against the object's and the hand's collision geoms (the floor is excluded), so
every hit is a point on the hand or the object, as after the usual workspace crop of a real depth
camera. The hits are resampled to exactly ``n_points`` (a seeded random subset, or sampling with
replacement when fewer rays hit); no hit at all gives the camera's look-at point repeated.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .scene import BASE_POS, SceneIndex


@dataclass(frozen=True)
class CameraConfig:
    pos: tuple[float, float, float] = (0.42, -0.42, 1.02)   # m, world
    look_at: tuple[float, float, float] = (0.0, 0.0, 0.62)  # m, world
    fovy_deg: float = 44.0
    width: int = 64
    height: int = 48
    max_depth: float = 2.0  # m


def camera_frame(cfg: CameraConfig) -> np.ndarray:
    """Rotation (3, 3) whose columns are the camera's right, up and backward axes (OpenGL style)."""
    pos, target = np.asarray(cfg.pos, float), np.asarray(cfg.look_at, float)
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.stack([right, up, -forward], axis=1)


def ray_directions(cfg: CameraConfig) -> np.ndarray:
    """Unit ray directions (H*W, 3) in the world frame through each pixel centre."""
    tan_y = np.tan(np.deg2rad(cfg.fovy_deg) / 2)
    tan_x = tan_y * cfg.width / cfg.height
    xs = (np.arange(cfg.width) + 0.5) / cfg.width * 2 - 1
    ys = 1 - (np.arange(cfg.height) + 0.5) / cfg.height * 2
    gx, gy = np.meshgrid(xs * tan_x, ys * tan_y)
    cam_dirs = np.stack([gx, gy, -np.ones_like(gx)], axis=-1).reshape(-1, 3)
    world = cam_dirs @ camera_frame(cfg).T
    return world / np.linalg.norm(world, axis=1, keepdims=True)


class DepthCamera:
    """Casts the camera's rays each frame and returns an (n_points, 3) float32 world-frame cloud."""

    def __init__(self, idx: SceneIndex, n_points: int, cfg: CameraConfig = CameraConfig()):
        self.cfg = cfg
        self.n_points = n_points
        self.origin = np.asarray(cfg.pos, dtype=np.float64)
        self.dirs = ray_directions(cfg)
        self._flat_dirs = self.dirs.reshape(-1).copy()
        self.n_rays = len(self.dirs)
        self.geomgroup = idx.cloud_geomgroup.copy()
        self._geomid = np.zeros(self.n_rays, dtype=np.int32)
        self._dist = np.zeros(self.n_rays, dtype=np.float64)
        self.fallback = np.asarray(cfg.look_at, dtype=np.float32)

    def cast(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """All hits: (K, 3) points and (K,) geom ids."""
        mujoco.mj_multiRay(model, data, self.origin, self._flat_dirs, self.geomgroup, 1, 0,
                           self._geomid, self._dist, None, self.n_rays, self.cfg.max_depth)
        hit = self._geomid >= 0
        points = self.origin + self.dirs[hit] * self._dist[hit, None]
        return points, self._geomid[hit].copy()

    def capture(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> np.ndarray:
        points, _ = self.cast(model, data)
        return resample(points, self.n_points, rng, self.fallback)


def resample(points: np.ndarray, n_points: int, rng: np.random.Generator, fallback: np.ndarray) -> np.ndarray:
    """Exactly ``n_points`` rows: a random subset, or all points plus random repeats when short."""
    k = len(points)
    if k == 0:
        return np.repeat(fallback[None, :], n_points, axis=0).astype(np.float32)
    if k >= n_points:
        choice = rng.choice(k, size=n_points, replace=False)
    else:
        choice = np.concatenate([np.arange(k), rng.integers(0, k, size=n_points - k)])
    return points[np.sort(choice)].astype(np.float32)


__all__ = ["BASE_POS", "CameraConfig", "DepthCamera", "ray_directions", "resample"]
