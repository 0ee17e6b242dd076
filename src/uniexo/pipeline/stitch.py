"""Stage `stitch`: transition sequences from the training clips (paper Sec. III-D).

`stitch_and_write` is the one code path from clips to the stitch tables, for the stage and for
`uniexo stitch`; both refuse a pelvis junction jump above `max_junction_jump_m`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from uniexo import artifacts
from uniexo.errors import InputError
from uniexo.io import atomic_path, write_json, write_parquet
from uniexo.motion.schema import read_motion, to_table
from uniexo.pipeline.context import StageContext


def stitch_and_write(clips, s, seed: int, out: Path, progress: Callable[[int, int], None] | None = None):
    """Stitch `clips` with StitchConfig `s` and write `out/{sequences,provenance}.parquet` -> (seqs, worst)."""
    from uniexo.motion.stitch import (  # lazy: scipy (~0.5 s); a bad-input exit must not wait for it
        provenance_table,
        stitch_sequences,
    )

    seqs, provenance, worst = stitch_sequences(
        clips, s.num_sequences, s.clips_min, s.clips_max, s.stand_seconds, s.blend_seconds, seed, progress
    )
    if worst["max_junction_jump_m"] > s.max_junction_jump_m:
        raise InputError(
            "params.yaml",
            f"worst pelvis junction jump {worst['max_junction_jump_m'] * 100:.2f} cm in "
            f"{worst.get('worst_sequence')} exceeds {s.max_junction_jump_m * 100:.1f} cm",
            field="stitch.max_junction_jump_m",
        )
    out = Path(out)
    sequences = out / artifacts.stitch_sequences().name
    write_parquet(sequences, to_table(seqs, where=str(sequences)))
    write_parquet(out / artifacts.stitch_provenance().name, provenance_table(provenance))
    return seqs, worst


def run_stitch(ctx: StageContext) -> None:

    clips = read_motion(artifacts.retarget_train())

    def progress(i: int, n: int) -> None:
        if i == n or i % max(1, n // 10) == 0:
            ctx.log(f"{i}/{n} sequences")

    with atomic_path(artifacts.stitch_dir()) as tmp:
        tmp.mkdir()
        seqs, worst = stitch_and_write(clips, ctx.section, ctx.cfg.seed, tmp, progress)
    minutes = sum(q.num_frames for q in seqs) / 100 / 60
    metrics = {
        "sequences": len(seqs),
        "minutes": minutes,
        "max_junction_jump_cm": worst["max_junction_jump_m"] * 100,
        "junctions": worst["junctions"],
    }
    write_json(artifacts.stage_metrics("stitch"), metrics)
    ctx.run.log_metrics(metrics)
    ctx.run.set_tags({"worst_junction_sequence": worst.get("worst_sequence", "")})
    ctx.log(
        f"{len(seqs)} sequences, {minutes:.2f} min, worst junction {metrics['max_junction_jump_cm']:.3f} cm in "
        f"{worst.get('worst_sequence')}"
    )
