"""Per-episode domain randomisation and launch sampling: pure functions of a numpy Generator."""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .config import LaunchConfig, RandomizationConfig
from .scene import SceneIndex

GRAVITY = 9.81
LANDING_CLEARANCE = 0.04  # the launch aims the object's centre at this height above the palm (m)


@dataclass(frozen=True)
class Launch:
    pos: np.ndarray        # (3,) start position of the object centre, world (m)
    quat: np.ndarray       # (4,) start orientation (w, x, y, z)
    lin_vel: np.ndarray    # (3,) m/s, world
    ang_vel: np.ndarray    # (3,) rad/s, world
    landing: np.ndarray    # (3,) where the ballistic path crosses the landing height


def random_quat(rng: np.random.Generator) -> np.ndarray:
    """Uniformly distributed unit quaternion (Shoemake)."""
    u1, u2, u3 = rng.random(3)
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    q = np.array([a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2),
                  b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)])
    return q if q[0] >= 0 else -q


def sample_launch(rng: np.random.Generator, palm_pos: np.ndarray, cfg: LaunchConfig) -> Launch:
    """Sample a launch whose ballistic landing point lies in an annulus around the palm."""
    radius = rng.uniform(*cfg.landing_radius)
    angle = rng.uniform(0, 2 * np.pi)
    landing = palm_pos + np.array([radius * np.cos(angle), radius * np.sin(angle), LANDING_CLEARANCE])
    height = rng.uniform(*cfg.height)
    fall_time = np.sqrt(2 * max(height - LANDING_CLEARANCE, 1e-3) / GRAVITY)
    if cfg.mode == "drop":
        direction = np.zeros(2)
        speed = 0.0
    elif cfg.mode == "throw_x":
        direction = np.array([rng.choice([-1.0, 1.0]), 0.0])
        speed = rng.uniform(*cfg.speed)
    else:
        theta = rng.uniform(0, 2 * np.pi)
        direction = np.array([np.cos(theta), np.sin(theta)])
        speed = rng.uniform(*cfg.speed)
    horizontal_vel = speed * direction
    start = landing.copy()
    start[:2] -= horizontal_vel * fall_time
    start[2] = palm_pos[2] + height
    start += rng.uniform(-cfg.position_noise, cfg.position_noise, size=3)
    lin_vel = np.array([horizontal_vel[0], horizontal_vel[1], 0.0])
    ang_vel = rng.uniform(-cfg.spin, cfg.spin, size=3)
    return Launch(pos=start, quat=random_quat(rng), lin_vel=lin_vel, ang_vel=ang_vel, landing=landing)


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
    return EpisodeParams(
        object_mass_scale=rng.uniform(*cfg.object_mass_scale),
        hand_mass_scale=rng.uniform(*cfg.hand_mass_scale),
        friction_scale=rng.uniform(*cfg.friction_scale),
        object_scale=rng.uniform(*cfg.object_scale),
    )


def apply_episode_params(model: mujoco.MjModel, nominal: NominalParams, idx: SceneIndex, p: EpisodeParams) -> None:
    """Write the randomised physical parameters into ``model`` (always from the nominal copy)."""
    model.body_mass[:] = nominal.body_mass
    model.body_inertia[:] = nominal.body_inertia
    model.geom_friction[:] = nominal.geom_friction
    model.geom_size[:] = nominal.geom_size
    model.geom_pos[:] = nominal.geom_pos
    model.geom_rbound[:] = nominal.geom_rbound
    model.geom_aabb[:] = nominal.geom_aabb
    model.body_ipos[:] = nominal.body_ipos
    s = p.object_scale
    b = idx.object_body
    bvh = slice(model.body_bvhadr[b], model.body_bvhadr[b] + model.body_bvhnum[b])
    model.bvh_aabb[bvh] = nominal.bvh_aabb[bvh]  # only the object's boxes are ever rescaled
    og = idx.object_geoms
    primitive = og[model.geom_type[og] != mujoco.mjtGeom.mjGEOM_MESH]
    if len(primitive) == len(og):  # meshes cannot be rescaled in place: keep their nominal size
        model.geom_size[og] *= s
        model.geom_pos[og] *= s
        model.geom_rbound[og] *= s
        model.geom_aabb[og] *= s
        model.body_ipos[b] *= s
        model.bvh_aabb[bvh] *= s  # the collision pre-filter's boxes must grow with the object
    else:
        s = 1.0
    model.body_mass[b] *= p.object_mass_scale * s ** 3
    model.body_inertia[b] *= p.object_mass_scale * s ** 5
    hand = idx.hand_bodies
    model.body_mass[hand] *= p.hand_mass_scale
    model.body_inertia[hand] *= p.hand_mass_scale
    touched = np.concatenate([og, np.flatnonzero(idx.hand_geom_mask)])
    model.geom_friction[touched, 0] *= p.friction_scale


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
