"""Shared test helpers (importable as tests.helpers)."""

from __future__ import annotations

import numpy as np


def walking_motion(
    clip_id: str, skill: str = "walk", seconds: float = 2.0, speed: float = 1.2, heading: float = 0.0, start=(0.0, 0.0)
):
    """A simple kinematic MotionClip: the pelvis moving along `heading` with swinging hips and knees."""
    from uniexo.model.myoleg import JOINT_NAMES
    from uniexo.motion.kinematics import complete_motion, rotation_to_wxyz, yaw_rotation
    from uniexo.motion.stitch import enforce_knee_coupling

    T = int(seconds * 100)
    t = np.arange(T) / 100
    d = np.array([np.cos(heading), np.sin(heading)])
    root = np.zeros((T, 3))
    root[:, :2] = np.asarray(start) + speed * t[:, None] * d
    root[:, 2] = 0.95 + 0.01 * np.sin(4 * np.pi * t)
    quat = np.repeat(rotation_to_wxyz(yaw_rotation(heading + np.pi / 2))[None], T, axis=0)
    q = np.zeros((T, len(JOINT_NAMES)))
    j = {n: i for i, n in enumerate(JOINT_NAMES)}
    q[:, j["hip_flexion_r"]] = 0.4 * np.sin(2 * np.pi * t)
    q[:, j["hip_flexion_l"]] = -0.4 * np.sin(2 * np.pi * t)
    q[:, j["knee_angle_r"]] = 0.5 + 0.4 * np.sin(2 * np.pi * t + 1)
    q[:, j["knee_angle_l"]] = 0.5 - 0.4 * np.sin(2 * np.pi * t + 1)
    return complete_motion(clip_id, np.full(T, skill, dtype=object), root, quat, enforce_knee_coupling(q))
