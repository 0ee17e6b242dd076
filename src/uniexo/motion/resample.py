"""Resampling clips to the project rate (100 Hz): cubic splines for positions and angles, slerp for rotations."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, interp1d
from scipy.spatial.transform import Rotation, Slerp

from uniexo.motion.transforms import wxyz_to_xyzw, xyzw_to_wxyz

TARGET_FPS = 100.0


def resample_times(num_frames: int, fps: float, target_fps: float = TARGET_FPS) -> np.ndarray:
    """Output sample times covering [0, duration] at target_fps (the last source frame may be dropped)."""
    duration = (num_frames - 1) / fps
    n = int(np.floor(duration * target_fps + 1e-9)) + 1
    return np.arange(n) / target_fps


def resample_positions(x: np.ndarray, fps: float, target_fps: float = TARGET_FPS, kind: str = "cubic") -> np.ndarray:
    """Resample (T, ...) samples along axis 0 by cubic (default) or linear interpolation."""
    t_src = np.arange(x.shape[0]) / fps
    t_out = resample_times(x.shape[0], fps, target_fps)
    if np.isclose(fps, target_fps) and len(t_out) == x.shape[0]:
        return np.array(x, dtype=np.float64, copy=True)
    if kind == "cubic" and x.shape[0] >= 4:
        return CubicSpline(t_src, x, axis=0, bc_type="not-a-knot")(t_out)
    return interp1d(t_src, x, axis=0, kind="linear")(t_out)


def resample_quats(q: np.ndarray, fps: float, target_fps: float = TARGET_FPS) -> np.ndarray:
    """Resample (T, 4) wxyz quaternions by slerp."""
    t_src = np.arange(q.shape[0]) / fps
    t_out = resample_times(q.shape[0], fps, target_fps)
    slerp = Slerp(t_src, Rotation.from_quat(wxyz_to_xyzw(q)))
    return xyzw_to_wxyz(slerp(np.clip(t_out, t_src[0], t_src[-1])).as_quat())
