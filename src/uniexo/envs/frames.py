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


def to_heading(vec: torch.Tensor, cos: torch.Tensor, sin: torch.Tensor) -> torch.Tensor:
    """Express world vectors (N, ..., 3) in the heading frame given (N, 1) cos/sin of its yaw."""
    shape = (cos.shape[0],) + (1,) * (vec.dim() - 2)
    c = cos.reshape(shape)
    s = sin.reshape(shape)
    x, y, z = vec[..., 0], vec[..., 1], vec[..., 2]
    return torch.stack((c * x + s * y, -s * x + c * y, z), dim=-1)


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
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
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
