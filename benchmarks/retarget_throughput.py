"""Retarget throughput (frames/s at 100 Hz output) on real CMU clips and synthetic clips, 1 and 2 workers.

Projects the time to retarget all of the paper's Table I (81.1 min = 486.6k frames at 100 Hz)
and writes benchmarks/results/retarget.json. Run:
    PYTHONPATH=src .venv/bin/python benchmarks/retarget_throughput.py [--repeat N]
Worker processes are forked after a warm-up, so model compilation is not timed (it is a one-off
~2 s per process, reported separately).
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MOCAP = REPO.parent / "shared" / "mocap"
CMU_FILES = ("cmu/02_01.bvh", "cmu/imusim_16_15.bvh", "cmu30/16_27.bvh", "cmu30/16_35.bvh")
TABLE1_MINUTES = 81.1  # paper Table I: 72.8 train + 8.3 test minutes
TABLE1_FRAMES = TABLE1_MINUTES * 60 * 100


def machine() -> dict:
    model = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"cpu": model, "cores": cores, "python": platform.python_version(), "platform": platform.platform()}


def cmu_clips() -> list:
    from uniexo.motion.loaders import load_source

    return [c for rel in CMU_FILES if (MOCAP / rel).exists() for c in load_source(MOCAP / rel)]


def synthetic_clips() -> list:
    try:
        from uniexo.motion.synthetic import generate_clips
        from uniexo.motion.synthetic.config import SyntheticConfig
    except ImportError:
        return []
    return generate_clips(
        SyntheticConfig(clips_per_skill={"walk": 2, "turn": 2, "backward": 1, "run": 1, "stand": 1}), seed=0
    )


def _cpu_seconds() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def time_set(clips: list, workers: int, repeat: int) -> dict:
    """Wall-clock and CPU-time throughput of retargeting `clips` `repeat` times over `workers` processes."""
    from uniexo.motion.retarget import RetargetConfig, retarget_clips

    cfg = RetargetConfig()
    jobs = clips * repeat
    c0, t0 = _cpu_seconds(), time.perf_counter()
    motions, quality, skipped = retarget_clips(jobs, cfg, workers=workers, progress=False)
    wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0  # pool workers are joined, so counted
    if skipped:
        raise RuntimeError(f"clips failed: {skipped}")
    frames = sum(m.num_frames for m in motions)
    return {
        "clips": len(jobs),
        "workers": workers,
        "frames": frames,
        "wall_s": wall,
        "cpu_s": cpu,
        "frames_per_s": frames / wall,
        "frames_per_cpu_s": frames / cpu,
        "feet_residual_mm_mean": float(quality["ik_residual_feet_mm_mean"].mean()),
    }


def main() -> None:
    from uniexo.io import write_json
    from uniexo.motion.retarget import RetargetConfig, retarget_clip

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=4, help="times each clip set is retargeted per measurement")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "retarget.json")
    args = ap.parse_args()

    sets = {"cmu": cmu_clips(), "synthetic": synthetic_clips()}
    sets = {k: v for k, v in sets.items() if v}
    if not sets:
        raise SystemExit("no clips: neither ../shared/mocap nor uniexo.motion.synthetic is available")
    t0 = time.perf_counter()
    retarget_clip(next(iter(sets.values()))[0], RetargetConfig())  # compile models once, before forking
    warmup = time.perf_counter() - t0

    mach = machine()
    mach["load_average_1min_at_start"] = os.getloadavg()[0]
    results: dict = {}
    print(
        f"machine: {mach['cpu']} ({mach['cores']} cores), python {mach['python']}, "
        f"load average {mach['load_average_1min_at_start']:.1f} at start"
    )
    print(f"one-off model build + first clip: {warmup:.2f} s")
    print(
        f"{'set':<10} {'clips':>5} {'workers':>7} {'frames':>7} {'wall f/s':>9} {'f/cpu-s':>8} {'feet mm':>8} "
        f"{'81 min, wall':>13} {'81 min, 2 cores':>16}"
    )
    for name, clips in sets.items():
        for workers in (1, 2):
            r = time_set(clips, workers, args.repeat)
            r["projected_minutes_81min_mocap_wall"] = TABLE1_FRAMES / r["frames_per_s"] / 60.0
            # Clips are independent, so 2 dedicated cores do 2x the single-core CPU-time rate.
            r["projected_minutes_81min_mocap_2cores"] = TABLE1_FRAMES / (2.0 * r["frames_per_cpu_s"]) / 60.0
            results[f"{name}_w{workers}"] = r
            print(
                f"{name:<10} {r['clips']:>5} {workers:>7} {r['frames']:>7} {r['frames_per_s']:>9.0f} "
                f"{r['frames_per_cpu_s']:>8.0f} {r['feet_residual_mm_mean']:>8.2f} "
                f"{r['projected_minutes_81min_mocap_wall']:>9.1f} min "
                f"{r['projected_minutes_81min_mocap_2cores']:>12.1f} min"
            )
    mach["load_average_1min_at_end"] = os.getloadavg()[0]
    # Headline: 2 workers on the real clips when present, else synthetic. The projection uses CPU
    # time (2 cores x the per-core rate) because this machine is shared: with other jobs running
    # the wall-clock rate measures the neighbours; both are recorded.
    key = "cmu_w2" if "cmu_w2" in results else "synthetic_w2"
    head = results[key]
    summary = {
        "machine": mach,
        "frames_per_s": head["frames_per_s"],
        "frames_per_cpu_s": head["frames_per_cpu_s"],
        "projected_minutes_81min_mocap": head["projected_minutes_81min_mocap_2cores"],
        "projected_minutes_81min_mocap_wall": head["projected_minutes_81min_mocap_wall"],
        "target_minutes": 10.0,
        "table1_frames_100hz": TABLE1_FRAMES,
        "headline": key,
        "retarget_config": RetargetConfig().__dict__,
        "runs": results,
        "model_build_and_first_clip_s": warmup,
    }
    write_json(args.out, summary)
    proj = summary["projected_minutes_81min_mocap"]
    print(
        f"projection for Table I's {TABLE1_MINUTES} min ({TABLE1_FRAMES:.0f} frames) on 2 cores: {proj:.1f} min "
        f"({'meets' if proj < 10.0 else 'MISSES'} the 10 min target; wall-clock here "
        f"{summary['projected_minutes_81min_mocap_wall']:.1f} min at load {mach['load_average_1min_at_end']:.1f}) "
        f"-> {args.out}"
    )


if __name__ == "__main__":
    main()
