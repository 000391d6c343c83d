"""Per-episode domain randomisation and launch sampling: pure functions of a numpy Generator."""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from .config import LaunchConfig, RandomizationConfig
from .scene import SceneIndex
from .sim_state import contiguous_index

GRAVITY = 9.81
LANDING_CLEARANCE = 0.04  # the launch aims the object's centre at this height above the palm (m)


@dataclass(frozen=True)
class Launch:
    pos: np.ndarray        # (3,) start position of the object centre, world (m)
    quat: np.ndarray       # (4,) start orientation (w, x, y, z)
    lin_vel: np.ndarray    # (3,) m/s, world
    ang_vel: np.ndarray    # (3,) rad/s, world
    landing: np.ndarray    # (3,) where the ballistic path crosses the landing height


def _quat_from_uniforms(u1: float, u2: float, u3: float) -> np.ndarray:
    """A uniformly distributed unit quaternion (w, x, y, z), w >= 0, from three uniforms in [0, 1) (Shoemake)."""
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    q = np.array([a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2),
                  b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)])
    return q if q[0] >= 0 else -q


def _uniform(u: float, low: float, high: float) -> float:
    """``Generator.uniform(low, high)`` from the draw ``u`` of ``Generator.random()``: numpy computes
    low + (high - low) * u, the same two IEEE operations (tests/test_randomization.py checks the values
    bit for bit against numpy's own calls)."""
    return low + (high - low) * u


def sample_launch(rng: np.random.Generator, palm_pos: np.ndarray, cfg: LaunchConfig) -> Launch:
    """Sample a launch whose ballistic landing point lies in an annulus around the palm.

    The draws come in a fixed order: radius, angle, height, direction and speed, position noise, spin,
    orientation. Runs of uniform doubles are taken in one ``random(n)`` call each (the same stream as one
    call per draw, ~15 us less per reset): all 12-14 draws at once in the drop and throw modes; around
    ``throw_x``'s integer draw (its direction) in three runs. The 3-vectors are worked out as Python floats
    (the same float operations as numpy's, fewer calls)."""
    px, py, pz = np.asarray(palm_pos, dtype=float).tolist()
    if cfg.mode == "throw_x":  # radius, angle, height | direction (an integer draw) | speed, then the rest
        u = rng.random(3).tolist()
        sign = rng.choice([-1.0, 1.0])
        u += rng.random(10).tolist()
    else:
        u = rng.random(14 if cfg.mode == "throw" else 12).tolist()
    radius = _uniform(u[0], *cfg.landing_radius)
    angle = _uniform(u[1], 0, 2 * np.pi)
    landing = [px + radius * np.cos(angle), py + radius * np.sin(angle), pz + LANDING_CLEARANCE]
    height = _uniform(u[2], *cfg.height)
    fall_time = math.sqrt(2 * max(height - LANDING_CLEARANCE, 1e-3) / GRAVITY)
    if cfg.mode == "drop":
        vx = vy = 0.0
    elif cfg.mode == "throw_x":
        speed = _uniform(u.pop(3), *cfg.speed)
        vx, vy = speed * sign, speed * 0.0
    else:
        theta = _uniform(u.pop(3), 0, 2 * np.pi)
        speed = _uniform(u.pop(3), *cfg.speed)
        vx, vy = speed * np.cos(theta), speed * np.sin(theta)  # horizontal launch velocity
    noise = [_uniform(x, -cfg.position_noise, cfg.position_noise) for x in u[3:6]]
    start = [landing[0] - vx * fall_time + noise[0], landing[1] - vy * fall_time + noise[1], pz + height + noise[2]]
    ang_vel = np.array([_uniform(x, -cfg.spin, cfg.spin) for x in u[6:9]])
    return Launch(pos=np.array(start, dtype=float), quat=_quat_from_uniforms(*u[9:12]),
                  lin_vel=np.array([vx, vy, 0.0], dtype=float), ang_vel=ang_vel, landing=np.array(landing, dtype=float))


@dataclass
class NominalParams:
    """Copies of the model fields that randomisation rescales, taken once after compiling."""

    body_mass: np.ndarray
    body_inertia: np.ndarray
    geom_friction: np.ndarray
    geom_size: np.ndarray
    geom_pos: np.ndarray
    geom_rbound: np.ndarray
    geom_aabb: np.ndarray
    body_ipos: np.ndarray
    bvh_aabb: np.ndarray

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "NominalParams":
        return cls(model.body_mass.copy(), model.body_inertia.copy(), model.geom_friction.copy(),
                   model.geom_size.copy(), model.geom_pos.copy(), model.geom_rbound.copy(),
                   model.geom_aabb.copy(), model.body_ipos.copy(), model.bvh_aabb.copy())


@dataclass(frozen=True)
class EpisodeParams:
    object_mass_scale: float = 1.0
    hand_mass_scale: float = 1.0
    friction_scale: float = 1.0
    object_scale: float = 1.0


def sample_episode_params(rng: np.random.Generator, cfg: RandomizationConfig) -> EpisodeParams:
    if not cfg.enabled:
        return EpisodeParams()
    u = rng.random(4).tolist()  # one call; the values of four ``rng.uniform`` calls in this order
    return EpisodeParams(
        object_mass_scale=_uniform(u[0], *cfg.object_mass_scale),
        hand_mass_scale=_uniform(u[1], *cfg.hand_mass_scale),
        friction_scale=_uniform(u[2], *cfg.friction_scale),
        object_scale=_uniform(u[3], *cfg.object_scale),
    )


def apply_episode_params(model: mujoco.MjModel, nominal: NominalParams, idx: SceneIndex, p: EpisodeParams) -> None:
    """Write the randomised physical parameters into ``model`` (always from the nominal copy)."""
    EpisodeParamWriter(model, nominal, idx).apply(p)


class EpisodeParamWriter:
    """``apply_episode_params`` for one model, with its arrays and the randomised rows looked up once
    (a model's arrays never move), for the env's reset. Every randomised field is first restored
    from the nominal copy, then its object / hand rows are rescaled."""

    RESTORED = ("body_mass", "body_inertia", "geom_friction", "geom_size", "geom_pos", "geom_rbound", "geom_aabb",
                "body_ipos")
    OBJECT_GEOM_FIELDS = ("geom_size", "geom_pos", "geom_rbound", "geom_aabb")  # rescaled with the object

    def __init__(self, model: mujoco.MjModel, nominal: NominalParams, idx: SceneIndex):
        self._restore = [(getattr(model, f), getattr(nominal, f)) for f in self.RESTORED]  # (model view, nominal)
        b = idx.object_body
        bvh = slice(int(model.body_bvhadr[b]), int(model.body_bvhadr[b] + model.body_bvhnum[b]))
        self._object_bvh, self._object_bvh_nominal = model.bvh_aabb[bvh], nominal.bvh_aabb[bvh]  # views
        og = idx.object_geoms
        # meshes cannot be rescaled in place: an object with one keeps its nominal size
        self._rescalable = bool(np.all(model.geom_type[og] != mujoco.mjtGeom.mjGEOM_MESH))
        object_rows = contiguous_index(og)
        self._object_geom_rows = [(getattr(model, f), object_rows) for f in self.OBJECT_GEOM_FIELDS]
        self._object_body = b
        self._body_mass, self._body_inertia, self._body_ipos = model.body_mass, model.body_inertia, model.body_ipos
        self._hand_bodies = contiguous_index(idx.hand_bodies)
        self._sliding_friction = model.geom_friction[:, 0]  # a view
        self._touched_geoms = np.concatenate([og, np.flatnonzero(idx.hand_geom_mask)])  # object + hand

    def apply(self, p: EpisodeParams) -> None:
        for field, nominal in self._restore:
            field[:] = nominal
        self._object_bvh[:] = self._object_bvh_nominal  # only the object's boxes are ever rescaled
        b = self._object_body
        s = p.object_scale
        if self._rescalable:
            for field, rows in self._object_geom_rows:
                field[rows] *= s
            self._body_ipos[b] *= s
            self._object_bvh *= s  # the collision pre-filter's boxes must grow with the object
        else:
            s = 1.0
        self._body_mass[b] *= p.object_mass_scale * s ** 3
        self._body_inertia[b] *= p.object_mass_scale * s ** 5
        hand = self._hand_bodies
        self._body_mass[hand] *= p.hand_mass_scale
        self._body_inertia[hand] *= p.hand_mass_scale
        self._sliding_friction[self._touched_geoms] *= p.friction_scale


def refresh_derived_constants(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Recompute what MuJoCo derives from masses at compile time (``mj_setConst``, ~0.1 ms).

    Without it a rescaled object falls at g * nominal_mass / mass (measured: 5.3 m/s^2 for a ball
    at 1.8x its mass), because derived per-body constants keep their compile-time values.
    """
    mujoco.mj_setConst(model, data)


def noisy_joint_positions(rng: np.random.Generator, nominal: np.ndarray, low: np.ndarray, high: np.ndarray,
                          noise: float) -> np.ndarray:
    """The paper's dofPosRandom: uniform +-noise (rad) around the nominal pose, clipped to the ranges."""
    return np.clip(nominal + rng.uniform(-noise, noise, size=nominal.shape), low, high)
