"""Forward kinematics of MyoLeg and the kinematic helpers that motion stages share.

Positions of the tracked bodies are always recomputed from the joint configuration here, so
body-position and joint-angle references agree (paper Sec. II-B).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from uniexo.model.myoleg import (
    FORWARD_IN_ROOT,
    JOINT_NAMES,
    TRACKED_BODIES,
    body_indices,
    joint_qpos_indices,
    myoleg_model,
)
from uniexo.motion.schema import MotionClip
from uniexo.motion.skeleton import SMPL_INDEX
from uniexo.motion.transforms import quat_to_matrix

SIDES = ("l", "r")  # suffixes of MyoLeg's left and right bodies and joints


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


def myoleg_qpos(root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray, model=None) -> np.ndarray:
    """Full MyoLeg qpos (T, nq) of a (root pose, 28 joints) trajectory; other coordinates at qpos0."""
    model = model or myoleg_model()
    qpos = np.tile(model.qpos0, (np.shape(root_pos)[0], 1))
    qpos[:, 0:3], qpos[:, 3:7] = root_pos, root_quat
    qpos[:, joint_qpos_indices(model, JOINT_NAMES)] = q
    return qpos


def fk_trajectory(model, qpos: np.ndarray, bodies=None) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, B, 3) and rotation matrices (T, B, 3, 3) of `bodies` (ids; all by default)
    for each row of `qpos` (T, nq).

    The one per-frame forward-kinematics loop of the motion code (retargeting, quality, stitching,
    the synthetic reference): `mj_kinematics` only, no velocities or contacts.
    """
    import mujoco  # lazy: mujoco is slow; the retarget section config imports this package

    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must be (T, {model.nq}), got {qpos.shape}")
    ids = np.arange(model.nbody) if bodies is None else np.asarray(bodies, dtype=np.int64).reshape(-1)
    data = mujoco.MjData(model)
    T = qpos.shape[0]
    xpos = np.empty((T, len(ids), 3))
    xmat = np.empty((T, len(ids), 9))
    for t in range(T):
        data.qpos[:] = qpos[t]
        mujoco.mj_kinematics(model, data)
        xpos[t] = data.xpos[ids]
        xmat[t] = data.xmat[ids]
    return xpos, xmat.reshape(T, len(ids), 3, 3)


def rot6d(mat: np.ndarray) -> np.ndarray:
    """6D orientation of (..., 3, 3) rotation matrices: the first two columns, (R00, R10, R20, R01, R11,
    R21), as `uniexo.envs.frames.rot6d` and the observation layout define it."""
    return np.concatenate((mat[..., :, 0], mat[..., :, 1]), axis=-1)


def geom_frames(model, geoms: np.ndarray, body_pos: np.ndarray, body_mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (..., n, 3) and rotations (..., n, 3, 3) of `geoms` from the frames of their
    bodies (..., n, 3) / (..., n, 3, 3), i.e. from `fk_trajectory(model, qpos, model.geom_bodyid[geoms])`."""
    geoms = np.asarray(geoms, dtype=np.int64)
    local = quat_to_matrix(model.geom_quat[geoms])  # (n, 3, 3) geom in its body
    pos = body_pos + np.einsum("...nij,nj->...ni", body_mat, model.geom_pos[geoms])
    return pos, np.einsum("...nij,njk->...nik", body_mat, local)


def lowest_geom_points(model, geoms: np.ndarray, geom_pos: np.ndarray, geom_mat: np.ndarray) -> np.ndarray:
    """World points (..., n, 3) of lowest z on sphere, capsule or box-like geoms, from their world
    positions (..., n, 3) and rotations (..., n, 3, 3) or (..., n, 9) row-major."""
    geoms = np.asarray(geoms, dtype=np.int64)
    p = np.array(geom_pos, dtype=np.float64, copy=True)
    R = np.asarray(geom_mat, dtype=np.float64).reshape(p.shape[:-1] + (3, 3))
    size, typ = model.geom_size[geoms], model.geom_type[geoms]
    cap, box = typ == 3, (typ != 2) & (typ != 3)  # other types as boxes (as `lowest_geom_z`)
    if cap.any():  # the lower end of the segment, then the radius
        axis = R[..., 2][..., cap, :] * size[cap, 1:2]  # each capsule's world z axis times its half-length
        p[..., cap, :] -= np.sign(axis[..., 2:3]) * axis
    if box.any():  # the corner against the z axis
        Rb = R[..., box, :, :]
        p[..., box, :] += np.einsum("...nij,...nj->...ni", Rb, -np.sign(Rb[..., 2, :]) * size[box])
    p[..., ~box, 2] -= size[~box, 0]
    return p


def lowest_geom_z(model, data, geom_ids) -> float:
    """Lowest world z over sphere/capsule/box geoms of one MjData state."""
    z = np.inf
    for g in geom_ids:
        c, R, s, typ = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3), model.geom_size[g], model.geom_type[g]
        if typ == 2:
            low = c[2] - s[0]
        elif typ == 3:
            low = c[2] - abs(R[2, 2]) * s[1] - s[0]
        else:
            low = c[2] - np.abs(R[2]) @ s
        z = min(z, low)
    return float(z)


def segment_angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between vectors along the last axis."""
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.arccos(np.clip(cos, -1.0, 1.0))


def body_frames(
    root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray, bodies: tuple[str, ...] = TRACKED_BODIES
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, len(bodies), 3) and 6D orientations (T, len(bodies), 6) of `bodies` for each
    frame of (root pose, 28 joints)."""
    model = myoleg_model()
    xpos, xmat = fk_trajectory(model, myoleg_qpos(root_pos, root_quat, q, model), body_indices(model, bodies))
    return xpos, rot6d(xmat)


def forward_kinematics(
    root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray, bodies: tuple[str, ...] = TRACKED_BODIES
) -> np.ndarray:
    """World positions (T, len(bodies), 3) of `bodies` for each frame of (root pose, 28 joints)."""
    return body_frames(root_pos, root_quat, q, bodies)[0]


def complete_motion(
    clip_id: str, skill: np.ndarray, root_pos: np.ndarray, root_quat: np.ndarray, q: np.ndarray, fps: float = 100.0
):
    """A MotionClip from a configuration trajectory: FK positions and orientations, finite-difference
    velocities. The one place reference orientations are computed (the env only loads them)."""
    dt = 1.0 / fps
    body_pos, body_rot6d = body_frames(root_pos, root_quat, q)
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
        body_rot6d=body_rot6d,
    )


def smpl_heading(joints: np.ndarray) -> np.ndarray:
    """Facing yaw (rad) per frame of SMPL-layout joints: forward = (left hip - right hip) x up."""
    left = joints[:, SMPL_INDEX["left_hip"]] - joints[:, SMPL_INDEX["right_hip"]]
    fwd = np.cross(left, np.array([0.0, 0.0, 1.0]))
    return np.arctan2(fwd[:, 1], fwd[:, 0])


def net_heading_change(yaw: np.ndarray) -> float:
    """Net change of an angle sequence (rad), unwrapped."""
    return float(np.unwrap(yaw)[-1] - np.unwrap(yaw)[0]) if len(yaw) else 0.0
