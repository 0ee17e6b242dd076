"""Batched frame math for the imitation task (torch, quaternions w-first).

The root frame of the observations is a yaw-only (heading) frame, so its rotation is a planar
(cos, sin) pair: rotating K vectors into it is 4 multiply-adds with broadcasting, cheaper than
general quaternion ops and free of per-env Python.
"""

from __future__ import annotations

import torch


def yaw_cos_sin(quat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """cos and sin of the yaw of (..., 4) quaternions, each (..., 1)."""
    w, x, y, z = quat.unbind(-1)
    yaw = torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return torch.cos(yaw).unsqueeze(-1), torch.sin(yaw).unsqueeze(-1)


def heading_matrix(cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """(N, 3, 3) rotation of the heading frame (yaw only) from (N, 1) cos/sin of the yaw."""
    zero = torch.zeros_like(cos)
    one = torch.ones_like(cos)
    return torch.cat((cos, -sin, zero, sin, cos, zero, zero, zero, one), dim=1).reshape(-1, 3, 3)


def to_heading(vec: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """Express world vectors (N, ..., 3) in the heading frame given (N, 1) cos/sin of its yaw."""
    return to_frame(vec, heading_matrix(cos, sin))


def to_frame(vec: torch.Tensor, rot: torch.Tensor) -> torch.Tensor:
    """R^T v for world vectors (N, ..., 3) and per-env rotations (N, 3, 3): one batched matmul."""
    n = vec.shape[0]
    return torch.bmm(vec.reshape(n, -1, 3), rot).reshape(vec.shape)


def yaw_cos_sin_from_matrix(mat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """cos and sin (N, 1) of the yaw (z-y-x convention) of rotation matrices (N, 3, 3)."""
    cs = mat[:, 0:2, 0]
    cs = cs / torch.linalg.vector_norm(cs, dim=-1, keepdim=True).clamp_min(1e-9)
    return cs[:, 0:1], cs[:, 1:2]


def tilt_angles_from_matrix(mat: torch.Tensor, heading: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Tilt of the body z axis (third column of `mat`) from vertical in the heading frame (rad)."""
    up = to_frame(mat[:, None, :, 2], heading)[:, 0]
    return torch.atan2(up[:, 0], up[:, 2]), torch.atan2(up[:, 1], up[:, 2])


def remove_yaw(quat: torch.Tensor) -> torch.Tensor:
    """The tilt quaternion q_yaw^-1 * q of (N, 4) quaternions (w >= 0 not enforced)."""
    w, x, y, z = quat.unbind(-1)
    yaw = torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    a = torch.cos(0.5 * yaw)
    d = -torch.sin(0.5 * yaw)
    return torch.stack((a * w - d * z, a * x - d * y, a * y + d * x, a * z + d * w), dim=-1)


def tilt_angles(quat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Tilt of the body z axis from vertical about the two horizontal heading axes (rad)."""
    w, x, y, z = quat.unbind(-1)
    up = torch.stack((2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)), dim=-1)
    c, s = yaw_cos_sin(quat)
    up_h = to_heading(up, c, s)
    return torch.atan2(up_h[..., 0], up_h[..., 2]), torch.atan2(up_h[..., 1], up_h[..., 2])


def rot6d(mat: torch.Tensor) -> torch.Tensor:
    """6D representation (first two columns) of (..., 3, 3) rotation matrices -> (..., 6)."""
    return torch.cat((mat[..., :, 0], mat[..., :, 1]), dim=-1)


def quat_to_mat(quat: torch.Tensor) -> torch.Tensor:
    w, x, y, z = quat.unbind(-1)
    return torch.stack(
        (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ),
        dim=-1,
    ).reshape(quat.shape[:-1] + (3, 3))


def quat_rotate_inverse(quat: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """R(q)^T v for (..., 4) quaternions and (..., 3) vectors of the same leading shape."""
    w = quat[..., :1]
    xyz = quat[..., 1:]
    t = 2.0 * torch.cross(xyz, vec, dim=-1)
    return vec - w * t + torch.cross(xyz, t, dim=-1)


def point_velocity(cvel: torch.Tensor, point: torch.Tensor, com: torch.Tensor) -> torch.Tensor:
    """World linear velocity at `point` from MuJoCo's cvel ([ang, lin] at the subtree com `com`)."""
    return cvel[..., 3:6] + torch.cross(cvel[..., 0:3], point - com, dim=-1)
