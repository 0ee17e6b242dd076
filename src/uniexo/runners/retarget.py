"""Stage `retarget`: every stored clip to MyoLeg references (100 Hz), per split, plus quality."""

from __future__ import annotations

from pathlib import Path

from uniexo.runners.common import log

DATA = Path("artifacts/data")
OUT = Path("artifacts/retarget")
FIGURE = Path("reports/figures/reference_gait_cycle.png")


def run_retarget(cfg, run) -> None:
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    from uniexo.errors import InputError
    from uniexo.io import atomic_path, write_json
    from uniexo.motion.retarget import RetargetConfig, retarget_clips
    from uniexo.motion.schema import write_motion
    from uniexo.motion.source_store import read_source_clips

    manifest_path = DATA / "manifest.parquet"
    if not manifest_path.exists():
        raise InputError(manifest_path, "missing: run `dvc repro data` first")
    manifest = pd.read_parquet(manifest_path)
    clips = read_source_clips(DATA, manifest)
    ik = RetargetConfig.from_dict(cfg.retarget.ik)
    log("retarget", f"retargeting {len(clips)} clips with {cfg.retarget.workers} worker(s)")
    motions, quality, skipped = retarget_clips(clips, ik, workers=cfg.retarget.workers, on_bad_clip=cfg.retarget.on_bad_clip)
    split_of = dict(zip(manifest.clip_id, manifest.split))
    quality["split"] = [split_of.get(c, "") for c in quality["clip"]]
    with atomic_path(OUT) as tmp:
        tmp.mkdir()
        for split in ("train", "test"):
            write_motion(tmp / f"{split}.parquet", [m for m in motions if split_of.get(m.clip_id) == split])
        pq.write_table(pa.Table.from_pandas(quality, preserve_index=False), tmp / "quality.parquet")
    num = quality.select_dtypes("number")
    metrics = {f"{c}_mean": float(num[c].mean()) for c in num.columns if c.endswith(("_mm_mean", "_mm_p95", "_deg_mean", "_mm", "_mm_max"))}
    metrics.update(clips=len(motions), skipped=len(skipped), frames=int(sum(m.num_frames for m in motions)))
    for skill, g in quality.groupby("skill"):
        if "ik_residual_feet_mm_mean" in g:
            metrics[f"{skill}/ik_residual_feet_mm_mean"] = float(g["ik_residual_feet_mm_mean"].mean())
    from uniexo.eval.motion_report import gait_cycle_summary, plot_gait_cycles

    summary = gait_cycle_summary([m for m in motions if split_of.get(m.clip_id) == "train"])
    for skill, sk in summary.items():
        metrics[f"reference/{skill}/stance_fraction"] = sk["stance_fraction"]
        metrics[f"reference/{skill}/cycles"] = sk["cycles"]
    figure = plot_gait_cycles(summary, FIGURE)
    write_json("reports/retarget.json", metrics)
    run.log_artifact(figure, "figures")
    run.log_metrics(metrics)
    log("retarget", f"{len(motions)} clips, {metrics['frames']} frames; skipped {len(skipped)}")
