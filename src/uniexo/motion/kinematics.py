"""Forward kinematics of MyoLeg and the kinematic helpers that motion stages share.

Positions of the tracked bodies are always recomputed from the joint configuration here, so
body-position and joint-angle references agree (paper Sec. II-B).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from uniexo.model.myoleg import FORWARD_IN_ROOT, JOINT_NAMES, TRACKED_BODIES, body_indices, joint_qpos_indices, myoleg_model


def wxyz_to_rotation(quat_wxyz: np.ndarray) -> Rotation:
    q = np.asarray(quat_wxyz, dtype=np.float64)
    return Rotation.from_quat(q[..., [1, 2, 3, 0]])


def rotation_to_wxyz(rot: Rotation) -> np.ndarray:
    q = rot.as_quat()
    q = q[..., [3, 0, 1, 2]]
    # A continuous sign convention (w >= 0 not enforced, but no flips between frames).
    if q.ndim == 2 and len(q) > 1:
        flips = np.cumsum(np.r_[0, (np.sum(q[1:] * q[:-1], axis=1) < 0)]) % 2 == 1
        q[flips] *= -1
    return q


def yaw_rotation(yaw: float | np.ndarray) -> Rotation:
    yaw = np.asarray(yaw, dtype=np.float64)
    return Rotation.from_euler("z", yaw[..., None] if yaw.ndim else float(yaw))


def model_heading(root_quat_wxyz: np.ndarray) -> np.ndarray:
    """Yaw angle (rad, world z) of the direction the MyoLeg model faces, per frame."""
    fwd = wxyz_to_rotation(root_quat_wxyz).apply(FORWARD_IN_ROOT)
    return np.arctan2(fwd[..., 1], fwd[..., 0])


def finite_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """Central differences in time (axis 0), one-sided at the ends."""
    if x.shape[0] < 2:
        return np.zeros_like(x)
    return np.gradient(x, dt, axis=0)


def angular_velocity_world(root_quat_wxyz: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity (rad/s) from a quaternion sequence."""
    T = root_quat_wxyz.shape[0]
    if T < 2:
        return np.zeros((T, 3))
    rot = wxyz_to_rotation(root_quat_wxyz)
    # Rotation vector of R[t+1] R[t]^-1 is the world-frame increment.
    inc = (rot[1:] * rot[:-1].inv()).as_rotvec() / dt
    w = np.empty((T, 3))
    w[1:-1] = 0.5 * (inc[1:] + inc[:-1])
    w[0], w[-1] = inc[0], inc[-1]
    return w


def forward_kinematics(root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray, bodies: tuple[str, ...] = TRACKED_BODIES) -> np.ndarray:
    """World positions (T, len(bodies), 3) of `bodies` for each frame of (root pose, 28 joints)."""
    import mujoco

    model = myoleg_model()
    data = mujoco.MjData(model)
    qadr = joint_qpos_indices(model, JOINT_NAMES)
    bid = body_indices(model, bodies)
    T = root_pos.shape[0]
    out = np.empty((T, len(bodies), 3))
    for t in range(T):
        data.qpos[0:3] = root_pos[t]
        data.qpos[3:7] = root_quat[t]
        data.qpos[qadr] = q[t]
        mujoco.mj_kinematics(model, data)
        out[t] = data.xpos[bid]
    return out


def complete_motion(clip_id: str, skill: np.ndarray, root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray, fps: float = 100.0):
    """A MotionClip from a configuration trajectory: FK positions and finite-difference velocities."""
    from uniexo.motion.schema import MotionClip

    dt = 1.0 / fps
    body_pos = forward_kinematics(root_pos, root_quat, q)
    T = root_pos.shape[0]
    return MotionClip(
        clip_id=clip_id,
        skill=np.asarray(skill, dtype=object),
        time=np.arange(T) * dt,
        root_pos=root_pos,
        root_quat=root_quat,
        root_linvel=finite_difference(root_pos, dt),
        root_angvel=angular_velocity_world(root_quat, dt),
        q=q,
        qd=finite_difference(q, dt),
        body_pos=body_pos,
        body_vel=finite_difference(body_pos, dt),
    )


def smpl_heading(joints: np.ndarray) -> np.ndarray:
    """Facing yaw (rad) per frame of SMPL-layout joints: forward = (left hip - right hip) x up."""
    from uniexo.motion.skeleton import SMPL_INDEX

    left = joints[:, SMPL_INDEX["left_hip"]] - joints[:, SMPL_INDEX["right_hip"]]
    fwd = np.cross(left, np.array([0.0, 0.0, 1.0]))
    return np.arctan2(fwd[:, 1], fwd[:, 0])


def net_heading_change(yaw: np.ndarray) -> float:
    """Net change of an angle sequence (rad), unwrapped."""
    return float(np.unwrap(yaw)[-1] - np.unwrap(yaw)[0]) if len(yaw) else 0.0
