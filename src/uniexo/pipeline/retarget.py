"""Stage `retarget`: every stored clip to MyoLeg references (100 Hz), per split, plus quality.

`write_retarget` is the one output layout of retargeting, shared with `uniexo retarget`.
"""

from __future__ import annotations

from pathlib import Path

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.eval.motion_report import gait_cycle_summary, plot_gait_cycles
from uniexo.io import atomic_path, write_json, write_parquet
from uniexo.motion.schema import write_motion
from uniexo.pipeline.context import StageContext

# Params the stage reads that cannot change its outputs (tests/motion checks 1 and 2 workers agree):
# dvc.yaml leaves them out, so changing them does not re-run the stage.
OUTPUT_NEUTRAL_PARAMS = ("retarget.workers",)
QUALITY_COLUMNS = (
    "clip",
    "frames",
    "ik_residual_feet_mm_mean",
    "ik_residual_pelvis_mm_mean",
    "knee_angle_error_deg_mean",
    "heading_change_deg",
)


def write_retarget(out: Path, motions, quality, split_of: dict[str, str] | None = None) -> list[Path]:
    """Write the retarget tables into `out`: `{train,validation,test}.parquet` by `split_of`, or one `motion.parquet`.

    The one output layout of retargeting, for the stage (with the data stage's split) and for
    `uniexo retarget` (without); `quality.parquet` in both. Returns the files written.
    """
    import pyarrow as pa  # lazy: pyarrow is slow to import; a bad-input exit must not wait for it

    out = Path(out)
    written = []
    if split_of is None:
        write_motion(out / "motion.parquet", motions)
        written.append(out / "motion.parquet")
    else:
        quality["split"] = [split_of.get(c, "") for c in quality["clip"]]
        for split in artifacts.SPLITS:
            path = out / artifacts.retarget_motion(split).name
            write_motion(path, [m for m in motions if split_of.get(m.clip_id) == split])
            written.append(path)
    write_parquet(out / artifacts.retarget_quality().name, pa.Table.from_pandas(quality, preserve_index=False))
    return [*written, out / artifacts.retarget_quality().name]


def run_retarget(ctx: StageContext) -> None:
    import pandas as pd  # lazy: pandas is slow to import; a bad-input exit must not wait for it

    from uniexo.motion.retarget import retarget_clips  # lazy: the IK engine loads mujoco and mink (~0.5 s)
    from uniexo.motion.source_store import read_source_clips  # lazy: pyarrow and pandas (~0.2 s)

    manifest_path = artifacts.data_manifest()
    if not manifest_path.exists():
        raise InputError(manifest_path, "missing: run `dvc repro data` first")
    manifest = pd.read_parquet(manifest_path)
    clips = read_source_clips(artifacts.data_dir(), manifest, manifest_path)
    ik = ctx.section.ik
    workers = ctx.section.workers
    ctx.log(f"retargeting {len(clips)} clips with {workers} worker(s)")
    split_of = dict(zip(manifest.clip_id, manifest.split))
    motions, quality, skipped = retarget_clips(clips, ik, workers=workers, on_bad_clip=ctx.section.on_bad_clip)
    if not motions:  # every clip skipped: there is no table to write (was a KeyError on the empty quality table)
        first = f", the first: {skipped[0][1].splitlines()[0]}" if skipped else ""  # (numpy errors span lines)
        raise InputError(manifest_path, f"no clip could be retargeted ({len(skipped)} skipped{first}); nothing written")
    with atomic_path(artifacts.retarget_dir()) as tmp:
        tmp.mkdir()
        write_retarget(tmp, motions, quality, split_of)
    num = quality.select_dtypes("number")
    suffixes = ("_mm_mean", "_mm_p95", "_deg_mean", "_mm", "_mm_max")
    metrics = {f"{c}_mean": float(num[c].mean()) for c in num.columns if c.endswith(suffixes)}
    metrics.update(clips=len(motions), skipped=len(skipped), frames=int(sum(m.num_frames for m in motions)))
    for skill, g in quality.groupby("skill"):
        if "ik_residual_feet_mm_mean" in g:
            metrics[f"{skill}/ik_residual_feet_mm_mean"] = float(g["ik_residual_feet_mm_mean"].mean())

    summary = gait_cycle_summary([m for m in motions if split_of.get(m.clip_id) == "train"])
    for skill, sk in summary.items():
        metrics[f"reference/{skill}/stance_fraction"] = sk["stance_fraction"]
        metrics[f"reference/{skill}/cycles"] = sk["cycles"]
    figure = plot_gait_cycles(summary, artifacts.gait_cycle_figure())
    write_json(artifacts.stage_metrics("retarget"), metrics)
    ctx.run.log_artifact(figure, "figures")
    ctx.run.log_metrics(metrics)
    ctx.log(f"{len(motions)} clips, {metrics['frames']} frames; skipped {len(skipped)}")
