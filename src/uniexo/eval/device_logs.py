"""Device-log analysis: the paper's hardware results from the Pi's 100 Hz session logs.

Per session (treadmill speed and condition from the log metadata `speed_mps`, `condition`):
gait cycles segmented per leg at peaks of hip flexion (the device has no foot switches; peak
flexion comes just before heel strike), the positive-work fraction eta+ (paper Eq. poswork:
W_t = sum over legs of tau_exo * omega * dt, eta+ = sum max(W_t, 0) / sum |W_t|), net work per
stride per leg, flexion/extension torque peaks, torque and power over the normalised cycle, and
hip phase portraits (angle vs velocity) with and without assistance. Figures go to `reports/`.
The log columns are `uniexo_pi.log.COLUMNS` (a test keeps the two in step); treadmill sessions
recorded with the same schema are read the same way.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from scipy.signal import find_peaks

from uniexo.errors import InputError
from uniexo.eval.figures import pyplot, save
from uniexo.io import write_json
from uniexo_pi.log import read_csv_metadata  # the runtime owns its log format

log = logging.getLogger(__name__)

LEGS = ("l", "r")
REQUIRED_COLUMNS = ("t", "hip_angle_l", "hip_angle_r", "hip_vel_l", "hip_vel_r", "tau_cmd_l", "tau_cmd_r")
CYCLE_POINTS = 101
MIN_STRIDE_S, MAX_STRIDE_S = 0.4, 2.5  # stride periods accepted (running ~0.7 s, slow walking ~1.4 s)


@dataclass
class Session:
    path: Path
    data: Any  # pandas DataFrame
    meta: dict[str, str]

    @property
    def speed(self) -> float | None:
        v = self.meta.get("speed_mps")
        return float(v) if v not in (None, "") else None

    @property
    def condition(self) -> str:
        c = self.meta.get("condition")
        if c:
            return c
        return "assist" if np.nanmax(np.abs(self.data[["tau_cmd_l", "tau_cmd_r"]].to_numpy())) > 1e-6 else "zero"


def read_device_log(path: str | Path) -> Session:
    """A session log (Parquet or CSV with `# key=value` metadata lines) and its metadata."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "device log not found")
    if path.suffix == ".parquet":
        table = pq.read_table(path)
        meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items() if not k.startswith(b"ARROW")}
        df = table.to_pandas()
    elif path.suffix == ".csv":
        meta = {k: str(v) for k, v in read_csv_metadata(path).items()}
        df = pd.read_csv(path, comment="#")
    else:
        raise InputError(path, f"suffix {path.suffix!r}; expected .parquet or .csv")
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(path, f"missing columns {missing}; expected a uniexo-pi session log")
    return Session(path, df, meta)


def positive_work_fraction(tau: np.ndarray, omega: np.ndarray, dt: float) -> float:
    """eta+ (paper Eq. poswork) over samples (T, legs); NaN rows ignored; NaN if no work at all."""
    w = np.nansum(np.asarray(tau) * np.asarray(omega), axis=1) * dt
    total = np.abs(w).sum()
    return float(np.maximum(w, 0.0).sum() / total) if total > 0 else float("nan")


def segment_strides(
    angle: np.ndarray, rate_hz: float, min_period_s: float = MIN_STRIDE_S, max_period_s: float = MAX_STRIDE_S
) -> list[tuple[int, int]]:
    """Strides of one leg as (start, end) sample indices between successive hip-flexion peaks."""
    a = np.asarray(angle, dtype=np.float64)
    ok = np.isfinite(a)
    if ok.sum() < rate_hz * min_period_s * 2:
        return []
    a_f = np.where(ok, a, np.nanmin(a))
    rom = np.nanpercentile(a, 95) - np.nanpercentile(a, 5)
    if rom < np.radians(5):  # standing: no gait cycles
        return []
    peaks, _ = find_peaks(a_f, distance=max(1, int(min_period_s * rate_hz)), prominence=0.3 * rom)
    out = []
    for s, e in zip(peaks[:-1], peaks[1:]):
        if min_period_s * rate_hz <= e - s <= max_period_s * rate_hz and ok[s : e + 1].all():
            out.append((int(s), int(e)))
    return out


def _resample(x: np.ndarray, n: int = CYCLE_POINTS) -> np.ndarray:
    return np.interp(np.linspace(0, 1, n), np.linspace(0, 1, len(x)), x)


@dataclass
class SessionMetrics:
    speed: float | None
    condition: str
    path: str
    eta_plus: float
    strides: dict[str, int]
    net_work_j: dict[str, float]  # mean per stride per leg
    flexion_peak_nm: dict[str, float]  # mean over strides of the max torque
    extension_peak_nm: dict[str, float]  # mean over strides of the min torque
    stride_s: dict[str, float]
    hip_rom_deg: dict[str, float]
    cycles: dict[str, dict[str, np.ndarray]] = field(repr=False, default_factory=dict)  # leg -> quantity -> (n, 101)

    def summary(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "cycles"}


def analyse_session(s: Session) -> SessionMetrics:
    df = s.data
    rate = float(s.meta.get("rate_hz", 100.0))
    dt = 1.0 / rate
    tau = df[["tau_cmd_l", "tau_cmd_r"]].to_numpy(dtype=np.float64)
    omega = df[["hip_vel_l", "hip_vel_r"]].to_numpy(dtype=np.float64)
    angle = df[["hip_angle_l", "hip_angle_r"]].to_numpy(dtype=np.float64)
    strides, work, flex, ext, period, rom, cycles = {}, {}, {}, {}, {}, {}, {}
    for j, leg in enumerate(LEGS):
        segs = segment_strides(angle[:, j], rate)
        strides[leg] = len(segs)
        power = tau[:, j] * omega[:, j]
        w = [float(np.sum(power[a:b]) * dt) for a, b in segs]
        work[leg] = float(np.mean(w)) if w else float("nan")
        flex[leg] = float(np.mean([tau[a:b, j].max() for a, b in segs])) if segs else float("nan")
        ext[leg] = float(np.mean([tau[a:b, j].min() for a, b in segs])) if segs else float("nan")
        period[leg] = float(np.mean([(b - a) * dt for a, b in segs])) if segs else float("nan")
        rom[leg] = float(np.degrees(np.mean([np.ptp(angle[a:b, j]) for a, b in segs]))) if segs else float("nan")
        cycles[leg] = {
            name: np.array([_resample(x[a : b + 1]) for a, b in segs]).reshape(-1, CYCLE_POINTS)
            for name, x in (("torque", tau[:, j]), ("power", power), ("angle", angle[:, j]), ("velocity", omega[:, j]))
        }
    return SessionMetrics(
        s.speed,
        s.condition,
        str(s.path),
        positive_work_fraction(tau, omega, dt),
        strides,
        work,
        flex,
        ext,
        period,
        rom,
        cycles,
    )


def analyse_logs(paths: list[str | Path], out_dir: str | Path = "reports/device") -> dict[str, Any]:
    """Metrics of every session, grouped by (speed, condition), figures and metrics.json in `out_dir`."""
    if not paths:
        raise InputError("device logs", "no session logs given")
    out_dir = Path(out_dir)
    results = [analyse_session(read_device_log(p)) for p in paths]
    for r in results:
        log.info(
            "%s: speed %s, %s, eta+ %.3f, strides %s", Path(r.path).name, r.speed, r.condition, r.eta_plus, r.strides
        )
    groups: dict[str, Any] = {}
    for r in results:
        key = f"{'unknown' if r.speed is None else f'{r.speed:g}'}_{r.condition}"
        groups.setdefault(key, []).append(r.summary())
    assisted = [r for r in results if r.condition != "zero"]
    overall = {
        "sessions": len(results),
        "eta_plus_mean": float(np.nanmean([r.eta_plus for r in assisted])) if assisted else float("nan"),
        "eta_plus_std": float(np.nanstd([r.eta_plus for r in assisted])) if assisted else float("nan"),
        "net_work_per_stride_j_range": [
            float(np.nanmin([np.nanmean(list(r.net_work_j.values())) for r in assisted])),
            float(np.nanmax([np.nanmean(list(r.net_work_j.values())) for r in assisted])),
        ]
        if assisted
        else None,
    }
    metrics = {"overall": overall, "groups": groups}
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "metrics.json", metrics)
    plot_speed_profiles(results, out_dir / "torque_power_by_speed.png")
    plot_phase_portraits(results, out_dir / "phase_portraits.png")
    plot_work_loops(results, out_dir / "work_loops.png")
    return metrics


def _by_speed(results: list[SessionMetrics], condition_zero: bool) -> dict[Any, list[SessionMetrics]]:
    d: dict[Any, list[SessionMetrics]] = {}
    for r in results:
        if (r.condition == "zero") == condition_zero:
            d.setdefault(r.speed, []).append(r)
    return dict(sorted(d.items(), key=lambda kv: (kv[0] is None, kv[0] or 0.0)))


def _stack(rs: list[SessionMetrics], leg: str, q: str) -> np.ndarray:
    arrs = [r.cycles[leg][q] for r in rs if r.cycles.get(leg) is not None and len(r.cycles[leg][q])]
    return np.concatenate(arrs) if arrs else np.zeros((0, CYCLE_POINTS))


def plot_speed_profiles(results: list[SessionMetrics], path: Path, leg: str = "r") -> None:
    """Torque and power over the gait cycle at each speed (mean +- 1 std), like the paper's Fig. exp1profile."""
    plt = pyplot()

    fig, axes = plt.subplots(2, 1, figsize=(5, 5), sharex=True)
    x = np.linspace(0, 100, CYCLE_POINTS)
    for speed, rs in _by_speed(results, condition_zero=False).items():
        for ax, q, unit in ((axes[0], "torque", "N·m"), (axes[1], "power", "W")):
            c = _stack(rs, leg, q)
            if not len(c):
                continue
            m, sd = c.mean(0), c.std(0)
            ax.plot(x, m, label=f"{speed:g} m/s" if speed is not None else "session")
            ax.fill_between(x, m - sd, m + sd, alpha=0.2)
            ax.set_ylabel(f"{q} ({unit})")
    axes[1].set_xlabel("gait cycle (%)")
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"exoskeleton torque and power, leg {leg}")
    fig.tight_layout()
    save(fig, path, dpi=120)


def plot_phase_portraits(results: list[SessionMetrics], path: Path, leg: str = "r") -> None:
    """Hip angle vs angular velocity, mean cycle per speed, with and without assistance."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(5, 4))
    for zero, style in ((True, "--"), (False, "-")):
        for speed, rs in _by_speed(results, condition_zero=zero).items():
            a, v = _stack(rs, leg, "angle"), _stack(rs, leg, "velocity")
            if len(a):
                ax.plot(
                    np.degrees(a.mean(0)),
                    np.degrees(v.mean(0)),
                    style,
                    label=f"{'zero' if zero else 'assist'} {speed:g} m/s"
                    if speed is not None
                    else ("zero" if zero else "assist"),
                )
    ax.set_xlabel("hip angle (deg)")
    ax.set_ylabel("hip velocity (deg/s)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save(fig, path, dpi=120)


def plot_work_loops(results: list[SessionMetrics], path: Path, leg: str = "r") -> None:
    """Torque against hip angle over the cycle (work loops) per speed, coloured by cycle phase."""
    plt = pyplot()

    groups = _by_speed(results, condition_zero=False)
    fig, axes = plt.subplots(1, max(1, len(groups)), figsize=(3 * max(1, len(groups)), 3), squeeze=False)
    for ax, (speed, rs) in zip(axes[0], groups.items()):
        a, t = _stack(rs, leg, "angle"), _stack(rs, leg, "torque")
        if len(a):
            ax.scatter(np.degrees(a.mean(0)), t.mean(0), c=np.linspace(0, 1, CYCLE_POINTS), cmap="viridis", s=6)
        ax.set_title(f"{speed:g} m/s" if speed is not None else "session", fontsize=9)
        ax.set_xlabel("hip angle (deg)")
    axes[0][0].set_ylabel("torque (N·m)")
    fig.tight_layout()
    save(fig, path, dpi=120)
