"""Quaternion helpers, (w, x, y, z) convention (MuJoCo's), numpy in and out."""
from __future__ import annotations

import numpy as np


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b, (4,) each."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """(w, x, y, z) -> roll, pitch, yaw (rad), intrinsic z-y-x (aerospace) convention."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def rpy_to_quat(rpy: np.ndarray) -> np.ndarray:
    r, p, y = np.asarray(rpy, dtype=np.float64) / 2.0
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def rotation_vector(dq: np.ndarray) -> np.ndarray:
    """The rotation of a unit quaternion as axis * angle (3,), the shorter way round."""
    dq = -dq if dq[0] < 0 else dq
    angle = 2.0 * np.arctan2(np.linalg.norm(dq[1:]), dq[0])
    return dq[1:] / (np.linalg.norm(dq[1:]) + 1e-12) * angle
