"""A fixed depth camera simulated by ray casting (``mj_multiRay``), unprojected to world points.

Rays are cast only against the object's and the hand's collision geoms (the floor is excluded), so
every hit is a point on the hand or the object, as after the usual workspace crop of a real depth
camera. The hits are resampled to exactly ``n_points`` (a seeded random subset, or sampling with
replacement when fewer rays hit); no hit at all gives the camera's look-at point repeated.

The camera frames the catch region ``CATCH_REGION`` (the hand and the space above it where the object
falls) from the -y side, 1.3 m away, at 200 x 223 rays, so that typically >= 1300 rays hit hand and
object. Casting all 44,600 rays would cost 12-25 ms, so each frame first culls the rays that cannot hit
anything: every candidate geom is bounded by spheres (a sphere, a roundish ellipsoid's largest
semi-axis, the two end spheres of a capsule or cylinder) or by the 8 corners of its oriented bounding
box (boxes, meshes, flat ellipsoids), whose exact image-plane extent gives a pixel box (grown by one
pixel); only the rays inside the union of those boxes are cast, in ray order. A ray outside every box
misses every geom, so the hits are exactly those of casting every ray (``DepthCamera.cast_all``;
tests/test_env_fast_paths.py). About 1.3-1.5 rays are cast per hit.

The hand's mesh collision geoms are left out unless ``CameraConfig.hand_meshes`` is set: ShadowHand's
forearm mesh costs ~20 us per ray (0.3-0.6 us for the primitives) and would be ~60% of the cloud's
points, for ~20x the cost (BENCHMARKS.md); the LinkerHand-class hands have no forearm at all.
"""
from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass

import mujoco
import numpy as np

from .scene import BASE_POS, SceneIndex

# world-frame box (m) the default camera frames: x from behind the wrist to past the fingertips, y to
# either side, z from below the palm up to the highest launch
CATCH_REGION = ((-0.2, -0.2, 0.42), (0.25, 0.2, 0.95))

_G = mujoco.mjtGeom
# bounds: spheres of radius size[0] at these multiples of size[1] along the geom's z axis, or the box
# ``geom_aabb`` (centre, half sizes in the geom frame; for meshes it bounds every vertex). A roundish
# ellipsoid is bounded by the sphere of its largest semi-axis, a flat or long one by its box.
_SPHERE_LIKE = {int(_G.mjGEOM_SPHERE): (0,), int(_G.mjGEOM_CAPSULE): (-1, 1), int(_G.mjGEOM_CYLINDER): (-1, 1)}
_BOXED = (int(_G.mjGEOM_BOX), int(_G.mjGEOM_MESH))
_ELLIPSOID, _ROUNDISH = int(_G.mjGEOM_ELLIPSOID), 0.6  # smallest / largest semi-axis
_CORNER_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # (8, 3)
_MARGIN_REL, _MARGIN_ABS = 1e-6, 1e-6  # bounds are grown by this much (m): rounding never culls a hit
_MARGIN_PIX = 1.0                      # and the pixel boxes by one pixel on every side


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole depth camera (OpenGL axes: looks along -z, y up). The defaults frame ``CATCH_REGION``
    (see ``frame_region``): from (0.025, -1.065, 1.43), 1.3 m away and 35 deg above the horizontal, on
    the -y side (fingers point to the image's right), 200 x 223 rays (~0.13 deg/pixel)."""

    pos: tuple[float, float, float] = (0.025, -1.065, 1.43)    # m, world
    look_at: tuple[float, float, float] = (0.025, -0.002, 0.683)  # m, world
    fovy_deg: float = 28.7
    width: int = 200
    height: int = 223
    max_depth: float = 3.0  # m
    hand_meshes: bool = False  # also ray-cast the hand's mesh collision geoms (slow; see module doc)


def camera_frame(cfg: CameraConfig) -> np.ndarray:
    """Rotation (3, 3) whose columns are the camera's right, up and backward axes (OpenGL style)."""
    pos, target = np.asarray(cfg.pos, float), np.asarray(cfg.look_at, float)
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return np.stack([right, up, -forward], axis=1)


def _tan_half_fov(cfg: CameraConfig) -> tuple[float, float]:
    tan_y = float(np.tan(np.deg2rad(cfg.fovy_deg) / 2))
    return tan_y * cfg.width / cfg.height, tan_y


def ray_directions(cfg: CameraConfig) -> np.ndarray:
    """Unit ray directions (H*W, 3) in the world frame through each pixel centre (row-major)."""
    tan_x, tan_y = _tan_half_fov(cfg)
    xs = (np.arange(cfg.width) + 0.5) / cfg.width * 2 - 1
    ys = 1 - (np.arange(cfg.height) + 0.5) / cfg.height * 2
    gx, gy = np.meshgrid(xs * tan_x, ys * tan_y)
    cam_dirs = np.stack([gx, gy, -np.ones_like(gx)], axis=-1).reshape(-1, 3)
    world = cam_dirs @ camera_frame(cfg).T
    return world / np.linalg.norm(world, axis=1, keepdims=True)


def project(cfg: CameraConfig, points: np.ndarray) -> np.ndarray:
    """Continuous pixel coordinates (N, 2) = (column, row) of world points (pixel centres are integers)."""
    tan_x, tan_y = _tan_half_fov(cfg)
    q = (np.asarray(points, float) - np.asarray(cfg.pos, float)) @ camera_frame(cfg)
    depth = -q[:, 2]
    col = (q[:, 0] / depth / tan_x + 1) * cfg.width / 2 - 0.5
    row = (1 - q[:, 1] / depth / tan_y) * cfg.height / 2 - 0.5
    return np.stack([col, row], axis=1)


def frame_region(pos, lo=CATCH_REGION[0], hi=CATCH_REGION[1], iters: int = 50) -> tuple[np.ndarray, float, float]:
    """(look_at, fovy_deg, width/height) of a camera at ``pos`` whose image just contains the box
    [lo, hi] (its 8 corners), centred. How the default ``CameraConfig`` was derived."""
    corners = np.array(list(itertools.product(*zip(lo, hi))), float)
    pos = np.asarray(pos, float)
    look = corners.mean(axis=0)
    dist = np.linalg.norm(look - pos)
    for _ in range(iters):
        rot = camera_frame(CameraConfig(pos=tuple(pos), look_at=tuple(look)))
        q = (corners - pos) @ rot
        tx, ty = q[:, 0] / -q[:, 2], q[:, 1] / -q[:, 2]
        centre = rot @ np.array([(tx.max() + tx.min()) / 2, (ty.max() + ty.min()) / 2, -1.0])
        look = pos + centre / np.linalg.norm(centre) * dist
    half_x, half_y = (tx.max() - tx.min()) / 2, (ty.max() - ty.min()) / 2
    return look, float(np.rad2deg(2 * np.arctan(half_y))), float(half_x / half_y)


class DepthCamera:
    """Casts the camera's rays each frame and returns an (n_points, 3) float32 world-frame cloud.

    ``cast`` casts only the rays that can hit something (see the module doc); ``cast_all`` casts every
    ray (the brute-force reference). ``last_n_cast`` / ``last_n_hits`` report the latest frame.
    """

    def __init__(self, idx: SceneIndex, n_points: int, cfg: CameraConfig = CameraConfig()):
        self.cfg = cfg
        self.n_points = n_points
        self.origin = np.asarray(cfg.pos, dtype=np.float64)
        self.dirs = ray_directions(cfg)
        self._flat_dirs = self.dirs.reshape(-1).copy()
        self.n_rays = len(self.dirs)
        self.geomgroup = idx.cloud_geomgroup.copy()
        self._idx = idx
        self._geomid = np.zeros(self.n_rays, dtype=np.int32)
        self._dist = np.zeros(self.n_rays, dtype=np.float64)
        self._mask = np.zeros((cfg.height, cfg.width), dtype=bool)
        self.fallback = np.asarray(cfg.look_at, dtype=np.float32)
        self._rot = camera_frame(cfg)
        self._tan_x, self._tan_y = _tan_half_fov(cfg)
        w, h = cfg.width, cfg.height
        # b = (-u_lo, -v_lo, u_hi, v_hi) -> (-col_lo, row_from_v_lo, col_hi, -row_from_v_hi) with
        # col = (u / tan_x + 1) w/2 - 1/2 and row = (1 - v / tan_y) h/2 - 1/2
        self._px_scale = np.array([w / 2 / self._tan_x, h / 2 / self._tan_y, w / 2 / self._tan_x, h / 2 / self._tan_y])
        self._px_offset = np.array([-(w - 1) / 2, (h - 1) / 2, (w - 1) / 2, -(h - 1) / 2])
        self._px_clip = np.array([w, w, h, h], dtype=np.float64)
        self._model = None
        self.bodyexclude = 0  # the world body (the floor is also outside the camera's geom groups)
        self.last_n_cast = 0
        self.last_n_hits = 0

    # ---- per-model set-up (geoms the rays can hit, and how each is bounded)
    def _prepare(self, model: mujoco.MjModel) -> None:
        idx = self._idx
        group = np.clip(model.geom_group, 0, len(self.geomgroup) - 1)
        visible = self.geomgroup[group] != 0
        body = model.geom_bodyid
        gtype = model.geom_type
        self.bodyexclude = 0
        hand_mesh = visible & idx.hand_geom_mask & (gtype == int(_G.mjGEOM_MESH))
        if hand_mesh.any() and not self.cfg.hand_meshes:
            bodies = np.unique(body[hand_mesh])
            others = visible & ~hand_mesh & np.isin(body, bodies)
            world = visible & (body == 0)
            if len(bodies) == 1 and not others.any() and not world.any():
                self.bodyexclude = int(bodies[0])  # mj_multiRay can leave out one body
            else:
                warnings.warn("the hand's mesh collision geoms cannot be left out of the depth camera "
                              "(they share a body with other geoms or lie on several bodies); casting them",
                              stacklevel=3)
        geoms = np.flatnonzero(visible & (body != self.bodyexclude))
        sph_g, sph_sgn, sph_col, box_g, full = [], [], [], [], []
        for g in geoms.tolist():
            t = int(gtype[g])
            size = model.geom_size[g]
            if t == _ELLIPSOID and size.min() >= _ROUNDISH * size.max():
                sph_g.append(g)
                sph_sgn.append(0.0)
                sph_col.append(int(np.argmax(size)))  # object scaling is uniform: stays the largest
            elif t in _SPHERE_LIKE:
                for sgn in _SPHERE_LIKE[t]:
                    sph_g.append(g)
                    sph_sgn.append(float(sgn))
                    sph_col.append(0)
            elif t in _BOXED or t == _ELLIPSOID:
                box_g.append(g)
            else:  # plane, height field, SDF: no cheap bound, every ray is a candidate
                full.append(g)
        self._sph_g = np.array(sph_g, dtype=np.int64)
        self._sph_sgn = np.array(sph_sgn, dtype=np.float64)
        self._sph_col = np.array(sph_col, dtype=np.int64)
        self._box_g = np.array(box_g, dtype=np.int64)
        self._full = bool(full)
        self._pts = np.zeros((len(sph_g) + 8 * len(box_g), 3))
        # bounds (spheres, then boxes) regrouped by geom for the per-geom union
        owner = np.concatenate([self._sph_g, self._box_g])
        order = np.argsort(owner, kind="stable")
        self._order = order
        sorted_owner = owner[order]
        self._starts = np.flatnonzero(np.r_[True, sorted_owner[1:] != sorted_owner[:-1]]) if len(owner) else owner
        self._geoms = geoms
        self._model = model

    def _pixel_boxes(self, model: mujoco.MjModel, data: mujoco.MjData) -> list:
        """Per geom, a pixel box [col0, col1, row0, row1) holding every ray able to hit the geom."""
        ns, nb = len(self._sph_g), len(self._box_g)
        xpos, xmat, size = data.geom_xpos, data.geom_xmat, model.geom_size
        pts = self._pts
        if ns:  # sphere centres (the two ends of capsules and cylinders)
            g = self._sph_g
            np.multiply(xmat[g][:, 2::3], (self._sph_sgn * size[g, 1])[:, None], out=pts[:ns])
            pts[:ns] += xpos[g]
            rad = size[g, self._sph_col] * (1 + _MARGIN_REL) + _MARGIN_ABS
        if nb:  # the 8 corners of each oriented bounding box
            g = self._box_g
            aabb = model.geom_aabb[g]
            local = aabb[:, None, :3] + _CORNER_SIGNS * (aabb[:, None, 3:] * (1 + _MARGIN_REL) + _MARGIN_ABS)
            corners = np.matmul(local, xmat[g].reshape(-1, 3, 3).transpose(0, 2, 1))
            corners += xpos[g][:, None, :]
            pts[ns:] = corners.reshape(-1, 3)
        q = (pts - self.origin) @ self._rot  # camera frame: x right, y up, -z forward
        depth = -q[:, 2:]
        lat = q[:, :2]
        bounds = []  # per bound: (-u_lo, -v_lo, u_hi, v_hi) in image-plane units (X/Z, Y/Z)
        with np.errstate(divide="ignore", invalid="ignore"):
            if ns:
                # the two tangents u = X/Z from the centre of projection to the circle ((lat, depth), rad)
                d, la = depth[:ns], lat[:ns]
                d2r = d * d - (rad * rad)[:, None]  # > 0: the sphere lies in front of the camera's plane
                half = rad[:, None] * np.sqrt(la * la + d2r)
                mid = la * d
                b = np.concatenate([half - mid, mid + half], axis=1) / d2r
                b[~(d2r[:, 0] > 0)] = np.inf
                bounds.append(b)
            if nb:
                d = depth[ns:].reshape(nb, 8)
                uv = (lat[ns:] / depth[ns:]).reshape(nb, 8, 2)
                b = np.concatenate([-uv.min(axis=1), uv.max(axis=1)], axis=1)
                b[~(d > 1e-9).all(axis=1)] = np.inf
                bounds.append(b)
        b = bounds[0] if len(bounds) == 1 else np.concatenate(bounds)
        b = np.maximum.reduceat(b[self._order], self._starts, axis=0)
        # image-plane units -> pixel index bounds with one pixel of margin, clipped to the image
        px = b * self._px_scale + self._px_offset  # (G, 4): -col_lo, row_hi (from v_lo), col_hi, -row_lo
        px += _MARGIN_PIX
        box = np.empty_like(px)
        np.ceil(-px[:, 0::3], out=box[:, 0::2])      # col0, row0
        np.floor(px[:, 2:0:-1], out=box[:, 1::2])    # col1 - 1, row1 - 1
        box[:, 1::2] += 1
        box[np.isnan(box).any(axis=1)] = (0, self.cfg.width, 0, self.cfg.height)  # blown-up state: cast all
        np.clip(box, 0, self._px_clip, out=box)
        return box.astype(np.int64).tolist()

    def candidate_rays(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Sorted indices of the rays that may hit a geom (all others surely miss)."""
        if self._model is not model:
            self._prepare(model)
        if self._full:
            return np.arange(self.n_rays)
        if not len(self._geoms):
            return np.zeros(0, dtype=np.int64)
        mask = self._mask
        mask.fill(False)
        for c0, c1, r0, r1 in self._pixel_boxes(model, data):
            if r0 < r1 and c0 < c1:
                mask[r0:r1, c0:c1] = True
        return np.flatnonzero(mask)

    def _cast_rays(self, model, data, rays: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        if rays is None:
            n, dirs, flat = self.n_rays, self.dirs, self._flat_dirs
        else:
            n = len(rays)
            dirs = self.dirs[rays]
            flat = dirs.reshape(-1)
        self.last_n_cast = n
        if n == 0:
            self.last_n_hits = 0
            return np.zeros((0, 3)), np.zeros(0, dtype=np.int32)
        geomid, dist = self._geomid[:n], self._dist[:n]
        mujoco.mj_multiRay(model, data, self.origin, flat, self.geomgroup, 1, self.bodyexclude,
                           geomid, dist, None, n, self.cfg.max_depth)
        hit = geomid >= 0
        points = self.origin + dirs[hit] * dist[hit, None]
        self.last_n_hits = len(points)
        return points, geomid[hit].copy()

    def cast(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """All hits, in ray order: (K, 3) points and (K,) geom ids. Casts only the candidate rays."""
        return self._cast_rays(model, data, self.candidate_rays(model, data))

    def cast_all(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """The same as ``cast`` by brute force: every ray is cast."""
        if self._model is not model:
            self._prepare(model)
        return self._cast_rays(model, data, None)

    def capture(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> np.ndarray:
        points, _ = self.cast(model, data)
        return resample(points, self.n_points, rng, self.fallback)


def resample_index(k: int, n_points: int, rng: np.random.Generator) -> np.ndarray:
    """Which of ``k >= 1`` hits make an ``n_points`` cloud, in ray order: a random subset, or all of them plus
    random repeats when short. (n_points,) indices; what ``resample`` keeps (so labels of the hits can follow)."""
    if k >= n_points:
        return np.sort(rng.choice(k, size=n_points, replace=False))
    return np.sort(np.concatenate([np.arange(k), rng.integers(0, k, size=n_points - k)]))


def resample(points: np.ndarray, n_points: int, rng: np.random.Generator, fallback: np.ndarray) -> np.ndarray:
    """Exactly ``n_points`` rows: a random subset, or all points plus random repeats when short."""
    if len(points) == 0:
        return np.repeat(fallback[None, :], n_points, axis=0).astype(np.float32)
    return points[resample_index(len(points), n_points, rng)].astype(np.float32)


__all__ = ["BASE_POS", "CATCH_REGION", "CameraConfig", "DepthCamera", "camera_frame", "frame_region", "project",
           "ray_directions", "resample", "resample_index"]
