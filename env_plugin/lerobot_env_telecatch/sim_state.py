"""Readers of the simulation state (world frame, SI units). No side effects on the simulation."""
from __future__ import annotations

import mujoco
import numpy as np

from .scene import SceneIndex


def object_pos(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (3,)
    return data.qpos[idx.object_qpos: idx.object_qpos + 3].copy()


def object_quat(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (4,) w, x, y, z
    return data.qpos[idx.object_qpos + 3: idx.object_qpos + 7].copy()


def object_lin_vel(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (3,) world frame
    return data.qvel[idx.object_dof: idx.object_dof + 3].copy()


def object_ang_vel(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (3,) world frame
    local = data.qvel[idx.object_dof + 3: idx.object_dof + 6]  # free-joint angular velocity is local
    return data.xmat[idx.object_body].reshape(3, 3) @ local


def palm_pos(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (3,)
    return data.site_xpos[idx.palm_site].copy()


def fingertip_pos(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (5, 3)
    return data.site_xpos[idx.fingertip_sites].copy()


def fingertip_vel(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndex) -> tuple[np.ndarray, np.ndarray]:
    """Linear and angular velocity of each fingertip site, world frame: two (5, 3) arrays."""
    lin = np.empty((len(idx.fingertip_sites), 3))
    ang = np.empty_like(lin)
    res = np.empty(6)
    for i, site in enumerate(idx.fingertip_sites):
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, int(site), res, 0)
        ang[i], lin[i] = res[:3], res[3:]
    return lin, ang


def base_qpos(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (6,)
    return data.qpos[idx.base_qpos].copy()


def hand_qpos(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (J,)
    return data.qpos[idx.hand_qpos].copy()


def hand_qvel(data: mujoco.MjData, idx: SceneIndex) -> np.ndarray:  # (J,)
    return data.qvel[idx.hand_dof].copy()


def hand_actuator_force(data: mujoco.MjData) -> np.ndarray:  # (A,) finger actuators only
    from .scene import N_BASE

    return data.actuator_force[N_BASE:].copy()


def hand_actuator_vel(data: mujoco.MjData) -> np.ndarray:  # (A,)
    from .scene import N_BASE

    return data.actuator_velocity[N_BASE:].copy()


def contacts(data: mujoco.MjData, idx: SceneIndex) -> tuple[int, bool]:
    """(number of hand-object contacts, whether the object touches the floor)."""
    if data.ncon == 0:
        return 0, False
    g1, g2 = data.contact.geom1, data.contact.geom2  # (ncon,) each
    obj1, obj2 = idx.object_geom_mask[g1], idx.object_geom_mask[g2]
    other = np.where(obj1, g2, g1)[obj1 ^ obj2]   # the non-object geom of each object contact
    return int(idx.hand_geom_mask[other].sum()), bool((other == idx.floor_geom).any())


# contact classes of ``contact_codes``: a contact's code is the sum of its two geoms' codes
CODE_OBJECT, CODE_HAND, CODE_FLOOR = 1, 2, 8


def contact_codes(model: mujoco.MjModel, idx: SceneIndex) -> np.ndarray:
    """(ngeom,) int: 1 for object geoms, 2 for hand (and base) geoms, 8 for the floor, 0 otherwise."""
    codes = np.zeros(model.ngeom, dtype=np.int64)
    codes[idx.hand_geom_mask & ~idx.object_geom_mask] = CODE_HAND
    codes[idx.floor_geom] = CODE_FLOOR
    codes[idx.object_geom_mask] = CODE_OBJECT
    return codes


def contiguous_index(ids) -> slice | np.ndarray:
    """Index for entries ``ids`` of an array: a slice when they are consecutive (indexing gives a view,
    and a cached view costs nothing per use), else the ids (fancy indexing, a copy)."""
    ids = np.asarray(ids, dtype=np.int64)
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids
