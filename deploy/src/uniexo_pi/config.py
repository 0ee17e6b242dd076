"""The device configuration (one YAML file on the Pi), as typed dataclasses with checked fields.

Hardware specifics (BLE addresses, CAN channels, motor directions, kt) live here, not in the
bundle: the same bundle runs on any calibrated device. Defaults are the paper's device.
Every number that a safety rule compares against is checked at load (finite, sign, range): a
NaN limit never trips (NaN comparisons are false) and a negative current limit inverts the clamp,
so such a file is refused with the key named rather than run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, get_type_hints

import yaml

from uniexo_pi.bundle import MAX_TAU_NM
from uniexo_pi.errors import DeployError


@dataclass
class LoopConfig:
    rate_hz: float = 100.0
    realtime_priority: int = 0  # SCHED_FIFO priority of the control thread; 0 keeps the default policy
    cpu: int = -1  # pin the control thread to this core (-1: no pinning)
    gil_switch_interval_s: float = 0.0005  # Python's default 5 ms would let a busy thread delay a tick
    assist: bool = True  # False: the "zero assist" condition (motors on, zero torque, the policy still logged)


@dataclass
class OneEuroConfig:
    # the paper gives no values: these keep the lag at walking cadence under ~10 deg of phase; tune on the device
    mincutoff: float = 3.0  # Hz
    beta: float = 1.0
    dcutoff: float = 1.0  # Hz


@dataclass
class ImuUnitConfig:
    address: str = ""  # BLE MAC address
    sensor_id: int = 1


@dataclass
class ImuConfig:
    backend: str = "ble"  # ble | sim
    characteristic: str = ""  # GATT characteristic that notifies LpBus bytes
    timestamp_lsb_s: float = 0.002
    gyro_in_degrees: bool = False
    flexion_axis: list[float] = field(default_factory=lambda: [0.0, -1.0, 0.0])
    one_euro: OneEuroConfig = field(default_factory=OneEuroConfig)
    pelvis: ImuUnitConfig = field(default_factory=ImuUnitConfig)
    thigh_l: ImuUnitConfig = field(default_factory=lambda: ImuUnitConfig(sensor_id=2))
    thigh_r: ImuUnitConfig = field(default_factory=lambda: ImuUnitConfig(sensor_id=3))


@dataclass
class MotorLegConfig:
    channel: str = "can0"
    motor_id: int = 1
    direction: int = 1  # +1 / -1: motor current sign for hip flexion torque on this side


@dataclass
class MotorsConfig:
    interface: str = "socketcan"  # socketcan on the Pi; virtual in tests
    bitrate: int = 1_000_000
    kt_nm_per_a: float = 3.13  # output torque per A of iq (X8-25 rated values; calibrate)
    iq_limit_a: float = 8.0  # 25 N*m peak / 3.13 N*m/A
    reply_timeout_s: float = 0.002
    comm_timeout_ms: int = 100  # 0xB3: the motor switches off when commands stop this long
    status_every: int = 10  # ticks between 0x9A status reads (error bits, voltage)
    send_retries: int = 3  # a transient CAN send error (ENOBUFS, full queue) is retried this often ...
    send_retry_s: float = 0.001  # ... within this much time per frame; then it is a fault
    l: MotorLegConfig = field(default_factory=lambda: MotorLegConfig("can0", 1, 1))
    r: MotorLegConfig = field(default_factory=lambda: MotorLegConfig("can1", 1, -1))


@dataclass
class SafetyConfig:
    imu_max_age_s: float = 0.05
    rate_limit_nm_per_s: float = 400.0  # on the clipped command, before the low-pass
    soft_start_s: float = 2.0
    soft_stop_s: float = 1.0
    angle_min_rad: float = -0.6  # hip extension limit
    angle_max_rad: float = 1.75  # hip flexion limit
    vel_limit_rad_s: float = 12.0
    max_temp_c: float = 70.0
    max_missed_replies: int = 5  # consecutive torque replies missing -> motors off
    imu_max_identical: int = 10  # this many bit-identical samples in a row: a frozen unit, treated as stale
    max_gap_s: float = 0.05  # a loop stall / clock jump longer than this: torque zero, state reset, soft start
    # this device's own torque limit (N*m at the hip), whatever a bundle says: `uniexo-pi run` refuses a bundle
    # whose tau_max exceeds it, and the motor link clamps every command to it
    tau_max_nm: float = 15.0


@dataclass
class LogConfig:
    dir: str = "~/uniexo/logs"
    format: str = "parquet"  # parquet | csv


@dataclass
class DeviceConfig:
    loop: LoopConfig = field(default_factory=LoopConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)
    motors: MotorsConfig = field(default_factory=MotorsConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    log: LogConfig = field(default_factory=LogConfig)

    def validate(self, where: str = "device config") -> "DeviceConfig":
        for ok, name, expected in self._checks():
            if not ok:
                raise DeployError(where, f"{_value_of(self, name)!r}; expected {expected}", field=name)
        if self.imu.backend == "ble":
            for unit in ("pelvis", "thigh_l", "thigh_r"):
                if not getattr(self.imu, unit).address:
                    raise DeployError(where, "BLE address required", field=f"imu.{unit}.address")
            if not self.imu.characteristic:
                raise DeployError(where, "GATT characteristic UUID required", field="imu.characteristic")
        return self

    def _checks(self) -> list[tuple[bool, str, str]]:
        """(ok, dotted key, what was expected), in file order; `_in` is False for NaN and inf."""
        lp, imu, mc, s = self.loop, self.imu, self.motors, self.safety
        dt = 1.0 / lp.rate_hz if _in(lp.rate_hz, 0, 1000) and lp.rate_hz > 0 else math.nan
        axis = imu.flexion_axis
        return [
            (_in(lp.rate_hz, 0, 1000) and lp.rate_hz > 0, "loop.rate_hz", "a finite rate in (0, 1000] Hz"),
            (0 <= lp.realtime_priority <= 99, "loop.realtime_priority", "0 .. 99"),
            (lp.cpu >= -1, "loop.cpu", ">= -1"),
            (_in(lp.gil_switch_interval_s, 0, 0.1), "loop.gil_switch_interval_s", "finite, 0 .. 0.1 s"),
            (imu.backend in ("ble", "sim"), "imu.backend", "ble or sim"),
            (_in(imu.timestamp_lsb_s, 0, 1) and imu.timestamp_lsb_s > 0, "imu.timestamp_lsb_s", "finite, > 0 s"),
            (
                len(axis) == 3 and all(math.isfinite(a) for a in axis) and abs(sum(a * a for a in axis) - 1) < 1e-6,
                "imu.flexion_axis",
                "a unit 3-vector",
            ),
            (
                _in(imu.one_euro.mincutoff, 0, 1e3) and imu.one_euro.mincutoff > 0,
                "imu.one_euro.mincutoff",
                "finite, > 0 Hz",
            ),
            (_in(imu.one_euro.beta, 0, 1e3), "imu.one_euro.beta", "finite, >= 0"),
            (_in(imu.one_euro.dcutoff, 0, 1e3) and imu.one_euro.dcutoff > 0, "imu.one_euro.dcutoff", "finite, > 0 Hz"),
            *[
                (0 <= getattr(imu, u).sensor_id <= 0xFFFF, f"imu.{u}.sensor_id", "0 .. 65535")
                for u in ("pelvis", "thigh_l", "thigh_r")
            ],
            (_in(mc.kt_nm_per_a, 0, 100) and mc.kt_nm_per_a > 0, "motors.kt_nm_per_a", "finite, > 0 N*m/A"),
            (
                _in(mc.iq_limit_a, 0, 327.67) and mc.iq_limit_a > 0,
                "motors.iq_limit_a",
                "finite, > 0 and <= 327.67 A (the 0xA1 frame's range)",
            ),
            (_in(mc.reply_timeout_s, 0, 1) and mc.reply_timeout_s > 0, "motors.reply_timeout_s", "finite, in (0, 1] s"),
            (
                _in(mc.comm_timeout_ms, 2000 * dt, 1000),
                "motors.comm_timeout_ms",
                "at least two ticks and at most 1000 ms (0 would switch the motor's own comm-loss stop off)",
            ),
            (
                _in(mc.kt_nm_per_a * mc.iq_limit_a, 0, MAX_TAU_NM),
                "motors.iq_limit_a",
                f"kt_nm_per_a * iq_limit_a (the motor's current cap as torque) <= {MAX_TAU_NM:g} N*m",
            ),
            (1 <= mc.status_every <= lp.rate_hz, "motors.status_every", "1 .. one second of ticks (loop.rate_hz)"),
            (0 <= mc.send_retries <= 10, "motors.send_retries", "0 .. 10"),
            (
                _in(mc.send_retry_s, 0, dt / 8),
                "motors.send_retry_s",
                "finite, 0 .. an eighth of a tick (a tick sends up to four frames)",
            ),
            *[(getattr(mc, leg).direction in (1, -1), f"motors.{leg}.direction", "+1 or -1") for leg in ("l", "r")],
            *[(1 <= getattr(mc, leg).motor_id <= 32, f"motors.{leg}.motor_id", "1 .. 32") for leg in ("l", "r")],
            (_in(s.imu_max_age_s, 0, 1) and s.imu_max_age_s > 0, "safety.imu_max_age_s", "finite, in (0, 1] s"),
            (
                _in(s.rate_limit_nm_per_s, 0, 1e5) and s.rate_limit_nm_per_s > 0,
                "safety.rate_limit_nm_per_s",
                "finite, > 0 N*m/s",
            ),
            (_in(s.soft_start_s, 0, 60), "safety.soft_start_s", "finite, 0 .. 60 s"),
            (_in(s.soft_stop_s, 0, 60), "safety.soft_stop_s", "finite, 0 .. 60 s"),
            (_in(s.angle_min_rad, -math.pi, math.pi), "safety.angle_min_rad", "finite, within [-pi, pi]"),
            (
                _in(s.angle_max_rad, -math.pi, math.pi) and s.angle_min_rad < s.angle_max_rad,
                "safety.angle_max_rad",
                "finite, within [-pi, pi] and > angle_min_rad",
            ),
            (_in(s.vel_limit_rad_s, 0, 100) and s.vel_limit_rad_s > 0, "safety.vel_limit_rad_s", "finite, > 0 rad/s"),
            (_in(s.max_temp_c, 0, 120) and s.max_temp_c > 0, "safety.max_temp_c", "finite, in (0, 120] C"),
            (1 <= s.max_missed_replies <= 100, "safety.max_missed_replies", "1 .. 100"),
            (2 <= s.imu_max_identical <= 1000, "safety.imu_max_identical", "2 .. 1000 samples"),
            (
                _in(s.max_gap_s, dt, mc.comm_timeout_ms / 1000) and s.max_gap_s > dt,
                "safety.max_gap_s",
                "finite, longer than one tick and at most motors.comm_timeout_ms",
            ),
            (
                _in(s.tau_max_nm, 0, MAX_TAU_NM) and s.tau_max_nm > 0,
                "safety.tau_max_nm",
                f"finite, in (0, {MAX_TAU_NM:g}] N*m",
            ),
            (self.log.format in ("parquet", "csv"), "log.format", "parquet or csv"),
        ]


def _in(x: float, lo: float, hi: float) -> bool:
    """lo <= x <= hi for a finite x (False for NaN, inf, and NaN bounds)."""
    return math.isfinite(x) and lo <= x <= hi


def _value_of(cfg: DeviceConfig, dotted: str):
    obj = cfg
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _build(cls, data: Any, where: str, prefix: str):
    if data is None:
        return cls()
    if not isinstance(data, dict):
        raise DeployError(where, f"expected a mapping, got {type(data).__name__}", field=prefix or None)
    hints = get_type_hints(cls)
    names = {f.name for f in fields(cls)}
    odd = [k for k in data if not isinstance(k, str)]
    if odd:
        raise DeployError(
            where, f"key {odd[0]!r} is not a name; expected some of {sorted(names)}", field=prefix or None
        )
    unknown = sorted(set(data) - names)
    if unknown:
        raise DeployError(where, f"unknown keys {unknown}; expected some of {sorted(names)}", field=prefix or None)
    kw = {}
    for key, value in data.items():
        typ, name = hints[key], f"{prefix}{key}"
        if is_dataclass(typ):
            kw[key] = _build(typ, value, where, name + ".")
            continue
        try:
            if typ is bool:
                if not isinstance(value, bool):
                    raise TypeError
                kw[key] = value
            elif typ in (int, float, str):
                if typ is not str and isinstance(value, bool):
                    raise TypeError
                if typ is int and isinstance(value, float) and not value.is_integer():
                    raise ValueError  # int(2.7) would silently be 2
                kw[key] = typ(value)
            else:
                kw[key] = [float(v) for v in value]
        except (TypeError, ValueError, OverflowError):
            raise DeployError(where, f"{value!r} is not a valid {getattr(typ, '__name__', typ)}", field=name) from None
    return cls(**kw)


def config_from_dict(data: dict[str, Any] | None, where: str = "device config") -> DeviceConfig:
    return _build(DeviceConfig, data or {}, where, "").validate(where)


def load_config(path: str | Path) -> DeviceConfig:
    path = Path(path)
    if not path.is_file():
        raise DeployError(path, "device config not found")
    try:
        data = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except _DuplicateKey as exc:
        raise DeployError(path, f"key given twice (lines {exc.lines}); keep one", field=exc.key) from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise DeployError(path, f"not valid YAML ({' '.join(str(exc).split())})") from None
    except OSError as exc:
        raise DeployError(path, f"cannot be read ({exc.strerror or exc})") from None
    return config_from_dict(data, where=str(path))


class _DuplicateKey(Exception):
    def __init__(self, key: str, lines: str):
        self.key, self.lines = key, lines


class _UniqueKeyLoader(yaml.SafeLoader):
    """safe_load, but a key given twice in one mapping is an error: YAML lets the last one win silently, so a
    second `iq_limit_a` or `imu:` would replace the first without a word."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            mark = key_node.start_mark
            try:
                first = seen.setdefault(key, mark)
            except TypeError:  # an unhashable key (a list): SafeLoader says so itself
                break
            if first is not mark:
                raise _DuplicateKey(str(key), f"{first.line + 1} and {mark.line + 1}")
        return super().construct_mapping(node, deep=deep)
