"""Hip flexion from the pelvis and thigh IMUs, and the inverse (IMU streams from hip angles).

Units are mounted with their frames on the segment axes (x forward, y left, z up when standing);
flexion is rotation of the thigh relative to the pelvis about the pelvis' right axis
(-y: the knee moves forward). Angle: the twist of q_rel = conj(q_pelvis) * q_thigh about that
axis; velocity: the relative angular rate R(q_rel) w_thigh - w_pelvis (body-frame gyros)
projected on the axis, which for a hinge equals d(angle)/dt without differentiating noise.
Quaternions are (w, x, y, z); numpy only (the Pi runtime has no scipy).
"""

from __future__ import annotations

import math

import numpy as np

FLEXION_AXIS = np.array([0.0, -1.0, 0.0])


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qconj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def qrotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by unit quaternions q (..., 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=np.float64)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * np.asarray(axis, dtype=np.float64)], axis=-1)


def hip_kinematics(
    q_pelvis: np.ndarray,
    q_thigh: np.ndarray,
    w_pelvis: np.ndarray,
    w_thigh: np.ndarray,
    axis: np.ndarray = FLEXION_AXIS,
) -> tuple[np.ndarray, np.ndarray]:
    """Flexion angle (rad) and velocity (rad/s) of each thigh (..., 4)/(..., 3) inputs, broadcast."""
    q_rel = qmul(qconj(q_pelvis), q_thigh)
    q_rel = q_rel / np.linalg.norm(q_rel, axis=-1, keepdims=True)
    twist = q_rel[..., 1:] @ axis
    angle = 2.0 * np.arctan2(twist, q_rel[..., 0])
    angle = (angle + np.pi) % (2.0 * np.pi) - np.pi
    w_rel = qrotate(q_rel, w_thigh) - w_pelvis
    return angle, w_rel @ axis


def synthesize_imu_streams(
    hip_angle: np.ndarray,
    hip_vel: np.ndarray,
    dt: float,
    *,
    yaw_rate: float = 0.2,
    pelvis_pitch_amp: float = 0.05,
    pelvis_pitch_hz: float = 1.0,
    axis: np.ndarray = FLEXION_AXIS,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Pelvis and thigh orientations and body-frame gyros that carry given hip kinematics.

    The pelvis turns at `yaw_rate` and pitches sinusoidally, so only the *relative* orientation
    holds the hip angle (as on a person); gyros are analytic, so `hip_kinematics` recovers
    hip_angle and hip_vel exactly up to float rounding. hip_* are (T, 2) in (l, r) order.
    Returns {"pelvis": (quat, gyro), "thigh_l": ..., "thigh_r": ...}.
    """
    T = hip_angle.shape[0]
    t = np.arange(T) * dt
    psi, dpsi = yaw_rate * t, np.full(T, yaw_rate)
    w0 = 2 * np.pi * pelvis_pitch_hz
    phi, dphi = pelvis_pitch_amp * np.sin(w0 * t), pelvis_pitch_amp * w0 * np.cos(w0 * t)
    ez, ey = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    q_yaw, q_pitch = axis_angle(ez, psi), axis_angle(ey, phi)
    q_p = qmul(q_yaw, q_pitch)
    # body rate of yaw(psi) * pitch(phi): R_pitch^T (dpsi e_z) + dphi e_y
    w_p = qrotate(qconj(q_pitch), dpsi[:, None] * ez) + dphi[:, None] * ey
    out = {"pelvis": (q_p, w_p)}
    for j, leg in enumerate(("l", "r")):
        q_f = axis_angle(axis, hip_angle[:, j])
        q_t = qmul(q_p, q_f)
        w_t = qrotate(qconj(q_f), w_p) + hip_vel[:, j : j + 1] * axis
        out[f"thigh_{leg}"] = (q_t, w_t)
    return out


def hip_kinematics_tick(q_pelvis, q_thighs, w_pelvis, w_thighs, axis=FLEXION_AXIS) -> tuple[list[float], list[float]]:
    """`hip_kinematics` for one tick in plain float arithmetic (numpy's per-call overhead dominates
    at this size): pelvis (4,), (3,) and a sequence of thighs; returns angle and velocity lists."""
    pw, px, py, pz = (float(v) for v in q_pelvis)
    ax, ay, az = (float(v) for v in axis)
    wpx, wpy, wpz = (float(v) for v in w_pelvis)
    angles, vels = [], []
    for qt, wt in zip(q_thighs, w_thighs):
        tw, tx, ty, tz = (float(v) for v in qt)
        # q_rel = conj(q_pelvis) * q_thigh
        rw = pw * tw + px * tx + py * ty + pz * tz
        rx = pw * tx - px * tw - py * tz + pz * ty
        ry = pw * ty + px * tz - py * tw - pz * tx
        rz = pw * tz - px * ty + py * tx - pz * tw
        n = math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
        rw, rx, ry, rz = rw / n, rx / n, ry / n, rz / n
        a = 2.0 * math.atan2(rx * ax + ry * ay + rz * az, rw)
        angles.append((a + math.pi) % (2.0 * math.pi) - math.pi)
        # R(q_rel) w_thigh, as v + w t + u x t with t = 2 u x v
        vx, vy, vz = (float(v) for v in wt)
        t1, t2, t3 = 2.0 * (ry * vz - rz * vy), 2.0 * (rz * vx - rx * vz), 2.0 * (rx * vy - ry * vx)
        ox = vx + rw * t1 + (ry * t3 - rz * t2) - wpx
        oy = vy + rw * t2 + (rz * t1 - rx * t3) - wpy
        oz = vz + rw * t3 + (rx * t2 - ry * t1) - wpz
        vels.append(ox * ax + oy * ay + oz * az)
    return angles, vels
