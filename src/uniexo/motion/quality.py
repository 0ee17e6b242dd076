"""Per-clip retargeting quality: IK residuals, foot penetration and sliding, knee angle error, heading.

Every number is measured on the final MotionClip (FK of its joint angles), so it describes the
reference the policy will imitate, not an intermediate IK state.
"""

from __future__ import annotations

import numpy as np

from uniexo.model.myoleg import JOINT_NAMES, TRACKED_BODIES, myoleg_model
from uniexo.motion.kinematics import (
    SIDES,
    fk_trajectory,
    geom_frames,
    lowest_geom_points,
    model_heading,
    myoleg_qpos,
    segment_angle,
)
from uniexo.motion.resample import resample_positions

RESIDUAL_BODIES = ("pelvis", "talus_l", "talus_r", "toes_l", "toes_r")
FEET = ("talus_l", "talus_r", "toes_l", "toes_r")
MIN_STANCE_FRAMES = 5
HEADING_WINDOW_S = 1.0
# Columns every row has, in order (the CLI's quality.parquet and the stage's report).
COLUMNS = (
    ["clip", "skill", "source", "frames", "duration_s"]
    + [f"ik_residual_{b}_mm_{s}" for b in RESIDUAL_BODIES for s in ("mean", "p95")]
    + [
        "ik_residual_feet_mm_mean",
        "ik_residual_feet_mm_p95",
        "foot_penetration_mm_max",
        "stance_foot_sliding_mm",
        "stance_phases",
        "source_stance_foot_sliding_mm",
        "source_stance_phases",
        "knee_angle_error_deg_mean",
        "knee_angle_error_deg_max",
        "thigh_direction_error_deg_mean",
        "thigh_direction_error_deg_max",
        "shank_direction_error_deg_mean",
        "shank_direction_error_deg_max",
        "heading_change_deg",
    ]
)


def _fk_extras(motion, geom) -> tuple[np.ndarray, dict]:
    """Per frame: lowest foot-geom z per side (T, 2), and femur/tibia/talus positions per side."""
    model = myoleg_model()
    names = [f"{b}_{s}" for b in ("femur", "tibia", "talus") for s in SIDES]
    geoms = {s: np.asarray(geom.foot_geoms[s], dtype=np.int64) for s in SIDES}
    all_geoms = np.concatenate([geoms[s] for s in SIDES])
    bodies = np.concatenate([[model.body(n).id for n in names], model.geom_bodyid[all_geoms]])
    xpos, xmat = fk_trajectory(model, myoleg_qpos(motion.root_pos, motion.root_quat, motion.q, model), bodies)
    k = len(names)
    gpos, gmat = geom_frames(model, all_geoms, xpos[:, k:], xmat[:, k:])
    z = lowest_geom_points(model, all_geoms, gpos, gmat)[..., 2]
    split = np.cumsum([len(geoms[s]) for s in SIDES])[:-1]
    low = np.stack([part.min(axis=1) for part in np.split(z, split, axis=1)], axis=1)
    return low, {n: xpos[:, i] for i, n in enumerate(names)}


def stance_phases(height: np.ndarray, threshold: float, min_frames: int = MIN_STANCE_FRAMES) -> list[tuple[int, int]]:
    """[start, stop) runs where height < threshold lasting at least min_frames."""
    low = np.concatenate([[False], height < threshold, [False]])
    edges = np.flatnonzero(np.diff(low.astype(np.int8)))
    return [(s, e) for s, e in zip(edges[::2], edges[1::2]) if e - s >= min_frames]


def sliding_mm(toes_xy: np.ndarray, toes_z: np.ndarray, threshold: float) -> tuple[float, int]:
    """Mean horizontal path length (mm) of the toes body over its stance phases, and their count."""
    slides = [
        float(np.sum(np.linalg.norm(np.diff(toes_xy[s:e], axis=0), axis=1)))
        for s, e in stance_phases(toes_z, threshold)
    ]
    return (1000.0 * float(np.mean(slides)) if slides else float("nan")), len(slides)


def _sliding(toes: dict, threshold: float) -> tuple[float, int]:
    """Mean toes path length (mm) per stance phase over both feet, and the number of phases."""
    total, phases = 0.0, 0
    for xyz in toes.values():
        mm, n = sliding_mm(xyz[:, :2], xyz[:, 2], threshold)
        if n:
            total, phases = total + mm * n, phases + n
    return (total / phases if phases else float("nan")), int(phases)


def heading_change_deg(yaw: np.ndarray, fps: float, window_s: float = HEADING_WINDOW_S) -> float:
    """Net heading change (deg): mean unwrapped yaw over the last window minus over the first.

    The pelvis yaw oscillates with each stride (+-20 deg in CMU 02_01), so end-point differences of
    a straight walk read tens of degrees; averaging over about a gait cycle (or a third of a
    short clip) cancels the oscillation and keeps a turn's full angle where it happens mid-clip.
    """
    y = np.unwrap(np.asarray(yaw, dtype=np.float64))
    w = int(max(1, min(round(window_s * fps), len(y) // 3)))
    return float(np.rad2deg(y[-w:].mean() - y[:w].mean()))


def clip_quality(
    motion,
    clip,
    targets: dict | None,
    source_knee: dict | None,
    cfg,
    geom,
    source_toes: dict | None = None,
    source_segments: dict | None = None,
) -> dict:
    """Quality row of one retargeted clip (see COLUMNS). IK residuals are NaN for joint-angle
    sources, which have no IK.

    IK residuals are against the IK targets: the levelled, 8 Hz-filtered source rebuilt with
    MyoLeg's segment lengths (every segment keeps the source direction), the foot's direction
    turned toe-up by one constant angle per foot (the toe calibration), planted toes moving as
    the source toe does. Nothing in them depends on what MyoLeg can reach. Penetration: lowest foot
    collision geom below z = 0. Sliding: mean
    toes path length per stance phase (toes within `cfg.stance_height` of their flat-foot
    height for >= 5 frames), for the retargeted clip and, with the same threshold, for the
    source's own toe joint (levelled, scaled, each foot's planted height at the flat-foot one).
    Knee angle error: the final pose's geometric thigh/shank angle (FK femur/tibia/talus) minus
    the source's; the knee is set from the source, so this is non-zero only where the source
    leaves MyoLeg's knee range or the angle-to-coordinate table is off. Thigh/shank direction
    errors: angle between the final pose's segments and the source's, the part of the leg the
    IK decides (the knees are only weakly tracked).
    """
    T = motion.num_frames
    row: dict = {
        "clip": motion.clip_id,
        "skill": clip.skill,
        "source": clip.source,
        "frames": int(T),
        "duration_s": float(motion.time[-1] - motion.time[0]),
    }
    idx = {b: i for i, b in enumerate(TRACKED_BODIES)}
    res = {}
    for b in RESIDUAL_BODIES:
        if targets is None:
            r = np.full(T, np.nan)
        else:
            r = 1000.0 * np.linalg.norm(motion.body_pos[:, idx[b]] - targets[b], axis=1)
        res[b] = r
        row[f"ik_residual_{b}_mm_mean"] = float(np.mean(r))
        row[f"ik_residual_{b}_mm_p95"] = float(np.percentile(r, 95))
    feet = np.concatenate([res[b] for b in FEET])
    row["ik_residual_feet_mm_mean"] = float(np.mean(feet))
    row["ik_residual_feet_mm_p95"] = float(np.percentile(feet, 95))

    low, pts = _fk_extras(motion, geom)
    row["foot_penetration_mm_max"] = float(max(0.0, -1000.0 * low.min()))
    threshold = geom.toes_flat_z + cfg.stance_height
    row["stance_foot_sliding_mm"], row["stance_phases"] = _sliding(
        {s: motion.body_pos[:, idx[f"toes_{s}"]] for s in SIDES}, threshold
    )
    if source_toes is not None:
        row["source_stance_foot_sliding_mm"], row["source_stance_phases"] = _sliding(source_toes, threshold)
    else:
        row["source_stance_foot_sliding_mm"], row["source_stance_phases"] = float("nan"), 0

    if source_knee is not None:
        err = np.concatenate(
            [
                np.abs(
                    segment_angle(pts[f"tibia_{s}"] - pts[f"femur_{s}"], pts[f"talus_{s}"] - pts[f"tibia_{s}"])
                    - source_knee[s]
                )
                for s in SIDES
            ]
        )
    else:
        col = {n: i for i, n in enumerate(JOINT_NAMES)}

        err = np.concatenate(
            [
                np.abs(
                    motion.q[:, col[f"knee_angle_{s}"]]
                    - resample_positions(clip.joint_angles[f"knee_angle_{s}"], clip.fps, cfg.fps)
                )
                for s in SIDES
            ]
        )
    row["knee_angle_error_deg_mean"] = float(np.rad2deg(err.mean()))
    row["knee_angle_error_deg_max"] = float(np.rad2deg(err.max()))
    for seg, (a, b) in (("thigh", ("femur", "tibia")), ("shank", ("tibia", "talus"))):
        if source_segments is None:
            row[f"{seg}_direction_error_deg_mean"] = row[f"{seg}_direction_error_deg_max"] = float("nan")
            continue
        e = np.rad2deg(
            np.concatenate(
                [segment_angle(pts[f"{b}_{s}"] - pts[f"{a}_{s}"], source_segments[f"{seg}_{s}"]) for s in SIDES]
            )
        )
        row[f"{seg}_direction_error_deg_mean"], row[f"{seg}_direction_error_deg_max"] = float(e.mean()), float(e.max())
    row["heading_change_deg"] = heading_change_deg(model_heading(motion.root_quat), cfg.fps)
    return row
