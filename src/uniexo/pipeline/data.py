"""Stage `data`: collect clips, validate them, split train/test, store them for retargeting."""

from __future__ import annotations

import numpy as np

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.io import atomic_path, write_json
from uniexo.motion.split import split_with_validation
from uniexo.pipeline.context import StageContext


def clip_summary(clip) -> dict:
    from uniexo.motion.kinematics import (  # lazy: mujoco (~0.4 s)
        model_heading,
        net_heading_change,
        smpl_heading,
    )

    yaw = smpl_heading(clip.joints) if clip.joints is not None else model_heading(clip.root_quat)
    return {
        "clip_id": clip.clip_id,
        "skill": clip.skill,
        "source": clip.source,
        "path": clip.path,
        "fps": float(clip.fps),
        "frames": clip.num_frames,
        "duration_s": clip.duration,
        "start_heading_deg": float(np.rad2deg(yaw[0])),
        "heading_change_deg": float(np.rad2deg(net_heading_change(yaw))),
    }


def run_data(ctx: StageContext) -> None:
    import pandas as pd  # lazy: pandas and pyarrow are slow to import
    import pyarrow as pa  # lazy: as pandas
    import pyarrow.parquet as pq  # lazy: as pandas

    from uniexo.motion.source_store import angles_table, positions_table  # lazy: pyarrow and pandas (~0.2 s)
    from uniexo.motion.sources import collect_clips  # lazy: the clip loaders (~1.1 s)

    d = ctx.section
    ctx.log(f"collecting clips from {d.source!r}")
    clips, skipped = collect_clips(d.source, d.manifest, d.synthetic, d.on_bad_clip, ctx.cfg.seed)
    for s in skipped:
        ctx.log(f"skipped {s['path']}: {s['reason']}")
    if not clips:
        raise InputError(d.source, "no usable clips", field="data.source")
    ids = [c.clip_id for c in clips]
    if len(set(ids)) != len(ids):
        raise InputError(d.source, "clip ids are not unique", field="clip_id")
    manifest = pd.DataFrame([clip_summary(c) for c in clips])
    manifest["split"] = split_with_validation(  # the validation clips are carved from the training clips
        list(manifest.skill),
        list(manifest.heading_change_deg),
        list(manifest.duration_s),
        d.test_fraction,
        d.validation_fraction,
        ctx.cfg.seed,
    )
    with atomic_path(artifacts.data_dir()) as tmp:
        tmp.mkdir()
        pq.write_table(pa.Table.from_pandas(manifest, preserve_index=False), tmp / artifacts.data_manifest().name)
        pq.write_table(positions_table(clips), tmp / artifacts.data_positions().name, compression="zstd")
        pq.write_table(angles_table(clips), tmp / artifacts.data_angles().name, compression="zstd")
        if skipped:
            pd.DataFrame(skipped).to_csv(tmp / artifacts.data_skipped().name, index=False)
    metrics = {"clips": len(clips), "skipped": len(skipped), "minutes": float(manifest.duration_s.sum() / 60)}
    for (skill, split), g in manifest.groupby(["skill", "split"]):
        metrics[f"{split}/{skill}/clips"] = len(g)
        metrics[f"{split}/{skill}/minutes"] = round(float(g.duration_s.sum() / 60), 3)
    write_json(artifacts.stage_metrics("data"), metrics)
    ctx.run.log_metrics(metrics)
    ctx.run.log_params({"outputs": str(artifacts.data_dir())})
    ctx.log(f"{len(clips)} clips, {metrics['minutes']:.2f} min; skipped {len(skipped)}")
