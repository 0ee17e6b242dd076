"""Orchestration: source clips (or files) through targets and IK to MotionClips and quality rows,
over worker processes, with bad clips raised or collected as skipped."""

from __future__ import annotations

import logging
import multiprocessing as mp
from collections import Counter
from pathlib import Path
from typing import Literal

import numpy as np

from uniexo.errors import InputError
from uniexo.model.myoleg import (
    INDEPENDENT_JOINTS,
    JOINT_NAMES,
    KNEE_FLEXION_JOINTS,
    knee_coupling_polynomials,
    myoleg_model,
)
from uniexo.motion.clip import SourceClip
from uniexo.motion.kinematics import complete_motion, fk_trajectory, myoleg_qpos
from uniexo.motion.loaders import load_source
from uniexo.motion.quality import clip_quality
from uniexo.motion.resample import resample_positions, resample_quats
from uniexo.motion.retarget.config import RetargetConfig
from uniexo.motion.retarget.geometry import SIDES, MyoLegGeometry, myoleg_geometry, set_knee_coordinates
from uniexo.motion.retarget.ik import solver_for
from uniexo.motion.retarget.progress import progress_bar
from uniexo.motion.retarget.targets import build_targets
from uniexo.motion.schema import MotionClip
from uniexo.motion.transforms import continuous_quats

log = logging.getLogger("uniexo.motion.retarget")


def retarget_clip(clip: SourceClip, cfg: RetargetConfig = RetargetConfig()) -> tuple[MotionClip, dict]:
    """One source clip -> (MyoLeg MotionClip at cfg.fps, per-clip quality row)."""
    clip.validate()
    geom = myoleg_geometry()
    if clip.joints is not None:
        joints = resample_positions(clip.joints, clip.fps, cfg.fps)
        tg = build_targets(joints, cfg, geom)
        solver = solver_for(cfg)
        qpos = solver.solve(tg)
        root_pos, root_quat = qpos[:, 0:3], continuous_quats(qpos[:, 3:7])
        q = qpos[:, [solver.qadr[n] for n in JOINT_NAMES]]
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
    toes, _ = fk_trajectory(
        model, myoleg_qpos(root_pos, root_quat, q, model), [model.body(f"toes_{s}").id for s in SIDES]
    )
    low = toes[..., 2].min(axis=1)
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
        return (
            None,
            None,
            (clip.path, f"clip {clip.clip_id}: retargeting failed: {exc.__class__.__name__}: {exc}", None),
        )


def retarget_clips(
    clips: list[SourceClip],
    cfg: RetargetConfig = RetargetConfig(),
    *,
    workers: int = 1,
    on_bad_clip: Literal["error", "skip"] = "error",
    progress: bool = True,
):
    """Retarget clips (in order) over `workers` processes -> (motions, quality DataFrame, skipped).

    skipped: list of (clip path/id, message) for clips that failed with on_bad_clip="skip";
    with "error" the first failure raises InputError naming the file.
    """
    import pandas as pd  # lazy: pandas (~0.3 s); the retarget section config imports this package

    if on_bad_clip not in ("error", "skip"):
        raise InputError("retarget", f"on_bad_clip must be 'error' or 'skip', got {on_bad_clip!r}", field="on_bad_clip")
    jobs = [(c, cfg) for c in clips]
    results: list = [None] * len(jobs)
    bar = progress_bar(progress, len(jobs), "retarget")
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
            msg = (
                f"skipped {clips[i].clip_id}: {err[1]}"
                if err
                else f"{clips[i].clip_id}: {row['frames']} frames, feet {row['ik_residual_feet_mm_mean']:.1f} mm"
            )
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
    skipped = [
        (clips[i].path, str(InputError(*r[2][:2], field=r[2][2]))) for i, r in enumerate(results) if r[2] is not None
    ]
    return motions, pd.DataFrame(rows), skipped


def retarget_files(
    paths: list[str | Path],
    skill: str | None = None,
    cfg: RetargetConfig = RetargetConfig(),
    *,
    on_bad_clip: Literal["error", "skip"] = "error",
    workers: int = 1,
    progress: bool = True,
):
    """Load (auto-detecting the format) and retarget files -> (motions, quality DataFrame, skipped).

    A file that cannot be loaded is, like a clip that cannot be retargeted, an InputError naming
    the file, or an entry of `skipped` with on_bad_clip="skip". Clip ids are the file stems,
    made unique with the parent folder's name where two files share a stem.
    """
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
