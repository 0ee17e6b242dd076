"""Clean-up of joint-position sources before targets are built: the floor levelled, marker jitter
low-passed, planted toes found and kept planted."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from uniexo.errors import InputError
from uniexo.motion.retarget.config import RetargetConfig
from uniexo.motion.skeleton import SMPL_INDEX
from uniexo.motion.transforms import normalize


def lowpass(x: np.ndarray, fps: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass along time (axis 0); cutoff <= 0 returns x.

    Raw marker data jitters by 2-4 mm a frame (CMU 16_15): summed over a stance phase that is
    centimetres of apparent sliding, and the policy would be asked to track it.
    """
    from scipy.signal import butter, sosfiltfilt  # lazy: ~0.5 s; the retarget section config loads this package

    if cutoff_hz <= 0 or len(x) < 16:
        return x
    sos = butter(2, min(cutoff_hz / (0.5 * fps), 0.99), output="sos")  # filtfilt doubles the order
    return sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=min(len(x) - 1, 3 * int(fps / cutoff_hz)))


def planted_points(toe: np.ndarray, fps: float, band: float = 0.005, max_speed: float = 0.5) -> np.ndarray:
    """Frames (bool, T) where a toe joint (T, 3) is planted: within `band` of its lowest height
    over the surrounding second and moving slower than `max_speed` horizontally (smoothed over
    0.1 s, so marker jitter does not hide it). Local, so a tilted floor does not hide a stance."""
    from scipy.ndimage import minimum_filter1d, uniform_filter1d  # lazy: ~50 ms; as scipy.signal in lowpass

    w = max(3, int(round(fps)))
    low = toe[:, 2] <= minimum_filter1d(toe[:, 2], w, mode="nearest") + band
    speed = np.linalg.norm(np.gradient(toe[:, :2], axis=0), axis=1) * fps
    return low & (uniform_filter1d(speed, max(1, int(round(0.1 * fps))), mode="nearest") < max_speed)


def ground_plane(joints: np.ndarray, fps: float, min_span: float = 0.5) -> tuple[np.ndarray, int]:
    """Unit normal of the floor plane under the planted toe joints of SMPL-layout joints.

    Least squares z = a_side + slope . xy with one offset per foot (toe markers sit at different
    heights: 1.5 cm apart in CMU 16_15) and a slope only along the horizontal directions the
    planted points span by at least `min_span` (a straight walk shows no sideways tilt; standing
    shows none at all); refitted once without points more than 1 cm off.
    Returns (normal, number of planted points used).
    """
    pts, side = [], []
    for i, name in enumerate(("left", "right")):
        toe = joints[:, SMPL_INDEX[f"{name}_foot"]]
        p = toe[planted_points(toe, fps)]
        pts.append(p)
        side.append(np.full(len(p), i))
    pts, side = np.concatenate(pts), np.concatenate(side)
    up = np.array([0.0, 0.0, 1.0])
    if len(pts) < 10:
        return up, len(pts)
    xy = pts[:, :2] - pts[:, :2].mean(axis=0)
    _, _, axes = np.linalg.svd(xy, full_matrices=False)
    axes = np.array([a for a in axes if np.ptp(xy @ a) >= min_span])
    if len(axes) == 0:
        return up, len(pts)
    A = np.c_[side == 0, side == 1, xy @ axes.T].astype(np.float64)
    keep = np.ones(len(pts), dtype=bool)
    for _ in range(2):
        coef = np.linalg.lstsq(A[keep], pts[keep, 2], rcond=None)[0]
        keep = np.abs(A @ coef - pts[:, 2]) < 0.01
        if keep.sum() < 10:
            return up, len(pts)
    slope = coef[2:] @ axes  # dz/dxy
    return normalize(np.array([-slope[0], -slope[1], 1.0])), int(keep.sum())


def level_joints(joints: np.ndarray, fps: float, cfg: RetargetConfig) -> tuple[np.ndarray, float]:
    """Rotate SMPL-layout joints so the fitted floor plane is horizontal -> (joints, tilt in deg).

    Mocap floors are not always level with the capture frame (CMU 02_01 rises 4.5 cm over its
    2.8 m walk): a single floor height then leaves later steps floating or sunk, and stance
    detection by height finds only the first steps.
    """
    if not cfg.level_ground:
        return joints, 0.0
    n, _ = ground_plane(joints, fps)
    tilt = float(np.rad2deg(np.arccos(np.clip(n[2], -1.0, 1.0))))
    if tilt > cfg.max_ground_tilt_deg:
        raise InputError(
            "source clip",
            f"the planted feet lie on a plane tilted {tilt:.1f} deg (more than "
            f"max_ground_tilt_deg = {cfg.max_ground_tilt_deg}): not level-ground locomotion",
            field="joints",
        )
    if tilt < 1e-6:
        return joints, 0.0
    axis = np.cross(n, [0.0, 0.0, 1.0])
    rot = Rotation.from_rotvec(normalize(axis) * np.deg2rad(tilt))
    centre = joints[:, 0].mean(axis=0)
    return rot.apply((joints - centre).reshape(-1, 3)).reshape(joints.shape) + centre, tilt


def planted_toe_correction(
    target: np.ndarray, source: np.ndarray, planted: np.ndarray, min_frames: int = 5
) -> np.ndarray:
    """Per-frame offset (T, 3) that makes a toes target move like the source toe while planted.

    Rebuilding the leg with MyoLeg's segment lengths moves the foot wherever the source's own
    proportions kept it still (and a pitch calibration about the ankle swings the toe at
    toe-off). Within each planted run the target keeps its mean position plus the source's own
    displacement (so it slides exactly as much as the source), at the source toe's height above
    the floor; between runs the offset is interpolated linearly over the swing and held at the ends.
    """
    T = len(target)
    runs = [(a, b) for a, b in mask_runs(planted) if b - a >= min_frames]
    c = np.zeros((T, 3))
    if not runs:
        return c
    known = np.zeros(T, dtype=bool)
    for a, b in runs:
        want = target[a:b].mean(axis=0) + source[a:b] - source[a:b].mean(axis=0)
        want[:, 2] = source[a:b, 2]
        c[a:b] = want - target[a:b]
        known[a:b] = True
    t = np.arange(T)
    for k in range(3):
        c[~known, k] = np.interp(t[~known], t[known], c[known, k])
    return c


def mask_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) runs of True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    e = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(e[::2].tolist(), e[1::2].tolist()))
