"""An SMPL-proportioned stick body: segment lengths from height, foot geometry, leg chain, upper body.

Segment lengths are fractions of body height H from Winter (2009, Fig. 4.1, after Drillis &
Contini): thigh 0.245 H, shank 0.246 H, ankle height 0.039 H, so the hip joint stands at 0.530 H;
the trunk and arm offsets follow the SMPL neutral template's joint layout (Loper et al. 2015) scaled
to H (pelvis joint 0.054 H above the hip joints, hip joints 0.041 H either side, shoulders at 0.83 H).
Body frame: x forward, y left, z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from uniexo.motion.skeleton import NUM_SMPL_JOINTS, SMPL_INDEX


@dataclass(frozen=True)
class Body:
    height: float
    leg_scale: float = 1.0  # multiplies thigh and shank (subject-to-subject leg-length variation)

    @property
    def thigh(self) -> float:
        return 0.245 * self.height * self.leg_scale

    @property
    def shank(self) -> float:
        return 0.246 * self.height * self.leg_scale

    @property
    def ankle_height(self) -> float:
        return 0.039 * self.height

    @property
    def toe_forward(self) -> float:  # ankle -> SMPL "foot" (metatarsophalangeal) joint, horizontal
        return 0.076 * self.height

    @property
    def toe_height(self) -> float:  # SMPL "foot" joint above the sole
        return 0.011 * self.height

    @property
    def heel_back(self) -> float:  # heel contact point behind the ankle
        return 0.030 * self.height

    @property
    def toe_tip(self) -> float:  # toe tip ahead of the MTP joint (clearance only)
        return 0.035 * self.height

    @property
    def hip_half_width(self) -> float:
        return 0.041 * self.height

    @property
    def pelvis_above_hip(self) -> float:
        return 0.054 * self.height

    @property
    def leg_length(self) -> float:  # hip joint to ankle joint, straight
        return self.thigh + self.shank

    @property
    def standing_pelvis_height(self) -> float:
        return self.leg_length + self.ankle_height + self.pelvis_above_hip

    def hip_offset(self, side: int) -> np.ndarray:
        """Hip joint in the pelvis frame; side +1 left, -1 right."""
        return np.array([0.0, side * self.hip_half_width, -self.pelvis_above_hip])

    def foot_points(self, ankle: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> dict[str, np.ndarray]:
        """Ankle, toe joint and sole points of feet at ankle positions (N,3), yaw and pitch (toe up +)."""
        fwd, up = _foot_axes(yaw, pitch)
        a, t = self.ankle_height, self.toe_height
        toe = ankle + self.toe_forward * fwd + (t - a) * up
        return {
            "ankle": ankle,
            "toe": toe,
            "heel": ankle - self.heel_back * fwd - a * up,
            "ball": toe - t * up,
            "tip": toe + self.toe_tip * fwd - t * up,
        }

    def ankle_from_heel(self, heel: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
        fwd, up = _foot_axes(yaw, pitch)
        return heel + self.heel_back * fwd + self.ankle_height * up

    def ankle_from_toe(self, toe: np.ndarray, yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
        fwd, up = _foot_axes(yaw, pitch)
        return toe - self.toe_forward * fwd - (self.toe_height - self.ankle_height) * up


def _foot_axes(yaw: np.ndarray, pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    fwd = np.stack([cy * cp, sy * cp, sp], -1)
    up = np.stack([-cy * sp, -sy * sp, cp], -1)
    return fwd, up


def rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """(N,3,3) matrices Rz(yaw) Ry(pitch) Rx(roll); pitch + leans the top forward, roll + lifts the left side."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        -2,
    )


def apply(rot: np.ndarray, vec: np.ndarray) -> np.ndarray:
    return np.einsum("nij,...nj->...ni", rot, vec) if vec.ndim == 2 else rot @ vec


def solve_knee(
    hip: np.ndarray, ankle: np.ndarray, forward: np.ndarray, thigh: float, shank: float
) -> tuple[np.ndarray, np.ndarray]:
    """Two-link leg: knee position bending towards `forward`; returns (knee, ankle actually reached).

    The ankle is pulled in along the hip-ankle line where it lies beyond 99.95 % of the leg length,
    which only happens in swing (stance legs are kept reachable by the pelvis-height solve).
    """
    d = ankle - hip
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    reach = 0.9995 * (thigh + shank)
    dist_c = np.clip(dist, abs(thigh - shank) + 1e-6, reach)
    d_hat = d / np.maximum(dist, 1e-9)
    ankle_reached = hip + d_hat * dist_c
    a = (thigh**2 - shank**2 + dist_c**2) / (2 * dist_c)
    b = np.sqrt(np.maximum(thigh**2 - a**2, 0.0))
    u = forward - np.sum(forward * d_hat, -1, keepdims=True) * d_hat
    u /= np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-9)
    return hip + a * d_hat + b * u, ankle_reached


def leg_length_for_knee(knee: np.ndarray, thigh: float, shank: float) -> np.ndarray:
    """Hip-to-ankle distance at knee flexion `knee` (radians)."""
    return np.sqrt(thigh**2 + shank**2 + 2 * thigh * shank * np.cos(knee))


@dataclass(frozen=True)
class UpperBodyMotion:
    """Per-frame upper-body drive (all (N,) arrays, radians)."""

    yaw: np.ndarray  # thorax heading
    lean: np.ndarray  # forward lean of the thorax
    roll: np.ndarray  # sideways lean of the thorax (+ left side up)
    shoulder_flex: tuple[np.ndarray, np.ndarray]  # (left, right), + arm forward
    elbow_flex: tuple[np.ndarray, np.ndarray]
    arm_abduction: float = np.deg2rad(9.0)
    head_pitch: float = 0.0


def assemble(
    body: Body,
    pelvis: np.ndarray,
    pelvis_rot: np.ndarray,
    legs: dict[int, dict[str, np.ndarray]],
    upper: UpperBodyMotion,
) -> np.ndarray:
    """(N,24,3) SMPL joint positions from the pelvis pose, leg joints per side and the upper-body drive."""
    n = pelvis.shape[0]
    h = body.height
    j = np.zeros((n, NUM_SMPL_JOINTS, 3))
    idx = SMPL_INDEX
    j[:, idx["pelvis"]] = pelvis
    for side, name in ((1, "left"), (-1, "right")):
        leg = legs[side]
        j[:, idx[f"{name}_hip"]] = leg["hip"]
        j[:, idx[f"{name}_knee"]] = leg["knee"]
        j[:, idx[f"{name}_ankle"]] = leg["ankle"]
        j[:, idx[f"{name}_foot"]] = leg["toe"]
    thorax_rot = rotation(upper.yaw, upper.lean, upper.roll)
    # Spine: the lumbar joint turns halfway between pelvis and thorax.
    pel_e = Rotation.from_matrix(pelvis_rot).as_euler("ZYX")
    thx_e = np.stack([upper.yaw, upper.lean, upper.roll], -1)
    mid_e = pel_e + 0.5 * _wrap(thx_e - pel_e)
    mid_rot = Rotation.from_euler("ZYX", mid_e).as_matrix()
    spine1 = pelvis + apply(pelvis_rot, np.broadcast_to([-0.012 * h, 0, 0.066 * h], (n, 3)))
    spine2 = spine1 + apply(mid_rot, np.broadcast_to([0.004 * h, 0, 0.070 * h], (n, 3)))
    spine3 = spine2 + apply(thorax_rot, np.broadcast_to([0.0, 0, 0.032 * h], (n, 3)))
    neck = spine3 + apply(thorax_rot, np.broadcast_to([-0.010 * h, 0, 0.128 * h], (n, 3)))
    head_rot = rotation(upper.yaw, np.full(n, upper.head_pitch) - 0.5 * upper.lean, np.zeros(n))
    head = neck + apply(head_rot, np.broadcast_to([0.030 * h, 0, 0.052 * h], (n, 3)))
    j[:, idx["spine1"]], j[:, idx["spine2"]], j[:, idx["spine3"]] = spine1, spine2, spine3
    j[:, idx["neck"]], j[:, idx["head"]] = neck, head
    for k, (side, name) in enumerate(((1, "left"), (-1, "right"))):
        collar = spine3 + apply(thorax_rot, np.broadcast_to([-0.005 * h, side * 0.043 * h, 0.070 * h], (n, 3)))
        shoulder = collar + apply(thorax_rot, np.broadcast_to([-0.005 * h, side * 0.060 * h, 0.007 * h], (n, 3)))
        zeros = np.zeros(n)
        abd = np.full(n, side * upper.arm_abduction)
        sh = upper.shoulder_flex[k]
        el = upper.elbow_flex[k]
        down = np.broadcast_to([0.0, 0.0, -1.0], (n, 3))
        upper_dir = apply(thorax_rot, apply(rotation(zeros, -sh, abd), down))
        fore_dir = apply(thorax_rot, apply(rotation(zeros, -(sh + el), abd), down))
        elbow = shoulder + 0.172 * h * upper_dir
        wrist = elbow + 0.157 * h * fore_dir
        hand = wrist + 0.055 * h * fore_dir
        j[:, idx[f"{name}_collar"]], j[:, idx[f"{name}_shoulder"]] = collar, shoulder
        j[:, idx[f"{name}_elbow"]], j[:, idx[f"{name}_wrist"]], j[:, idx[f"{name}_hand"]] = elbow, wrist, hand
    return j


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi
