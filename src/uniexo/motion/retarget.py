"""Retargeting source clips to MyoLeg references at 100 Hz (paper Sec. II-A, "Reference motion").

Joint-position sources (BVH, SMPL npz, synthetic): the source legs are rebuilt with MyoLeg's
segment lengths (hip width, thigh, shank, foot: per-segment scaling keeps each segment's direction
and gives 1-2 mm foot residuals where one uniform scale is 3-4x worse), the foot segment's pitch
is calibrated so a flat stance foot is flat in MyoLeg too (CMU ankles sit ~8 cm above the toe in
stance, MyoLeg's talus 4.4 cm), and the clip is put on the floor. Then mink IK on MyoLeg matches
the pelvis and the four foot bodies; the knee flexion comes from the source thigh/shank angle
(not from knee positions, which produce a crouch: paper) and the coupled knee coordinates from
the model's polynomials, both frozen in the QP; a weak knee-position task fixes each leg's free
hip-rotation. Body positions are then recomputed by FK so positions and angles agree.
Joint-angle sources (MyoSkeleton): angles used directly, positions from FK.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
from collections import Counter
from dataclasses import asdict, dataclass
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

log = logging.getLogger(__name__)

SIDES = ("l", "r")
_SMPL_SIDE = {"l": "left", "r": "right"}
IK_BODIES = ("pelvis", "talus_l", "talus_r", "toes_l", "toes_r")
# Model root axes in terms of the (forward, left, up) frame: x_root = left, y_root = -forward, z_root = up.
_FLU_TO_ROOT = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@dataclass
class RetargetConfig:
    """IK settings. Smoke and paper profiles share these values (quality does not depend on data size)."""

    solver: str = "daqp"  # qpsolvers backend
    iterations: int = 3  # solver iterations per frame (warm-started from the previous frame)
    first_frame_iterations: int = 40
    damping: float = 1e-4  # Levenberg-Marquardt damping of the QP
    pelvis_position_cost: float = 1.0
    pelvis_orientation_cost: float = 1.0
    foot_cost: float = 1.0  # talus and toes position tasks
    knee_cost: float = 0.05  # weak knee-position task: resolves each leg's hip rotation
    posture_cost: float = 1e-3  # keeps otherwise free coordinates (mtp) near neutral
    coupled_limit_margin: float = 0.1  # widening (rad or m) of the frozen knee coordinates' ranges
    joint_limit_margin: float = 0.0  # widening (rad) of the other joints' ranges
    per_segment_scaling: bool = True  # False: one uniform scale (leg length) for the whole skeleton
    toe_calibration: bool = True
    flat_foot_band: float = 0.01  # m above a foot's lowest ankle height that counts as flat-foot stance
    ground_percentile: float = 5.0  # percentile of the lower toe height taken as the floor
    stance_height: float = 0.01  # m above the flat-foot toes height that counts as stance (quality)
    fps: float = TARGET_FPS

    @classmethod
    def from_dict(cls, values: dict, where: str = "params.yaml [retarget.ik]") -> "RetargetConfig":
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(values) - known)
        if unknown:
            raise InputError(where, f"unknown retarget settings {unknown}; known: {sorted(known)}", field=unknown[0])
        return cls(**values)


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


@dataclass
class Targets:
    root_pos: np.ndarray  # (T, 3)
    root_rot: np.ndarray  # (T, 3, 3)
    pelvis_rot: np.ndarray  # (T, 3, 3)
    body: dict  # IK body name (and "tibia_l/r") -> (T, 3) target positions
    knee_q: dict  # side -> (T,) MyoLeg knee_angle
    knee_geo_src: dict  # side -> (T,) source thigh/shank angle (rad)
    meta: dict


def build_targets(joints: np.ndarray, cfg: RetargetConfig, geom: MyoLegGeometry | None = None) -> Targets:
    """Scaled, calibrated, floor-aligned MyoLeg targets from SMPL-layout joints (T, 24, 3) z-up."""
    geom = geom or myoleg_geometry()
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
    knee_q, knee_geo = {}, {}
    pitch_shift = {}
    for s in SIDES:
        h = root_pos + np.einsum("tij,j->ti", root_rot, geom.hip_offset[s])
        k = h + length["thigh"] * normalize(knee[s] - hip[s])
        a = k + length["shank"] * normalize(ankle[s] - knee[s])
        f = toe[s] - ankle[s]
        horiz = np.linalg.norm(f[:, :2], axis=1)
        pitch = np.arctan2(-f[:, 2], horiz)
        if cfg.toe_calibration:
            az = ankle[s][:, 2]
            flat = az <= np.percentile(az, 10.0) + cfg.flat_foot_band
            pitch_shift[s] = float(np.clip(np.median(pitch[flat]) - geom.foot_pitch_flat, -0.6, 0.6))
        else:
            pitch_shift[s] = 0.0
        p = pitch - pitch_shift[s]
        heading = np.arctan2(f[:, 1], f[:, 0])
        d = np.stack([np.cos(p) * np.cos(heading), np.cos(p) * np.sin(heading), -np.sin(p)], axis=1)
        body[f"tibia_{s}"], body[f"talus_{s}"], body[f"toes_{s}"] = k, a, a + length["foot"] * d
        knee_geo[s] = _angle(knee[s] - hip[s], ankle[s] - knee[s])
        knee_q[s] = knee_coordinate_from_geometric(knee_geo[s], geom)
    # Floor: the lower toe sits on the ground in stance; put it at MyoLeg's flat-foot toes height.
    low_toe = np.minimum(body["toes_l"][:, 2], body["toes_r"][:, 2])
    dz = geom.toes_flat_z - float(np.percentile(low_toe, cfg.ground_percentile))
    shift = np.array([0.0, 0.0, dz])
    root_pos = root_pos + shift
    for name in list(body):
        body[name] = body[name] + shift
    body["pelvis"] = root_pos.copy()  # the pelvis body origin coincides with the root origin
    pelvis_rot = root_rot @ geom.pelvis_in_root
    meta = {"leg_scale": leg_scale, "source_thigh_m": src_thigh, "source_shank_m": src_shank,
            "source_foot_m": src_foot, "toe_pitch_shift_deg_l": np.rad2deg(pitch_shift["l"]),
            "toe_pitch_shift_deg_r": np.rad2deg(pitch_shift["r"]), "floor_shift_m": dz}
    return Targets(root_pos, root_rot, pelvis_rot, body, knee_q, knee_geo, meta)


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


class _Solver:
    """mink IK state for one process: model, tasks and a warm start carried across frames."""

    def __init__(self, cfg: RetargetConfig):
        import mink

        self.mink, self.cfg = mink, cfg
        self.model = ik_model(cfg.coupled_limit_margin, cfg.joint_limit_margin)
        self.conf = mink.Configuration(self.model)
        m = self.model
        self.qadr = {n: int(m.jnt_qposadr[m.joint(n).id]) for n in JOINT_NAMES}
        self.polys = knee_coupling_polynomials(myoleg_model())
        frozen = [int(m.jnt_dofadr[m.joint(n).id]) for n in COUPLED_KNEE_JOINTS + KNEE_FLEXION_JOINTS]
        self.pelvis = mink.FrameTask("pelvis", "body", cfg.pelvis_position_cost, cfg.pelvis_orientation_cost)
        self.points = {b: mink.FrameTask(b, "body", cfg.foot_cost, 0.0) for b in IK_BODIES[1:]}
        self.points.update({f"tibia_{s}": mink.FrameTask(f"tibia_{s}", "body", cfg.knee_cost, 0.0) for s in SIDES})
        posture = mink.PostureTask(m, cost=cfg.posture_cost)
        posture.set_target(m.qpos0)
        self.tasks = [self.pelvis, *self.points.values(), posture]
        self.limits = [mink.ConfigurationLimit(m)]
        self.toe_geoms = {s: [g for g in myoleg_geometry().foot_geoms[s] if m.body(m.geom_bodyid[g]).name == f"toes_{s}"]
                          for s in SIDES}
        self.mtp_range = {s: m.jnt_range[m.joint(f"mtp_angle_{s}").id].copy() for s in SIDES}
        self.constraints = [mink.DofFreezingTask(m, dof_indices=frozen)]

    def solve(self, tg: Targets) -> np.ndarray:
        """IK for every frame -> qpos (T, nq) of the IK model (same layout as MyoLeg)."""
        mink, cfg = self.mink, self.cfg
        T = tg.root_pos.shape[0]
        root_quat = continuous_quats(matrix_to_quat(tg.root_rot))
        q = self.model.qpos0.copy()
        out = np.empty((T, self.model.nq))
        for t in range(T):
            q[0:3], q[3:7] = tg.root_pos[t], root_quat[t]
            set_knee_coordinates(q, self.qadr, {s: tg.knee_q[s][t] for s in SIDES}, self.polys)
            self.conf.update(q)
            self.pelvis.set_target(mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(tg.pelvis_rot[t]), tg.body["pelvis"][t]))
            for _ in range(cfg.first_frame_iterations if t == 0 else cfg.iterations):
                for name, task in self.points.items():
                    # Target rotation follows the body's current one: a pure position task.
                    current = self.conf.get_transform_frame_to_world(name, "body")
                    task.set_target(mink.SE3.from_rotation_and_translation(current.rotation(), tg.body[name][t]))
                v = mink.solve_ik(self.conf, self.tasks, 1.0, cfg.solver, damping=cfg.damping,
                                  limits=self.limits, constraints=self.constraints)
                self.conf.integrate_inplace(v, 1.0)
            q = self.conf.q.copy()
            self._lift_toes(q)
            out[t] = q
        return out

    def _lift_toes(self, q: np.ndarray) -> None:
        """Bend the MTP joint where the toes segment would dip below the floor (toe-off).

        The toes body origin (the MTP joint) is an IK target, the toes segment beyond it is not:
        sources without toe flexion (CMU) roll over a rigid foot and push MyoLeg's toes into the
        floor. The smallest MTP change within its range that keeps them above z = 0 is taken.
        """
        import mujoco

        m, d = self.model, self.conf.data
        for s in SIDES:
            if _lowest_geom_z(m, d, self.toe_geoms[s]) >= 0.0:
                continue
            a = self.qadr[f"mtp_angle_{s}"]
            orig = q[a]
            best, best_key = orig, None
            for cand in np.linspace(*self.mtp_range[s], 25):
                d.qpos[a] = cand
                mujoco.mj_kinematics(m, d)
                z = _lowest_geom_z(m, d, self.toe_geoms[s])
                key = (z < 0.0, -z if z < 0.0 else abs(cand - orig))
                if best_key is None or key < best_key:
                    best, best_key = cand, key
            q[a] = best
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)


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
        src_knee = tg.knee_geo_src
        targets, meta = tg.body, tg.meta
    else:
        root_pos, root_quat, q = _from_angles(clip, cfg, geom)
        src_knee, targets, meta = None, None, {}
    T = q.shape[0]
    motion = complete_motion(clip.clip_id, np.full(T, clip.skill, dtype=object), root_pos, root_quat, q, fps=cfg.fps)
    row = clip_quality(motion, clip, targets, src_knee, cfg, geom)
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
