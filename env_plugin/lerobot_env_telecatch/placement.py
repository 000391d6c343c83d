"""Placing the object: writing its free joint's state (position, orientation, world-frame velocities)."""
from __future__ import annotations

import math

import mujoco
import numpy as np

from .scene import SceneIndex


def place_object(model: mujoco.MjModel, data: mujoco.MjData, idx: SceneIndex, pos, quat, lin_vel, ang_vel,
                 positions_only: bool = False) -> None:
    """Set the object's free joint ((3,) position, (4,) w-x-y-z quaternion, normalised here, (3,) linear and
    (3,) angular velocity in the world frame) and recompute derived quantities: all of them
    (``mj_forward``), or with ``positions_only`` the poses (``mj_kinematics``: bodies, sites, geoms) and
    cameras / lights, what a reset's observation, cloud and frame read. The next ``mj_step`` starts with
    its own ``mj_forward`` from the state alone (its solver's warm start, ``qacc_warmstart``, is only
    written by a step), so the trajectory is the same bit for bit (tests/test_randomization_draws.py),
    ~20 us cheaper per reset."""
    q, v = idx.object_qpos, idx.object_dof
    data.qpos[q: q + 3] = pos
    data.qpos[q + 3: q + 7] = _normalized(quat)
    data.qvel[v: v + 3] = lin_vel
    rot = free_body_rotation(data.qpos[q + 3: q + 7])
    data.qvel[v + 3: v + 6] = rot.T @ np.asarray(ang_vel)  # the free joint's angular velocity is local
    if positions_only:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
    else:
        mujoco.mj_forward(model, data)


def free_body_rotation(qpos_quat: np.ndarray) -> np.ndarray:
    """(3, 3) world rotation of a free body from its joint's qpos quaternion: what ``mj_kinematics``
    writes to ``xmat`` (it normalises a copy, then converts), without the full pass (~8 us per reset)."""
    quat = np.array(qpos_quat, dtype=np.float64)
    mujoco.mju_normalize4(quat)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, quat)
    return rot.reshape(3, 3)


def _normalized(quat) -> np.ndarray:
    """``np.asarray(quat) / np.linalg.norm(quat)``; for float64 the norm's own sqrt(q . q)."""
    q = np.asarray(quat)
    if q.dtype != np.float64:
        return q / np.linalg.norm(q)
    return q / math.sqrt(q.dot(q))
