"""The foot calibration: a source foot's heading and pitch in its own vertical plane, and the
toe-up rotation that makes a flat source stance foot flat on MyoLeg."""

from __future__ import annotations

import numpy as np


def foot_heading(foot: np.ndarray, fps: float, sigma_s: float = 0.05, forward: np.ndarray | None = None) -> np.ndarray:
    """Heading (rad, T) of the vertical plane each ankle->toe vector (T, 3) swings in.

    The horizontal part of the foot vector, turned to point along `forward` (T, 2 or 3: the
    pelvis heading) where a steep (> 45 deg) foot points behind (the toe behind the ankle: early
    swing, foot past vertical), then Gaussian-averaged over `sigma_s` with weights the cube of its length: where
    the foot stands near vertical its direction is a few mm of marker noise and the neighbouring
    frames decide. sigma_s = 0 and no `forward` give the raw heading of each vector.
    """
    from scipy.ndimage import gaussian_filter1d  # lazy: ~50 ms; the retarget section config loads this package

    xy = foot[:, :2].copy()
    if forward is not None:
        steep = np.abs(foot[:, 2]) > np.linalg.norm(xy, axis=1)  # a flat foot turned back is a real yaw
        xy[steep & (np.sum(xy * forward[:, :2], axis=1) < 0)] *= -1.0
    xy *= np.linalg.norm(xy, axis=1, keepdims=True) ** 2
    if sigma_s > 0 and len(xy) > 1:
        xy = gaussian_filter1d(xy, sigma_s * fps, axis=0, mode="nearest")
    return np.arctan2(xy[:, 1], xy[:, 0])


def _sagittal(foot: np.ndarray, heading: np.ndarray):
    """Foot vectors (T, 3) in the frame of their heading: forward, lateral (left), up components."""
    fwd = np.c_[np.cos(heading), np.sin(heading)]
    left = np.c_[-fwd[:, 1], fwd[:, 0]]
    return np.sum(foot[:, :2] * fwd, axis=1), np.sum(foot[:, :2] * left, axis=1), foot[:, 2], fwd, left


def sagittal_pitch(foot: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Downward pitch (rad, T) of foot vectors in the vertical plane of `heading`: past 90 deg
    when the toe is behind the ankle (early swing, shank tilted back, foot plantarflexed)."""
    a, _, c, _, _ = _sagittal(foot, heading)
    return np.arctan2(-c, a)


def pitch_foot(foot: np.ndarray, heading: np.ndarray, angle: float) -> np.ndarray:
    """Unit foot directions (T, 3): `foot` rotated toe-up by `angle` (rad) about the lateral axis
    of `heading` (the toe calibration); the lateral component is kept."""
    a, b, c, fwd, left = _sagittal(foot, heading)
    ca, sa = np.cos(angle), np.sin(angle)
    a2, c2 = ca * a - sa * c, sa * a + ca * c
    d = np.c_[a2[:, None] * fwd + b[:, None] * left, c2]
    return d / np.linalg.norm(d, axis=1, keepdims=True)
