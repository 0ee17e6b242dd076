"""Retargeting source clips to MyoLeg references at 100 Hz (paper Sec. II-A, "Reference motion").

Joint-position sources (BVH, SMPL npz, synthetic): the clip is levelled (a floor plane fitted
under the planted toes: mocap floors tilt, CMU 02_01 by 0.9 deg) and low-passed (8 Hz: raw
marker jitter reads as centimetres of sliding); the legs are rebuilt with MyoLeg's segment
lengths (hip width, thigh, shank, foot: per-segment scaling keeps each segment's direction and
gives 1-2 mm foot residuals where one uniform scale is 3-4x worse); the foot pitch is calibrated
so a flat stance foot is flat in MyoLeg too (CMU ankles sit ~8 cm above the toe in stance,
MyoLeg's talus 4.4 cm); while the source toe is planted the toes target moves exactly as the
source toe does (the rebuilt leg would drag it). Then mink IK on MyoLeg matches the pelvis and
the four foot bodies with every foot collision geom kept above the floor by a QP inequality and
the sole kept level across; the knee flexion comes from the source thigh/shank angle (not from
knee positions, which produce a crouch: paper) and the coupled knee coordinates from the model's
polynomials, both frozen in the QP; a weak knee-position task fixes each leg's free hip
rotation. Body positions are then recomputed by FK so positions and angles agree.
The foot calibration is a rotation toe-up about the lateral axis of the foot's own vertical
plane, whose heading is kept forward (early swing puts the toe behind the ankle: a heading
taken from the foot vector then points backwards and the same rotation turned those frames
toe-down instead, 33 deg off on CMU 02_01's left foot and beyond MyoLeg's ankle range: the IK
twisted the leg and missed the feet by 2-3 cm) and smoothed where the foot stands near vertical (its direction is noise).
Joint-angle sources (MyoSkeleton): angles used directly, positions from FK.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from collections import Counter
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Literal

import numpy as np

from uniexo.errors import InputError
from uniexo.model.myoleg import (
    COUPLED_KNEE_JOINTS, INDEPENDENT_JOINTS, JOINT_NAMES, KNEE_FLEXION_JOINTS, TRACKED_BODIES,
    coupled_knee_values, knee_coupling_polynomials, load_myoleg_spec, myoleg_model,
)
from uniexo.motion.clip import SourceClip
from uniexo.motion.resample import TARGET_FPS, resample_positions, resample_quats
from uniexo.motion.schema import MotionClip
from uniexo.motion.skeleton import SMPL_INDEX
from uniexo.motion.transforms import continuous_quats, frame_from_left_up, matrix_to_quat, normalize
from uniexo.typed_config import bounds

log = logging.getLogger(__name__)

SIDES = ("l", "r")
_SMPL_SIDE = {"l": "left", "r": "right"}
IK_BODIES = ("pelvis", "talus_l", "talus_r", "toes_l", "toes_r")
# Model root axes in terms of the (forward, left, up) frame: x_root = left, y_root = -forward, z_root = up.
_FLU_TO_ROOT = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class RetargetConfig:
    """IK settings. Smoke and paper profiles share these values (quality does not depend on data size).

    Built from params.yaml `retarget.ik` by `uniexo.typed_config.build`, which checks the ranges
    marked on the fields and then `validate()`.
    """

    solver: str = "daqp"  # qpsolvers backend
    iterations: int = field(default=3, metadata=bounds(ge=1))  # solver iterations per frame (warm-started)
    first_frame_iterations: int = field(default=40, metadata=bounds(ge=1))
    damping: float = field(default=1e-4, metadata=bounds(ge=0))  # Levenberg-Marquardt damping of the QP
    pelvis_position_cost: float = field(default=1.0, metadata=bounds(ge=0))
    pelvis_orientation_cost: float = field(default=1.0, metadata=bounds(ge=0))
    foot_cost: float = field(default=1.0, metadata=bounds(ge=0))  # talus and toes position tasks
    knee_cost: float = field(default=0.05, metadata=bounds(ge=0))  # weak knee-position task: each leg's hip rotation
    posture_cost: float = field(default=1e-3, metadata=bounds(ge=0))  # keeps free coordinates (mtp) near neutral
    coupled_limit_margin: float = field(default=0.1, metadata=bounds(ge=0))  # widening (rad or m), frozen knee coords
    joint_limit_margin: float = field(default=0.0, metadata=bounds(ge=0))  # widening (rad) of the other joints' ranges
    per_segment_scaling: bool = True  # False: one uniform scale (leg length) for the whole skeleton
    toe_calibration: bool = True
    foot_heading_sigma_s: float = field(default=0.05, metadata=bounds(ge=0))  # s: smoothing of the foot heading (0: raw)
    sole_cost: float = field(default=0.1, metadata=bounds(ge=0))  # level-sole task (per foot); 0 disables
    floor_constraint: bool = True  # foot geoms kept above z = 0 by a QP inequality
    floor_margin: float = field(default=0.0005, metadata=bounds(ge=0))  # m above the floor the inequality asks for
    floor_tolerance: float = field(default=0.001, metadata=bounds(ge=0))  # m of penetration that triggers extra iters
    floor_extra_iterations: int = field(default=6, metadata=bounds(ge=0))
    flat_foot_band: float = field(default=0.01, metadata=bounds(ge=0))  # m above the lowest ankle: flat-foot stance
    ground_percentile: float = field(default=5.0, metadata=bounds(ge=0, le=100))  # lower-toe percentile = the floor
    stance_height: float = field(default=0.01, metadata=bounds(ge=0))  # m above flat-foot toes = stance (quality)
    lock_planted_toes: bool = True  # planted toes targets move as the source toe does (no added sliding)
    lock_talus_share: float = field(default=0.5, metadata=bounds(ge=0, le=1))  # share applied to the talus (1: rigid)
    lowpass_hz: float = field(default=8.0, metadata=bounds(ge=0))  # zero-phase low-pass of source joints (0: off)
    level_ground: bool = True  # fit the floor plane under the planted toes and level the clip
    max_ground_tilt_deg: float = field(default=5.0, metadata=bounds(gt=0, le=90))  # steeper: InputError
    fps: float = field(default=TARGET_FPS, metadata=bounds(ge=10, le=1000))  # output frame rate (Hz)

    def validate(self) -> None:
        """Cross-field rules and the solver name (a wrong one would otherwise fail every clip)."""
        import qpsolvers

        if self.solver not in qpsolvers.available_solvers:
            raise InputError("RetargetConfig", f"unknown or uninstalled QP solver {self.solver!r}; "
                             f"available: {sorted(qpsolvers.available_solvers)}", field="solver")
        if self.lowpass_hz >= self.fps / 2:
            raise InputError("RetargetConfig", f"{self.lowpass_hz} Hz is not below the Nyquist frequency of "
                             f"fps={self.fps}", field="lowpass_hz")


# ------------------------------------------------------------------------------------------------
# MyoLeg geometry the retargeter needs (computed once per process from the model)
# ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MyoLegGeometry:
    hip_offset: dict  # side -> hip centre (femur origin) in the root frame at qpos0
    hip_mid: np.ndarray
    thigh: float  # femur origin -> tibia origin
    shank: float  # tibia origin -> talus origin
    foot: float  # talus origin -> toes origin
    foot_pitch_flat: float  # downward pitch (rad) of talus->toes with the sole flat
    toes_flat_z: float  # toes origin height above the floor with the sole flat
    pelvis_in_root: np.ndarray  # pelvis body rotation in the root frame
    knee_geo_table: np.ndarray  # geometric thigh/shank angle (rad) ...
    knee_q_table: np.ndarray  # ... for these knee_angle values
    foot_geoms: dict  # side -> collision geom ids of calcn/toes


def _lowest_geom_z(model, data, geom_ids) -> float:
    """Lowest world z over sphere/capsule/box geoms."""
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


def set_knee_coordinates(qpos: np.ndarray, qadr: dict, knee: dict, polys: dict) -> None:
    """Write knee flexion per side and the coupled coordinates from MyoLeg's polynomials."""
    for s in SIDES:
        qpos[..., qadr[f"knee_angle_{s}"]] = knee[s]
    for name, (driver, coeffs) in polys.items():
        qpos[..., qadr[name]] = coupled_knee_values(qpos[..., qadr[driver]], coeffs)


@lru_cache(maxsize=1)
def myoleg_geometry() -> MyoLegGeometry:
    import mujoco

    model = myoleg_model()
    data = mujoco.MjData(model)
    qadr = {n: int(model.jnt_qposadr[model.joint(n).id]) for n in JOINT_NAMES}
    polys = knee_coupling_polynomials(model)
    mujoco.mj_kinematics(model, data)
    x = lambda b: data.xpos[model.body(b).id].copy()  # noqa: E731
    root = data.xpos[model.body("Full Body").id].copy()
    hip = {s: x(f"femur_{s}") - root for s in SIDES}
    geoms = {s: [g for g in range(model.ngeom)
                 if model.body(model.geom_bodyid[g]).name in (f"calcn_{s}", f"toes_{s}")
                 and (model.geom_contype[g] or model.geom_conaffinity[g]) and model.geom_type[g] in (2, 3, 4)]
             for s in SIDES}
    floor = min(_lowest_geom_z(model, data, geoms[s]) for s in SIDES)
    talus, toes = x("talus_r"), x("toes_r")
    foot_vec = toes - talus
    pitch_flat = float(np.arctan2(-foot_vec[2], np.linalg.norm(foot_vec[:2])))
    pelvis_in_root = data.xmat[model.body("pelvis").id].reshape(3, 3).copy()
    knee_q = np.linspace(0.0, model.jnt_range[model.joint("knee_angle_r").id][1], 211)
    geo = np.empty_like(knee_q)
    q0 = model.qpos0.copy()
    for i, k in enumerate(knee_q):
        data.qpos[:] = q0
        set_knee_coordinates(data.qpos, qadr, {"l": k, "r": k}, polys)
        mujoco.mj_kinematics(model, data)
        geo[i] = _angle(x("tibia_r") - x("femur_r"), x("talus_r") - x("tibia_r"))
    if np.any(np.diff(geo) <= 0):
        raise RuntimeError("MyoLeg's geometric knee angle is not monotonic in knee_angle_r")
    data.qpos[:] = q0
    mujoco.mj_kinematics(model, data)
    return MyoLegGeometry(
        hip_offset=hip, hip_mid=0.5 * (hip["l"] + hip["r"]),
        thigh=float(np.linalg.norm(x("tibia_r") - x("femur_r"))),
        shank=float(np.linalg.norm(talus - x("tibia_r"))),
        foot=float(np.linalg.norm(foot_vec)), foot_pitch_flat=pitch_flat,
        toes_flat_z=float(toes[2] - floor), pelvis_in_root=pelvis_in_root,
        knee_geo_table=geo, knee_q_table=knee_q, foot_geoms=geoms,
    )


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between vectors along the last axis."""
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.arccos(np.clip(cos, -1.0, 1.0))


def knee_coordinate_from_geometric(angle: np.ndarray, geom: MyoLegGeometry) -> np.ndarray:
    """MyoLeg knee_angle whose thigh/shank angle equals `angle` (clipped into the joint range)."""
    return np.interp(angle, geom.knee_geo_table, geom.knee_q_table)


# ------------------------------------------------------------------------------------------------
# Targets from joint positions
# ------------------------------------------------------------------------------------------------


def lowpass(x: np.ndarray, fps: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass along time (axis 0); cutoff <= 0 returns x.

    Raw marker data jitters by 2-4 mm a frame (CMU 16_15): summed over a stance phase that is
    centimetres of apparent sliding, and the policy would be asked to track it.
    """
    from scipy.signal import butter, sosfiltfilt

    if cutoff_hz <= 0 or len(x) < 16:
        return x
    sos = butter(2, min(cutoff_hz / (0.5 * fps), 0.99), output="sos")  # filtfilt doubles the order
    return sosfiltfilt(sos, x, axis=0, padtype="odd", padlen=min(len(x) - 1, 3 * int(fps / cutoff_hz)))


def planted_points(toe: np.ndarray, fps: float, band: float = 0.005, max_speed: float = 0.5) -> np.ndarray:
    """Frames (bool, T) where a toe joint (T, 3) is planted: within `band` of its lowest height
    over the surrounding second and moving slower than `max_speed` horizontally (smoothed over
    0.1 s, so marker jitter does not hide it). Local, so a tilted floor does not hide a stance."""
    from scipy.ndimage import minimum_filter1d, uniform_filter1d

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
    from scipy.spatial.transform import Rotation

    if not cfg.level_ground:
        return joints, 0.0
    n, _ = ground_plane(joints, fps)
    tilt = float(np.rad2deg(np.arccos(np.clip(n[2], -1.0, 1.0))))
    if tilt > cfg.max_ground_tilt_deg:
        raise InputError("source clip", f"the planted feet lie on a plane tilted {tilt:.1f} deg (more than "
                         f"max_ground_tilt_deg = {cfg.max_ground_tilt_deg}): not level-ground locomotion", field="joints")
    if tilt < 1e-6:
        return joints, 0.0
    axis = np.cross(n, [0.0, 0.0, 1.0])
    rot = Rotation.from_rotvec(normalize(axis) * np.deg2rad(tilt))
    centre = joints[:, 0].mean(axis=0)
    return rot.apply((joints - centre).reshape(-1, 3)).reshape(joints.shape) + centre, tilt


def planted_toe_correction(target: np.ndarray, source: np.ndarray, planted: np.ndarray,
                           min_frames: int = 5) -> np.ndarray:
    """Per-frame offset (T, 3) that makes a toes target move like the source toe while planted.

    Rebuilding the leg with MyoLeg's segment lengths moves the foot wherever the source's own
    proportions kept it still (and a pitch calibration about the ankle swings the toe at
    toe-off). Within each planted run the target keeps its mean position plus the source's own
    displacement (so it slides exactly as much as the source), at the source toe's height above
    the floor; between runs the offset is interpolated linearly over the swing and held at the ends.
    """
    T = len(target)
    runs = [(a, b) for a, b in _runs(planted) if b - a >= min_frames]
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


def foot_heading(foot: np.ndarray, fps: float, sigma_s: float = 0.05, forward: np.ndarray | None = None) -> np.ndarray:
    """Heading (rad, T) of the vertical plane each ankle->toe vector (T, 3) swings in.

    The horizontal part of the foot vector, turned to point along `forward` (T, 2 or 3: the
    pelvis heading) where a steep (> 45 deg) foot points behind (the toe behind the ankle: early
    swing, foot past vertical), then Gaussian-averaged over `sigma_s` with weights the cube of its length: where
    the foot stands near vertical its direction is a few mm of marker noise and the neighbouring
    frames decide. sigma_s = 0 and no `forward` give the raw heading of each vector.
    """
    from scipy.ndimage import gaussian_filter1d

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


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) runs of True."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    e = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(e[::2].tolist(), e[1::2].tolist()))


@dataclass
class Targets:
    root_pos: np.ndarray  # (T, 3)
    root_rot: np.ndarray  # (T, 3, 3)
    pelvis_rot: np.ndarray  # (T, 3, 3)
    body: dict  # IK body name (and "tibia_l/r") -> (T, 3) target positions
    knee_q: dict  # side -> (T,) MyoLeg knee_angle
    knee_geo_src: dict  # side -> (T,) source thigh/shank angle (rad)
    source_toes: dict  # side -> (T, 3) source toe joint, levelled, scaled by leg_scale, same floor
    source_segments: dict  # "thigh_l", "shank_l", ... -> (T, 3) unit source segment directions
    meta: dict


def build_targets(joints: np.ndarray, cfg: RetargetConfig, geom: MyoLegGeometry | None = None) -> Targets:
    """Scaled, calibrated, floor-aligned MyoLeg targets from SMPL-layout joints (T, 24, 3) z-up at cfg.fps."""
    geom = geom or myoleg_geometry()
    joints, tilt = level_joints(joints, cfg.fps, cfg)
    raw_toe = {s: joints[:, SMPL_INDEX[f"{_SMPL_SIDE[s]}_foot"]] for s in SIDES}
    joints = lowpass(joints, cfg.fps, cfg.lowpass_hz)
    J = lambda name: joints[:, SMPL_INDEX[name]]  # noqa: E731
    hip = {s: J(f"{_SMPL_SIDE[s]}_hip") for s in SIDES}
    knee = {s: J(f"{_SMPL_SIDE[s]}_knee") for s in SIDES}
    ankle = {s: J(f"{_SMPL_SIDE[s]}_ankle") for s in SIDES}
    toe = {s: J(f"{_SMPL_SIDE[s]}_foot") for s in SIDES}
    seg = lambda a, b: float(np.median(np.linalg.norm(b - a, axis=-1)))  # noqa: E731
    src_thigh = np.mean([seg(hip[s], knee[s]) for s in SIDES])
    src_shank = np.mean([seg(knee[s], ankle[s]) for s in SIDES])
    src_foot = np.mean([seg(ankle[s], toe[s]) for s in SIDES])
    if min(src_thigh, src_shank, src_foot) < 1e-3:
        raise InputError("source clip", "degenerate leg: a thigh, shank or foot segment has zero length", field="joints")
    leg_scale = (geom.thigh + geom.shank) / (src_thigh + src_shank)
    if cfg.per_segment_scaling:
        length = {"thigh": geom.thigh, "shank": geom.shank, "foot": geom.foot}
    else:
        length = {"thigh": src_thigh * leg_scale, "shank": src_shank * leg_scale, "foot": src_foot * leg_scale}

    # Pelvis: lateral axis from the hip joints, level (the hip line fixes yaw and roll; pitch is
    # not observable from hip centres and is left upright).
    frame = frame_from_left_up(hip["l"] - hip["r"], np.broadcast_to([0.0, 0.0, 1.0], hip["l"].shape))
    root_rot = frame @ _FLU_TO_ROOT
    mid = leg_scale * 0.5 * (hip["l"] + hip["r"])
    root_pos = mid - np.einsum("tij,j->ti", root_rot, geom.hip_mid)

    body: dict[str, np.ndarray] = {}
    knee_q, knee_geo, pitch_shift, ground, planted = {}, {}, {}, {}, {}
    for s in SIDES:
        h = root_pos + np.einsum("tij,j->ti", root_rot, geom.hip_offset[s])
        k = h + length["thigh"] * normalize(knee[s] - hip[s])
        a = k + length["shank"] * normalize(ankle[s] - knee[s])
        f = toe[s] - ankle[s]
        heading = foot_heading(f, cfg.fps, cfg.foot_heading_sigma_s, frame[:, :, 0])
        if cfg.toe_calibration:
            az = ankle[s][:, 2]
            flat = az <= np.percentile(az, 10.0) + cfg.flat_foot_band
            pitch = sagittal_pitch(f, heading)
            pitch_shift[s] = float(np.clip(np.median(pitch[flat]) - geom.foot_pitch_flat, -0.6, 0.6))
        else:
            pitch_shift[s] = 0.0
        d = pitch_foot(f, heading, pitch_shift[s])
        body[f"tibia_{s}"], body[f"talus_{s}"], body[f"toes_{s}"] = k, a, a + length["foot"] * d
        knee_geo[s] = _angle(knee[s] - hip[s], ankle[s] - knee[s])
        knee_q[s] = knee_coordinate_from_geometric(knee_geo[s], geom)
        # Toe height above this foot's own floor (toe markers differ in height between feet).
        planted[s] = planted_points(raw_toe[s], cfg.fps)
        ground[s] = float(np.median(raw_toe[s][planted[s], 2]) if planted[s].sum() >= 5
                          else np.percentile(raw_toe[s][:, 2], cfg.ground_percentile))
    # Floor: the lower toe sits on the ground in stance; put it at MyoLeg's flat-foot toes height.
    low_toe = np.minimum(body["toes_l"][:, 2], body["toes_r"][:, 2])
    dz = geom.toes_flat_z - float(np.percentile(low_toe, cfg.ground_percentile))
    shift = np.array([0.0, 0.0, dz])
    root_pos = root_pos + shift
    for name in list(body):
        body[name] = body[name] + shift
    body["pelvis"] = root_pos.copy()  # the pelvis body origin coincides with the root origin
    pelvis_rot = root_rot @ geom.pelvis_in_root
    # The source's own toes on MyoLeg's floor (each at toes_flat_z when planted), so quality
    # measures source and retargeted stance with one threshold.
    on_floor = lambda p, s: np.c_[leg_scale * p[:, :2], geom.toes_flat_z + leg_scale * (p[:, 2] - ground[s])]  # noqa: E731
    src_toes = {s: on_floor(raw_toe[s], s) for s in SIDES}
    if cfg.lock_planted_toes:
        for s in SIDES:
            c = planted_toe_correction(body[f"toes_{s}"], on_floor(toe[s], s), planted[s])
            body[f"toes_{s}"] = body[f"toes_{s}"] + c
            body[f"talus_{s}"] = body[f"talus_{s}"] + cfg.lock_talus_share * c
    meta = {"ground_tilt_deg": tilt, "leg_scale": leg_scale, "source_thigh_m": src_thigh, "source_shank_m": src_shank,
            "source_foot_m": src_foot, "toe_pitch_shift_deg_l": np.rad2deg(pitch_shift["l"]),
            "toe_pitch_shift_deg_r": np.rad2deg(pitch_shift["r"]), "floor_shift_m": dz}
    segments = {f"{n}_{s}": normalize(b - a) for s in SIDES for n, a, b in
                (("thigh", hip[s], knee[s]), ("shank", knee[s], ankle[s]))}
    return Targets(root_pos, root_rot, pelvis_rot, body, knee_q, knee_geo, src_toes, segments, meta)


# ------------------------------------------------------------------------------------------------
# IK
# ------------------------------------------------------------------------------------------------


@lru_cache(maxsize=4)
def ik_model(coupled_limit_margin: float, joint_limit_margin: float):
    """MyoLeg for IK: no equality constraints (the knee coordinates are set, not solved) and
    widened ranges for the frozen knee coordinates, whose own ranges are too tight for a QP."""
    spec = load_myoleg_spec()
    for eq in list(spec.equalities):
        spec.delete(eq)
    frozen = set(COUPLED_KNEE_JOINTS) | set(KNEE_FLEXION_JOINTS)
    for name in JOINT_NAMES:
        j = spec.joint(name)
        margin = coupled_limit_margin if name in frozen else joint_limit_margin
        if margin:
            j.range = [j.range[0] - margin, j.range[1] + margin]
    return spec.compile()


@lru_cache(maxsize=1)
def _ik_terms():
    """mink task/limit classes of this retargeter (defined lazily: mink takes ~1 s to import)."""
    import mink
    import mujoco

    class PointsTask(mink.Task):
        """World positions of body origins plus, per foot, a level-sole row, in one task.

        One stacked task instead of a FrameTask per body: the position targets need no rotation
        (a FrameTask would leak rotation error unless its target followed the body's current
        rotation every iteration), and one Jacobian pass is cheaper in Python. A sole row is the
        world height of the foot's lateral axis: the talus and toes positions fix the foot's
        direction but not its roll about it, which otherwise drifts to the subtalar limits and
        digs one edge of the foot into the floor.
        """

        def __init__(self, model, bodies: tuple[str, ...], costs: np.ndarray, soles: dict, sole_cost: float):
            self.model = model
            self.ids = np.array([model.body(b).id for b in bodies])
            self.sole_ids = np.array([model.body(b).id for b in soles])
            self.sole_axes = np.array(list(soles.values()))  # lateral axis in each sole body's frame
            cost = np.concatenate([np.repeat(costs, 3), np.full(len(soles), sole_cost)])
            super().__init__(cost=cost)
            self.targets = np.zeros((len(bodies), 3))
            self._jp = np.zeros((3, model.nv))
            self._jr = np.zeros((3, model.nv))

        def compute_error(self, configuration) -> np.ndarray:
            d = configuration.data
            pos = (d.xpos[self.ids] - self.targets).ravel()
            axes = np.einsum("bij,bj->bi", d.xmat[self.sole_ids].reshape(-1, 3, 3), self.sole_axes)
            return np.concatenate([pos, axes[:, 2]])

        def compute_jacobian(self, configuration) -> np.ndarray:
            m, d = self.model, configuration.data
            n = len(self.ids)
            J = np.empty((3 * n + len(self.sole_ids), m.nv))
            for i, b in enumerate(self.ids):
                mujoco.mj_jacBody(m, d, J[3 * i:3 * i + 3], None, b)
            for i, b in enumerate(self.sole_ids):
                mujoco.mj_jacBody(m, d, None, self._jr, b)
                axis = d.xmat[b].reshape(3, 3) @ self.sole_axes[i]
                # d(axis_z)/dt = (omega x axis)_z = omega . (axis x z) = a_y omega_x - a_x omega_y
                J[3 * n + i] = axis[1] * self._jr[0] - axis[0] * self._jr[1]
            return J

    class FloorLimit(mink.Limit):
        """Foot geoms stay above the floor: z_low + J_z dq >= margin for each geom's lowest point.

        Only geoms within `activation` of the floor enter the QP, so swing frames add no rows.
        """

        def __init__(self, model, geoms: list[int], margin: float, activation: float = 0.05):
            self.model, self.margin, self.activation = model, margin, activation
            self.geoms = np.array(geoms)
            self.bodies = model.geom_bodyid[self.geoms]
            self._jp = np.zeros((3, model.nv))

        def compute_qp_inequalities(self, configuration, dt):
            m, d = self.model, configuration.data
            points = lowest_geom_points(m, d, self.geoms)
            active = np.flatnonzero(points[:, 2] <= self.activation)
            if len(active) == 0:
                return mink.Constraint()
            G = np.empty((len(active), m.nv))
            for row, i in enumerate(active):
                mujoco.mj_jac(m, d, self._jp, None, points[i], self.bodies[i])
                G[row] = -self._jp[2]
            return mink.Constraint(G=G, h=points[active, 2] - self.margin)

        def lowest(self, configuration) -> float:
            """Lowest foot-geom height now (m)."""
            return float(lowest_geom_points(self.model, configuration.data, self.geoms)[:, 2].min())

    return PointsTask, FloorLimit


def lowest_geom_points(model, data, geoms: np.ndarray) -> np.ndarray:
    """World points (n, 3) of lowest z on sphere, capsule or box geoms (as `_lowest_geom_z`)."""
    p = data.geom_xpos[geoms].copy()
    R = data.geom_xmat[geoms]  # (n, 9) row-major
    size, typ = model.geom_size[geoms], model.geom_type[geoms]
    cap, box = typ == 3, typ == 4
    if cap.any():  # the lower end of the segment, then the radius
        axis = R[cap][:, 2::3] * size[cap, 1:2]
        p[cap] -= np.sign(axis[:, 2:3]) * axis
    if box.any():  # the corner against the z axis
        Rb = R[box].reshape(-1, 3, 3)
        p[box] += np.einsum("nij,nj->ni", Rb, -np.sign(Rb[:, 2, :]) * size[box])
    p[~box, 2] -= size[~box, 0]
    return p


def sole_axes(model) -> dict:
    """Per foot, the calcn body's lateral axis (in its own frame) that is horizontal at qpos0's flat sole."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    out = {}
    for s in SIDES:
        f = data.xpos[model.body(f"toes_{s}").id] - data.xpos[model.body(f"talus_{s}").id]
        lateral = normalize(np.cross([0.0, 0.0, 1.0], f))
        out[f"calcn_{s}"] = data.xmat[model.body(f"calcn_{s}").id].reshape(3, 3).T @ lateral
    return out


class _Solver:
    """mink IK state for one process: model, tasks and a warm start carried across frames."""

    POINT_BODIES = IK_BODIES[1:] + tuple(f"tibia_{s}" for s in SIDES)

    def __init__(self, cfg: RetargetConfig):
        import mink

        self.mink, self.cfg = mink, cfg
        self.model = ik_model(cfg.coupled_limit_margin, cfg.joint_limit_margin)
        self.conf = mink.Configuration(self.model)
        m = self.model
        self.qadr = {n: int(m.jnt_qposadr[m.joint(n).id]) for n in JOINT_NAMES}
        self.polys = knee_coupling_polynomials(myoleg_model())
        frozen = [int(m.jnt_dofadr[m.joint(n).id]) for n in COUPLED_KNEE_JOINTS + KNEE_FLEXION_JOINTS]
        PointsTask, FloorLimit = _ik_terms()
        self.pelvis = mink.FrameTask("pelvis", "body", cfg.pelvis_position_cost, cfg.pelvis_orientation_cost)
        costs = np.array([cfg.foot_cost if b in IK_BODIES else cfg.knee_cost for b in self.POINT_BODIES])
        self.points = PointsTask(m, self.POINT_BODIES, costs, sole_axes(m) if cfg.sole_cost > 0 else {}, cfg.sole_cost)
        posture = mink.PostureTask(m, cost=cfg.posture_cost)
        posture.set_target(m.qpos0)
        self.tasks = [self.pelvis, self.points, posture]
        self.limits = [mink.ConfigurationLimit(m)]
        self.floor = None
        if cfg.floor_constraint:
            self.floor = FloorLimit(m, [g for s in SIDES for g in myoleg_geometry().foot_geoms[s]], cfg.floor_margin)
            self.limits.append(self.floor)
        self.constraints = [mink.DofFreezingTask(m, dof_indices=frozen)]

    def _step(self) -> None:
        cfg = self.cfg
        v = self.mink.solve_ik(self.conf, self.tasks, 1.0, cfg.solver, damping=cfg.damping,
                               limits=self.limits, constraints=self.constraints)
        self.conf.integrate_inplace(v, 1.0)

    def solve(self, tg: Targets) -> np.ndarray:
        """IK for every frame -> qpos (T, nq) of the IK model (same layout as MyoLeg)."""
        mink, cfg = self.mink, self.cfg
        T = tg.root_pos.shape[0]
        root_quat = continuous_quats(matrix_to_quat(tg.root_rot))
        targets = np.stack([tg.body[b] for b in self.POINT_BODIES], axis=1)
        # Per frame the root starts at its target and the knee coordinates are set (frozen).
        start = np.tile(self.model.qpos0, (T, 1))
        start[:, 0:3], start[:, 3:7] = tg.root_pos, root_quat
        set_knee_coordinates(start, self.qadr, tg.knee_q, self.polys)
        fixed = np.r_[0:7, [self.qadr[n] for n in COUPLED_KNEE_JOINTS + KNEE_FLEXION_JOINTS]]
        q = self.model.qpos0.copy()
        out = np.empty((T, self.model.nq))
        for t in range(T):
            q[fixed] = start[t, fixed]
            self.conf.update(q)
            self.pelvis.set_target(mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(tg.pelvis_rot[t]), tg.body["pelvis"][t]))
            self.points.targets = targets[t]
            for _ in range(cfg.first_frame_iterations if t == 0 else cfg.iterations):
                self._step()
            # The floor inequality is linear: a fast-rotating foot (toe-off) can end a few mm
            # below it after the last step. Rare, so iterate on only where that happens.
            extra = cfg.floor_extra_iterations if self.floor is not None else 0
            while extra > 0 and self.floor.lowest(self.conf) < -cfg.floor_tolerance:
                self._step()
                extra -= 1
            q = self.conf.q.copy()
            out[t] = q
        return out


@lru_cache(maxsize=4)
def _solver(cfg_items: tuple) -> _Solver:
    return _Solver(RetargetConfig(**dict(cfg_items)))


def _cfg_key(cfg: RetargetConfig) -> tuple:
    return tuple(sorted(asdict(cfg).items()))


# ------------------------------------------------------------------------------------------------
# Clips
# ------------------------------------------------------------------------------------------------


def retarget_clip(clip: SourceClip, cfg: RetargetConfig = RetargetConfig()) -> tuple[MotionClip, dict]:
    """One source clip -> (MyoLeg MotionClip at cfg.fps, per-clip quality row)."""
    from uniexo.motion.kinematics import complete_motion
    from uniexo.motion.quality import clip_quality

    clip.validate()
    geom = myoleg_geometry()
    if clip.joints is not None:
        joints = resample_positions(clip.joints, clip.fps, cfg.fps)
        tg = build_targets(joints, cfg, geom)
        qpos = _solver(_cfg_key(cfg)).solve(tg)
        root_pos, root_quat = qpos[:, 0:3], continuous_quats(qpos[:, 3:7])
        q = qpos[:, [_solver(_cfg_key(cfg)).qadr[n] for n in JOINT_NAMES]]
        src_knee, src_toes, src_seg = tg.knee_geo_src, tg.source_toes, tg.source_segments
        targets, meta = tg.body, tg.meta
    else:
        root_pos, root_quat, q = _from_angles(clip, cfg, geom)
        src_knee, src_toes, src_seg, targets, meta = None, None, None, None, {}
    T = q.shape[0]
    motion = complete_motion(clip.clip_id, np.full(T, clip.skill, dtype=object), root_pos, root_quat, q, fps=cfg.fps)
    row = clip_quality(motion, clip, targets, src_knee, cfg, geom, source_toes=src_toes, source_segments=src_seg)
    row.update({k: float(v) for k, v in meta.items()})
    return motion.check(clip.path), row


def _from_angles(clip: SourceClip, cfg: RetargetConfig, geom: MyoLegGeometry):
    """MyoSkeleton angles -> (root_pos, root_quat, q) at cfg.fps, knee couplings applied, on the floor."""
    import mujoco

    model = myoleg_model()
    polys = knee_coupling_polynomials(model)
    root_pos = resample_positions(clip.root_pos, clip.fps, cfg.fps)
    root_quat = continuous_quats(resample_quats(continuous_quats(clip.root_quat), clip.fps, cfg.fps))
    T = root_pos.shape[0]
    col = {n: i for i, n in enumerate(JOINT_NAMES)}
    q = np.zeros((T, len(JOINT_NAMES)))
    for name in INDEPENDENT_JOINTS:
        q[:, col[name]] = resample_positions(clip.joint_angles[name], clip.fps, cfg.fps)
    rng = {n: model.jnt_range[model.joint(n).id] for n in KNEE_FLEXION_JOINTS}
    knee = {s: np.clip(q[:, col[f"knee_angle_{s}"]], *rng[f"knee_angle_{s}"]) for s in SIDES}
    set_knee_coordinates(q, col, knee, polys)
    # Floor: as for joint-position sources, the lower toe in stance at the flat-foot toes height.
    data = mujoco.MjData(model)
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in JOINT_NAMES])
    toes = [model.body(f"toes_{s}").id for s in SIDES]
    low = np.empty(T)
    for t in range(T):
        data.qpos[0:3], data.qpos[3:7], data.qpos[qadr] = root_pos[t], root_quat[t], q[t]
        mujoco.mj_kinematics(model, data)
        low[t] = data.xpos[toes, 2].min()
    root_pos = root_pos + np.array([0.0, 0.0, geom.toes_flat_z - np.percentile(low, cfg.ground_percentile)])
    return root_pos, root_quat, q


def _work(args) -> tuple[MotionClip | None, dict | None, tuple[str, str, str | None] | None]:
    """Retarget one clip in a worker; failures come back as (where, problem, field), not raised."""
    clip, cfg = args
    try:
        motion, row = retarget_clip(clip, cfg)
        return motion, row, None
    except InputError as exc:
        return None, None, (exc.where, f"clip {clip.clip_id}: {exc.problem}", exc.field)
    except Exception as exc:  # a solver failure on one clip must name the clip
        return None, None, (clip.path, f"clip {clip.clip_id}: retargeting failed: {exc.__class__.__name__}: {exc}", None)


def retarget_clips(clips: list[SourceClip], cfg: RetargetConfig = RetargetConfig(), *, workers: int = 1,
                   on_bad_clip: Literal["error", "skip"] = "error", progress: bool = True):
    """Retarget clips (in order) over `workers` processes -> (motions, quality DataFrame, skipped).

    skipped: list of (clip path/id, message) for clips that failed with on_bad_clip="skip";
    with "error" the first failure raises InputError naming the file.
    """
    import pandas as pd

    if on_bad_clip not in ("error", "skip"):
        raise InputError("retarget", f"on_bad_clip must be 'error' or 'skip', got {on_bad_clip!r}", field="on_bad_clip")
    jobs = [(c, cfg) for c in clips]
    results: list = [None] * len(jobs)
    bar = _progress(progress, len(jobs))
    workers = max(1, min(int(workers), len(jobs)))
    if workers == 1:
        it = map(_work, jobs)
        pool = None
    else:
        pool = mp.get_context("fork").Pool(workers)
        it = pool.imap(_work, jobs, chunksize=1)
    try:
        for i, res in enumerate(it):
            results[i] = res
            motion, row, err = res
            if err is not None and on_bad_clip == "error":
                raise InputError(err[0], err[1], field=err[2])
            msg = (f"skipped {clips[i].clip_id}: {err[1]}" if err else
                   f"{clips[i].clip_id}: {row['frames']} frames, feet {row['ik_residual_feet_mm_mean']:.1f} mm")
            log.info("retarget %d/%d %s", i + 1, len(jobs), msg)
            if bar is not None:
                bar[0].update(bar[1], advance=1, description=f"retarget {clips[i].clip_id}")
    finally:
        if pool is not None:
            pool.terminate()
        if bar is not None:
            bar[0].stop()
    motions = [r[0] for r in results if r[2] is None]
    rows = [r[1] for r in results if r[2] is None]
    skipped = [(clips[i].path, str(InputError(*r[2][:2], field=r[2][2]))) for i, r in enumerate(results) if r[2] is not None]
    return motions, pd.DataFrame(rows), skipped


def _progress(enabled: bool, total: int):
    if not enabled or total == 0:
        return None
    from rich.progress import Progress

    bar = Progress(transient=True)
    task = bar.add_task("retarget", total=total)
    bar.start()
    return bar, task


def retarget_files(paths: list[str | Path], skill: str | None = None, cfg: RetargetConfig = RetargetConfig(), *,
                   on_bad_clip: Literal["error", "skip"] = "error", workers: int = 1, progress: bool = True):
    """Load (auto-detecting the format) and retarget files -> (motions, quality DataFrame, skipped).

    A file that cannot be loaded is, like a clip that cannot be retargeted, an InputError naming
    the file, or an entry of `skipped` with on_bad_clip="skip". Clip ids are the file stems,
    made unique with the parent folder's name where two files share a stem.
    """
    from uniexo.motion.loaders import load_source

    paths = [Path(p) for p in paths]
    stems = Counter(p.stem for p in paths)
    clips: list[SourceClip] = []
    skipped: list[tuple[str, str]] = []
    for p in paths:
        clip_id = p.stem if stems[p.stem] == 1 else f"{p.parent.name}_{p.stem}"
        try:
            clips.extend(load_source(p, skill=skill, clip_id=clip_id))
        except InputError as exc:
            if on_bad_clip == "error":
                raise
            log.warning("skipping %s: %s", p, exc)
            skipped.append((str(p), str(exc)))
    motions, quality, bad = retarget_clips(clips, cfg, workers=workers, on_bad_clip=on_bad_clip, progress=progress)
    return motions, quality, skipped + bad
