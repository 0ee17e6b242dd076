"""IK targets from SMPL-layout joint positions: the source rebuilt with MyoLeg's segment lengths,
pelvis frame from the hips, feet calibrated and put on MyoLeg's floor."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uniexo.errors import InputError
from uniexo.motion.kinematics import segment_angle
from uniexo.motion.retarget.cleanup import level_joints, lowpass, planted_points, planted_toe_correction
from uniexo.motion.retarget.config import RetargetConfig
from uniexo.motion.retarget.foot import foot_heading, pitch_foot, sagittal_pitch
from uniexo.motion.retarget.geometry import SIDES, MyoLegGeometry, knee_coordinate_from_geometric, myoleg_geometry
from uniexo.motion.skeleton import SMPL_INDEX
from uniexo.motion.transforms import frame_from_left_up, normalize

_SMPL_SIDE = {"l": "left", "r": "right"}
# Model root axes in terms of the (forward, left, up) frame: x_root = left, y_root = -forward, z_root = up.
_FLU_TO_ROOT = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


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
        raise InputError(
            "source clip", "degenerate leg: a thigh, shank or foot segment has zero length", field="joints"
        )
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
        knee_geo[s] = segment_angle(knee[s] - hip[s], ankle[s] - knee[s])
        knee_q[s] = knee_coordinate_from_geometric(knee_geo[s], geom)
        # Toe height above this foot's own floor (toe markers differ in height between feet).
        planted[s] = planted_points(raw_toe[s], cfg.fps)
        ground[s] = float(
            np.median(raw_toe[s][planted[s], 2])
            if planted[s].sum() >= 5
            else np.percentile(raw_toe[s][:, 2], cfg.ground_percentile)
        )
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
    meta = {
        "ground_tilt_deg": tilt,
        "leg_scale": leg_scale,
        "source_thigh_m": src_thigh,
        "source_shank_m": src_shank,
        "source_foot_m": src_foot,
        "toe_pitch_shift_deg_l": np.rad2deg(pitch_shift["l"]),
        "toe_pitch_shift_deg_r": np.rad2deg(pitch_shift["r"]),
        "floor_shift_m": dz,
    }
    segments = {
        f"{n}_{s}": normalize(b - a)
        for s in SIDES
        for n, a, b in (("thigh", hip[s], knee[s]), ("shank", knee[s], ankle[s]))
    }
    return Targets(root_pos, root_rot, pelvis_rot, body, knee_q, knee_geo, src_toes, segments, meta)
