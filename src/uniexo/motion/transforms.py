"""Rotation helpers on numpy arrays, MuJoCo quaternion order (w, x, y, z), built on scipy.

scipy's `Rotation` uses (x, y, z, w); every function here takes and returns w-first so the rest
of the project never has to think about the order.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# Source y-up (BVH, most SMPL exports: x left/right, y up, z forward) to the project's z-up:
# x_w = x, y_w = -z, z_w = y is a proper rotation (+90 deg about x).
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.asarray(q)[..., [1, 2, 3, 0]]


def xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    return np.asarray(q)[..., [3, 0, 1, 2]]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    return Rotation.from_quat(wxyz_to_xyzw(q.reshape(-1, 4))).as_matrix().reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrices to unit quaternions with a non-negative w (a canonical sign)."""
    m = np.asarray(m, dtype=np.float64)
    q = xyzw_to_wxyz(Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat())
    q = q * np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(m.shape[:-2] + (4,))


def euler_to_matrix(order: str, angles_rad: np.ndarray) -> np.ndarray:
    """Intrinsic rotations in the given axis order (BVH channel order, e.g. "ZYX"), (..., 3) -> (..., 3, 3)."""
    a = np.asarray(angles_rad, dtype=np.float64)
    return Rotation.from_euler(order.upper(), a.reshape(-1, 3)).as_matrix().reshape(a.shape[:-1] + (3, 3))


def continuous_quats(q: np.ndarray) -> np.ndarray:
    """Flip signs along time so consecutive quaternions lie in the same hemisphere."""
    q = np.array(q, dtype=np.float64, copy=True)
    for t in range(1, len(q)):
        if np.dot(q[t], q[t - 1]) < 0:
            q[t] = -q[t]
    return q


def angular_velocity_world(quats: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity of a quaternion trajectory by central differences, (T, 4) -> (T, 3)."""
    r = Rotation.from_quat(wxyz_to_xyzw(quats))
    T = len(quats)
    if T < 2:
        return np.zeros((T, 3))
    # R_{t+1} = exp(w dt) R_t  ->  w = log(R_{t+1} R_t^-1) / dt, in the world frame.
    fwd = (r[1:] * r[:-1].inv()).as_rotvec() / dt  # (T-1, 3), velocity between t and t+1
    w = np.empty((T, 3))
    w[0], w[-1] = fwd[0], fwd[-1]
    if T > 2:
        w[1:-1] = 0.5 * (fwd[1:] + fwd[:-1])
    return w


def heading_angle(forward: np.ndarray) -> np.ndarray:
    """Yaw (rad) of forward vectors projected on the ground plane, (..., 3) -> (...)."""
    f = np.asarray(forward)
    return np.arctan2(f[..., 1], f[..., 0])


def rotz(angle: float | np.ndarray) -> np.ndarray:
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1], m[..., 2, 2] = c, -s, s, c, 1.0
    return m


def normalize(v: np.ndarray, axis: int = -1, eps: float = 1e-12) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.maximum(np.linalg.norm(v, axis=axis, keepdims=True), eps)


def frame_from_left_up(left: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Right-handed frames (columns forward, left, up) from a lateral axis and an approximate up axis.

    `left` is kept exactly; `up` is orthogonalised against it. Shapes (..., 3) -> (..., 3, 3).
    """
    y = normalize(left)
    z = normalize(up - np.sum(up * y, axis=-1, keepdims=True) * y)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)
