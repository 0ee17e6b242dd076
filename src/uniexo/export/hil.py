"""Hardware-in-the-loop replay: hip kinematics -> simulated IMUs (LpBus bytes) -> the real Pi runtime
loop -> simulated RMD-X motors on virtual CAN buses, and the offline policy on the same windows.

The kinematics come from retargeted reference motions (the `q_hip_flexion_{l,r}` / `qd_...`
columns of the retarget Parquet; later from record_rollouts), or from a synthetic sinusoidal gait
when no motion table exists yet. The runtime (`uniexo_pi`, the deploy/ package) is imported
lazily: the training side depends on it only for this verification.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uniexo.errors import InputError
from uniexo.model.myoleg import JOINT_NAMES, NUM_JOINTS, TRACKED_BODIES
from uniexo.motion.schema import FPS, MotionClip, read_motion
from uniexo.policies.exo_controller import build_windows, commanded_torque, load_checkpoint, predict_moment
from uniexo_pi.bundle import load_bundle
from uniexo_pi.config import config_from_dict
from uniexo_pi.imu import SimulatedLpms
from uniexo_pi.kinematics import synthesize_imu_streams
from uniexo_pi.log import SessionLog
from uniexo_pi.motor import MotorLink, SimulatedMotor, open_bus
from uniexo_pi.runtime import RealClock, Runtime, SimClock

log = logging.getLogger(__name__)

HIP_COLS = ("hip_flexion_l", "hip_flexion_r")  # (l, r): the controller's leg order
DEFAULT_MOTION = Path("artifacts/retarget/train.parquet")


def hip_kinematics_from_clips(clips) -> Iterator[tuple[str, str, np.ndarray, np.ndarray]]:
    """(clip_id, skill, angle (T, 2), vel (T, 2)) per MotionClip, legs in (l, r) order."""
    idx = [JOINT_NAMES.index(c) for c in HIP_COLS]
    for c in clips:
        skill = str(c.skill[0]) if len(c.skill) else ""
        yield c.clip_id, skill, np.asarray(c.q[:, idx], dtype=np.float64), np.asarray(c.qd[:, idx], dtype=np.float64)


def hip_kinematics_from_motion(path: str | Path) -> Iterator[tuple[str, np.ndarray, np.ndarray]]:
    for clip_id, _skill, a, v in hip_kinematics_from_clips(read_motion(path)):
        yield clip_id, a, v


def synthetic_gait_clips(walk_s: float = 30.0, run_s: float = 30.0, seed: int = 0) -> list:
    """MotionClips of sinusoidal hip flexion: walking (0.9 Hz strides) then running (1.4 Hz)."""
    rng = np.random.default_rng(seed)
    clips = []
    for skill, seconds, f, amp, off in (("walk", walk_s, 0.9, 0.42, 0.15), ("run", run_s, 1.4, 0.6, 0.3)):
        T = int(round(seconds * FPS))
        t = np.arange(T) / FPS
        w = 2 * np.pi * f * (1 + 0.03 * np.sin(2 * np.pi * 0.05 * t))  # slow cadence drift
        ph = np.cumsum(w) / FPS + rng.uniform(0, 2 * np.pi)
        q = np.zeros((T, NUM_JOINTS))
        qd = np.zeros((T, NUM_JOINTS))
        for j, name in enumerate(HIP_COLS):
            k = JOINT_NAMES.index(name)
            q[:, k] = off + amp * np.sin(ph + j * np.pi) + 0.08 * np.sin(2 * (ph + j * np.pi))
            qd[:, k] = (amp * np.cos(ph + j * np.pi) + 0.16 * np.cos(2 * (ph + j * np.pi))) * w
        nb = len(TRACKED_BODIES)
        quat = np.tile([1.0, 0, 0, 0], (T, 1))
        clips.append(
            MotionClip(
                f"synthetic_{skill}",
                np.full(T, skill, dtype=object),
                t,
                np.zeros((T, 3)),
                quat,
                np.zeros((T, 3)),
                np.zeros((T, 3)),
                q,
                qd,
                np.zeros((T, nb, 3)),
                np.zeros((T, nb, 3)),
                np.zeros((T, nb, 6)),
            ).check()
        )
    return clips


def replay_kinematics(
    motion: str | Path | None = None, *, walk_s: float = 30.0, run_s: float = 30.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """60 s (by default) of walking then running hip kinematics: angle, vel (T, 2), skill (T,), source.

    `motion` (a retarget Parquet; default artifacts/retarget/train.parquet when it exists):
    clips of skill walk, then run, concatenated up to the requested durations.
    """
    path = Path(motion) if motion is not None else (DEFAULT_MOTION if DEFAULT_MOTION.exists() else None)
    if path is None:
        clips, source = synthetic_gait_clips(walk_s, run_s), "synthetic"
    else:
        clips, source = read_motion(path), str(path)
    parts_a, parts_v, parts_s = [], [], []
    kinematics = list(hip_kinematics_from_clips(clips))
    for want_skill, seconds in (("walk", walk_s), ("run", run_s)):
        need = int(round(seconds * 100))
        pool = [(a, v) for _cid, skill, a, v in kinematics if skill == want_skill]
        if not pool:
            raise InputError(path or "synthetic", f"no {want_skill!r} clips to replay", field="skill")
        got = 0
        while got < need:  # a small (smoke) set is replayed clip after clip, starting over as needed
            for a, v in pool:
                take = min(len(a), need - got)
                if take <= 0:
                    break
                (
                    parts_a.append(a[:take]),
                    parts_v.append(v[:take]),
                    parts_s.append(np.full(take, want_skill, dtype=object)),
                )
                got += take
    return np.concatenate(parts_a), np.concatenate(parts_v), np.concatenate(parts_s), source


@dataclass
class ReplayResult:
    stats: Any  # uniexo_pi.runtime.RunStats
    log_path: Path
    bundle_sha256: str
    source: str
    scheduling: str = ""


def replay(
    bundle_dir: str | Path,
    angle: np.ndarray,
    vel: np.ndarray,
    log_path: str | Path,
    *,
    realtime: bool = False,
    device: dict[str, Any] | None = None,
    metadata: dict[str, str] | None = None,
    tag: str = "hil",
    on_tick=None,
) -> ReplayResult:
    """Run the Pi runtime over the kinematics; torque goes to simulated motors, rows to `log_path`."""
    angle, vel = np.asarray(angle, dtype=np.float64), np.asarray(vel, dtype=np.float64)
    data: dict[str, Any] = {
        "imu": {"backend": "sim"},
        "motors": {"interface": "virtual", "l": {"channel": f"{tag}_l"}, "r": {"channel": f"{tag}_r", "direction": -1}},
    }
    for section, values in (device or {}).items():
        data.setdefault(section, {}).update(values)
    cfg = config_from_dict(data, where="hil device config")
    bundle = load_bundle(bundle_dir)
    streams = synthesize_imu_streams(angle, vel, 1.0 / cfg.loop.rate_hz)
    imus = {n: SimulatedLpms(n, *streams[n], rate_hz=cfg.loop.rate_hz, sensor_id=i + 1) for i, n in enumerate(streams)}
    clock = RealClock() if realtime else SimClock()
    sims, links = {}, {}
    for j, leg in enumerate(("l", "r")):
        lc = getattr(cfg.motors, leg)
        # the motor reports the hip velocity of its leg (in its own direction; t from the motor's creation)
        speed = lambda t, j=j, d=lc.direction: d * float(vel[min(int(t * cfg.loop.rate_hz), len(vel) - 1), j])
        sims[leg] = SimulatedMotor(lc.channel, lc.motor_id, speed_fn=speed if realtime else None)
        links[leg] = MotorLink(
            open_bus("virtual", lc.channel),
            lc.motor_id,
            kt_nm_per_a=cfg.motors.kt_nm_per_a,
            direction=lc.direction,
            iq_limit_a=cfg.motors.iq_limit_a,
            send_retries=cfg.motors.send_retries,
            send_retry_s=cfg.motors.send_retry_s,
            tau_limit_nm=cfg.safety.tau_max_nm,
        )
    meta = {"bundle_sha256": bundle.sha256, "source": "hil_replay", **(metadata or {})}
    slog = SessionLog(log_path, meta, fmt="csv" if str(log_path).endswith(".csv") else "parquet")
    rt = Runtime(cfg, bundle, imus, links, slog, clock=clock)
    rt.on_tick = on_tick
    seconds = (len(angle) - 1) / cfg.loop.rate_hz - cfg.safety.soft_stop_s
    try:
        rt.start_motors()
        stats = rt.run(seconds)
    finally:
        slog.close()
        for s in sims.values():
            s.close()
        for link in links.values():
            link.close()
    log.info("HIL replay: %d ticks, %d missed deadlines, fault=%s", stats.ticks, stats.missed_deadlines, stats.fault)
    return ReplayResult(
        stats, Path(log_path), bundle.sha256, meta.get("motion_source", ""), getattr(rt, "scheduling", "")
    )


def offline_command(checkpoint: str | Path, log_df) -> dict[str, np.ndarray]:
    """The training-side policy on the windows the runtime saw (rebuilt from its logged kinematics).

    Over the longest run of consecutive fresh ticks: torch network -> tau_max*clip -> scipy sosfilt
    from zero state at the first full window, exactly the chain the device runs when no safety
    limit binds. Returns {"index": log rows, "moment": (K, 2), "tau": (K, 2)}.
    """
    ck = load_checkpoint(checkpoint)
    a = log_df[["hip_angle_l", "hip_angle_r"]].to_numpy()
    v = log_df[["hip_vel_l", "hip_vel_r"]].to_numpy()
    ok = np.all(np.isfinite(a), 1) & np.all(np.isfinite(v), 1)
    # longest run of valid rows
    best, start = (0, 0), None
    for i, good in enumerate(np.append(ok, False)):
        if good and start is None:
            start = i
        elif not good and start is not None:
            best = max(best, (i - start, start))
            start = None
    n, s = best
    if n < ck.config.window_samples:
        raise InputError("device log", f"no run of {ck.config.window_samples} valid kinematics rows")
    w = build_windows(a[s : s + n], v[s : s + n], ck.config)
    m = predict_moment(ck.model, w)
    return {
        "index": np.arange(s + ck.config.window_samples - 1, s + n),
        "moment": m,
        "tau": commanded_torque(m, ck.config),
    }
