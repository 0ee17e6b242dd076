"""Runtime loop benchmark: the HIL replay in real time (60 s of walking and running).

Simulated LPMS-B2 units (LpBus bytes) and simulated RMD-X motors on virtual CAN buses drive the
real `uniexo_pi` loop at 100 Hz. Prints compute time per tick (kinematics, One Euro, window, ONNX
for both legs, safety, filter; the simulated units' LpBus decoding, which a BLE unit does in its
own thread, is timed apart), whole-tick time (plus IMU reads and the CAN exchange), wake-up
jitter and missed deadlines, then a per-stage profile of one tick (paced, without the motor
threads; `--profile-seconds`); writes benchmarks/results/runtime_loop.json. Target: p99 compute < 1 ms.

    PYTHONPATH=src:deploy/src python benchmarks/runtime_loop.py [--motion artifacts/retarget/train.parquet]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "deploy" / "src"))


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.node()} | {cpu} | {os.cpu_count()} cores | Python {platform.python_version()}"


STAGES = ("imu_decode", "kinematics", "one_euro", "window", "onnx", "safety_filter")


def stage_profile(bundle_dir: Path, angle: np.ndarray, vel: np.ndarray, seconds: float, rt_priority: int) -> dict:
    """Each stage of one tick timed on its own (perf_counter_ns), paced at 100 Hz with real sleeps
    so caches are as cold as in the loop; no motor threads, so this is the floor, not the loop."""
    import math
    import time

    from uniexo_pi.bundle import load_bundle
    from uniexo_pi.config import config_from_dict
    from uniexo_pi.controller import Controller
    from uniexo_pi.filters import OneEuroFilter
    from uniexo_pi.imu import IMU_NAMES, SimulatedLpms
    from uniexo_pi.kinematics import hip_kinematics_tick, synthesize_imu_streams
    from uniexo_pi.runtime import set_realtime

    cfg = config_from_dict({"imu": {"backend": "sim"}}, where="stage profile")
    T = min(len(angle), int(seconds * 100))
    streams = synthesize_imu_streams(angle[:T], vel[:T], 0.01)
    imus = [SimulatedLpms(n, *streams[n], sensor_id=i + 1) for i, n in enumerate(IMU_NAMES)]
    ctl = Controller(load_bundle(bundle_dir), cfg.safety, 100.0)
    oe = cfg.imu.one_euro
    one_euro = OneEuroFilter(4, oe.mincutoff, oe.beta, oe.dcutoff)
    axis = np.asarray(cfg.imu.flexion_axis, dtype=np.float64)
    set_realtime(rt_priority, -1)
    ns = time.perf_counter_ns
    rec = np.zeros((T, len(STAGES)))
    t0 = time.perf_counter()
    for k in range(T):
        d = t0 + k * 0.01 - time.perf_counter()
        if d > 0:
            time.sleep(d)
        a0 = ns()
        p, tl, tr = [u.latest(k * 0.01) for u in imus]
        a1 = ns()
        a, v = hip_kinematics_tick(p.quat, (tl.quat, tr.quat), p.gyro, (tl.gyro, tr.gyro), axis)
        a2 = ns()
        f = one_euro.filter_floats(a + v, k * 0.01)
        a3 = ns()
        ctl.window.push(f[:2], f[2:])
        x = ctl.window.windows()
        a4 = ns()
        m = ctl.policy.moments(x) if ctl.window.full else np.full(2, math.nan)
        a5 = ns()
        # the rest of Controller.step (clip, envelope, rate limit, low-pass, gain), same arithmetic
        step = ctl.safety.rate_limit_nm_per_s * ctl.dt
        for j in (0, 1):
            if math.isfinite(m[j]):
                tau = ctl.tau_max * min(1.0, max(-1.0, float(m[j])))
                ctl._tau_rl[j] += min(step, max(-step, tau - ctl._tau_rl[j]))
                ctl.lowpass.step_channel(j, ctl._tau_rl[j])
        a6 = ns()
        rec[k] = (a1 - a0, a2 - a1, a3 - a2, a4 - a3, a5 - a4, a6 - a5)
    r = rec[ctl.window.n + 1 :] / 1e3
    return {
        name: {
            "p50_us": round(float(np.percentile(r[:, i], 50)), 1),
            "p99_us": round(float(np.percentile(r[:, i], 99)), 1),
        }
        for i, name in enumerate(STAGES)
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--motion",
        type=Path,
        default=None,
        help="retarget Parquet (default: artifacts/retarget/train.parquet if present)",
    )
    ap.add_argument("--seconds", type=float, default=60.0, help="walk + run, half each")
    ap.add_argument(
        "--rt-priority", type=int, default=80, help="SCHED_FIFO priority of the loop thread, as on the Pi (0: off)"
    )
    ap.add_argument("--profile-seconds", type=float, default=10.0, help="per-stage profile length (0: skip)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "runtime_loop.json")
    args = ap.parse_args()

    import pyarrow.parquet as pq
    import torch

    from uniexo.export.bundle import export_bundle
    from uniexo.export.hil import offline_command, replay, replay_kinematics
    from uniexo.policies.exo_controller import ExoController, save_checkpoint

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        angle, vel, _skill, source = replay_kinematics(args.motion, walk_s=args.seconds / 2, run_s=args.seconds / 2)
        torch.manual_seed(0)
        model = ExoController()
        from uniexo.policies.exo_controller import build_windows

        model.set_normalizer(build_windows(angle, vel).reshape(-1, 122))
        save_checkpoint(tmp / "exo.pt", model, meta={"stage": "benchmark"})
        export_bundle(tmp / "exo.pt", tmp / "bundle")
        print(f"replaying {len(angle) / 100:.0f} s of hip kinematics from {source} in real time ...", flush=True)
        res = replay(
            tmp / "bundle",
            angle,
            vel,
            tmp / "session.parquet",
            realtime=True,
            tag="bench",
            device={"loop": {"realtime_priority": args.rt_priority}},
        )
        df = pq.read_table(res.log_path).to_pandas()
        ref = offline_command(tmp / "exo.pt", df)
        stages = (
            stage_profile(tmp / "bundle", angle, vel, args.profile_seconds, args.rt_priority)
            if args.profile_seconds > 0
            else {}
        )
        full = df["gain"].to_numpy()[ref["index"]] == 1.0
        err = float(np.max(np.abs(df[["tau_cmd_l", "tau_cmd_r"]].to_numpy()[ref["index"]][full] - ref["tau"][full])))

    st = res.stats
    compute = np.asarray(st.compute_ms[1:])  # the first tick pays onnxruntime's lazy initialisation
    tick = np.asarray(st.tick_ms[1:])
    late = np.asarray(st.late_ms[1:])
    result = {
        "machine": machine(),
        "motion_source": source,
        "scheduling": res.scheduling,
        "ticks": st.ticks,
        "rate_hz": 100.0,
        "tick_p50_ms": round(float(np.percentile(compute, 50)), 4),
        "tick_p99_ms": round(float(np.percentile(compute, 99)), 4),
        "tick_max_ms": round(float(compute.max()), 4),
        "imu_read_p50_ms": round(float(np.percentile(st.imu_read_ms[1:], 50)), 4),
        "imu_read_p99_ms": round(float(np.percentile(st.imu_read_ms[1:], 99)), 4),
        "tick_with_can_p50_ms": round(float(np.percentile(tick, 50)), 4),
        "tick_with_can_p99_ms": round(float(np.percentile(tick, 99)), 4),
        "jitter_p50_ms": round(float(np.percentile(late, 50)), 4),
        "jitter_p99_ms": round(float(np.percentile(late, 99)), 4),
        "jitter_max_ms": round(float(late.max()), 4),
        "missed_deadlines": st.missed_deadlines,
        "reply_timeouts": st.reply_timeouts,
        "stale_ticks": st.stale_ticks,
        "fault": st.fault,
        "tau_cmd_vs_offline_max_abs_nm": err,
        "target_p99_ms": 1.0,
        "stages_us": stages,
    }
    rows = [
        ("machine", result["machine"]),
        ("scheduling", res.scheduling),
        ("ticks", st.ticks),
        (
            "compute/tick p50 | p99 | max (ms)",
            f"{result['tick_p50_ms']} | {result['tick_p99_ms']} | {result['tick_max_ms']}",
        ),
        ("sim IMU LpBus decode p50 | p99 (ms)", f"{result['imu_read_p50_ms']} | {result['imu_read_p99_ms']}"),
        (
            "whole tick incl. IMU + CAN p50 | p99 (ms)",
            f"{result['tick_with_can_p50_ms']} | {result['tick_with_can_p99_ms']}",
        ),
        (
            "wake jitter p50 | p99 | max (ms)",
            f"{result['jitter_p50_ms']} | {result['jitter_p99_ms']} | {result['jitter_max_ms']}",
        ),
        ("missed deadlines", st.missed_deadlines),
        ("reply timeouts l | r", f"{st.reply_timeouts['l']} | {st.reply_timeouts['r']}"),
        ("tau_cmd vs offline max |err| (N*m)", f"{err:.2e}"),
        *((f"stage {k} p50 | p99 (us)", f"{v['p50_us']} | {v['p99_us']}") for k, v in stages.items()),
        ("p99 compute < 1 ms", "PASS" if result["tick_p99_ms"] < 1.0 else "FAIL"),
    ]
    w = max(len(k) for k, _ in rows)
    print("\n".join(f"{k:<{w}}  {v}" for k, v in rows))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
