"""Stage `stitch`: transition sequences from the training clips (paper Sec. III-D)."""

from __future__ import annotations

from pathlib import Path

from uniexo.runners.common import log

SRC = Path("artifacts/retarget/train.parquet")
OUT = Path("artifacts/stitch")


def run_stitch(cfg, run) -> None:
    import pyarrow.parquet as pq

    from uniexo.errors import InputError
    from uniexo.io import atomic_path, write_json
    from uniexo.motion.schema import read_motion, to_table
    from uniexo.motion.stitch import provenance_table, stitch_sequences

    s = cfg.stitch
    clips = read_motion(SRC)

    def progress(i: int, n: int) -> None:
        if i == n or i % max(1, n // 10) == 0:
            log("stitch", f"{i}/{n} sequences")

    seqs, provenance, worst = stitch_sequences(clips, s.num_sequences, s.clips_min, s.clips_max, s.stand_seconds, s.blend_seconds, cfg.seed, progress)
    if worst["max_junction_jump_m"] > s.max_junction_jump_m:
        raise InputError("params.yaml", f"worst pelvis junction jump {worst['max_junction_jump_m'] * 100:.2f} cm in {worst.get('worst_sequence')} exceeds {s.max_junction_jump_m * 100:.1f} cm", field="stitch.max_junction_jump_m")
    with atomic_path(OUT) as tmp:
        tmp.mkdir()
        pq.write_table(to_table(seqs), tmp / "sequences.parquet", compression="zstd")
        pq.write_table(provenance_table(provenance), tmp / "provenance.parquet")
    minutes = sum(q.num_frames for q in seqs) / 100 / 60
    metrics = {"sequences": len(seqs), "minutes": minutes, "max_junction_jump_cm": worst["max_junction_jump_m"] * 100, "junctions": worst["junctions"]}
    write_json("reports/stitch.json", metrics)
    run.log_metrics(metrics)
    run.set_tags({"worst_junction_sequence": worst.get("worst_sequence", "")})
    log("stitch", f"{len(seqs)} sequences, {minutes:.2f} min, worst junction {metrics['max_junction_jump_cm']:.3f} cm in {worst.get('worst_sequence')}")
