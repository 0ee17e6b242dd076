"""Foot contacts and gait events from SMPL-layout joint positions (any source: synthetic or mocap).

Contact is judged from the foot joints alone, the way one would on real data with no force
plates: a foot joint is down when it sits within a small height of its own resting height (a low
percentile of its height over the clip, so an offset floor or marker height does not matter).
Initial contact ("heel strike") is the frame a foot comes down, final contact ("toe off") the
frame it leaves; for backward walking the first joint down is the toe, which this handles alike.
"""

from __future__ import annotations

import numpy as np

from uniexo.errors import InputError
from uniexo.motion.skeleton import NUM_SMPL_JOINTS, SMPL_INDEX

SIDES = ("left", "right")
FOOT_JOINTS = ("ankle", "foot")  # SMPL "foot" is the toe-base (metatarsophalangeal) joint

HEIGHT_TOL = 0.015  # m above the joint's resting height
VERTICAL_SPEED_TOL = 0.05  # m/s, for contact masks used to measure sliding
REST_PERCENTILE = 2.0


def _check(joints: np.ndarray, fps: float) -> None:
    if joints.ndim != 3 or joints.shape[1:] != (NUM_SMPL_JOINTS, 3):
        raise InputError("joints", f"expected shape (T, 24, 3), got {joints.shape}")
    if not fps > 0:
        raise InputError("joints", f"fps must be positive, got {fps}")


def rest_heights(joints: np.ndarray, percentile: float = REST_PERCENTILE) -> dict[str, float]:
    """Resting (on-ground) height of each foot joint, e.g. {'left_ankle': 0.068, 'left_foot': 0.019, ...}."""
    return {
        f"{s}_{j}": float(np.percentile(joints[:, SMPL_INDEX[f"{s}_{j}"], 2], percentile))
        for s in SIDES
        for j in FOOT_JOINTS
    }


def joint_contacts(
    joints: np.ndarray, fps: float, height_tol: float = HEIGHT_TOL, vertical_speed_tol: float = VERTICAL_SPEED_TOL
) -> dict[str, np.ndarray]:
    """Per foot joint ('left_ankle', 'left_foot', ...): (T,) bool, low and not moving vertically.

    Use these masks to measure stance sliding: a joint counted in contact here should not move
    horizontally. Horizontal motion is deliberately not part of the definition.
    """
    _check(joints, fps)
    rest = rest_heights(joints)
    out = {}
    for name, h0 in rest.items():
        z = joints[:, SMPL_INDEX[name], 2]
        vz = np.gradient(z) * fps if len(z) > 1 else np.zeros_like(z)
        out[name] = (z - h0 < height_tol) & (np.abs(vz) < vertical_speed_tol)
    return out


def foot_down(
    joints: np.ndarray, fps: float, height_tol: float = HEIGHT_TOL, min_run_s: float = 0.05
) -> dict[str, np.ndarray]:
    """Per side: (T,) bool, the foot touches the ground (its ankle or its toe joint is low).

    On/off runs shorter than `min_run_s` are merged into their neighbours (marker noise).
    """
    _check(joints, fps)
    rest = rest_heights(joints)
    out = {}
    for s in SIDES:
        down = np.zeros(joints.shape[0], bool)
        for j in FOOT_JOINTS:
            down |= joints[:, SMPL_INDEX[f"{s}_{j}"], 2] - rest[f"{s}_{j}"] < height_tol
        out[s] = _merge_short_runs(down, max(1, int(round(min_run_s * fps))))
    return out


def _merge_short_runs(x: np.ndarray, min_len: int) -> np.ndarray:
    x = x.copy()
    if len(x) == 0:
        return x
    for value in (True, False):  # drop short contacts first, then fill short gaps
        change = np.flatnonzero(np.diff(x.astype(np.int8))) + 1
        bounds = np.concatenate([[0], change, [len(x)]])
        for a, b in zip(bounds[:-1], bounds[1:]):
            if x[a] == value and b - a < min_len and a > 0 and b < len(x):
                x[a:b] = not value
    return x


def gait_events(joints: np.ndarray, fps: float, height_tol: float = HEIGHT_TOL) -> dict[str, dict[str, np.ndarray]]:
    """Per side, frame indices of initial contacts ('heel_strike') and final contacts ('toe_off').

    Only events inside the clip are returned (a contact under way at the first frame has no
    strike). 'toe_off' is the first frame the foot is up.
    """
    down = foot_down(joints, fps, height_tol)
    out = {}
    for s in SIDES:
        d = down[s].astype(np.int8)
        edges = np.diff(d)
        out[s] = {"heel_strike": np.flatnonzero(edges == 1) + 1, "toe_off": np.flatnonzero(edges == -1) + 1}
    return out


def stance_fractions(events: dict[str, dict[str, np.ndarray]]) -> np.ndarray:
    """Stance fraction of every complete cycle (strike -> toe-off -> next strike of the same foot)."""
    fractions = []
    for s in SIDES:
        hs, to = events[s]["heel_strike"], events[s]["toe_off"]
        for a, b in zip(hs[:-1], hs[1:]):
            off = to[(to > a) & (to < b)]
            if len(off) == 1:
                fractions.append((off[0] - a) / (b - a))
    return np.array(fractions)


def double_support(joints: np.ndarray, fps: float, height_tol: float = HEIGHT_TOL) -> np.ndarray:
    """(T,) bool, both feet down."""
    d = foot_down(joints, fps, height_tol)
    return d["left"] & d["right"]


def flight(joints: np.ndarray, fps: float, height_tol: float = HEIGHT_TOL) -> np.ndarray:
    """(T,) bool, neither foot down."""
    d = foot_down(joints, fps, height_tol)
    return ~d["left"] & ~d["right"]
