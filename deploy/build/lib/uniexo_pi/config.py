"""The device configuration (one YAML file on the Pi), as typed dataclasses with checked fields.

Hardware specifics (BLE addresses, CAN channels, motor directions, kt) live here, not in the
bundle: the same bundle runs on any calibrated device. Defaults are the paper's device.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, get_type_hints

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
        checks = [
            (self.loop.rate_hz > 0, "loop.rate_hz", "> 0"),
            (self.imu.backend in ("ble", "sim"), "imu.backend", "ble or sim"),
            (len(self.imu.flexion_axis) == 3 and abs(sum(a * a for a in self.imu.flexion_axis) - 1) < 1e-6,
             "imu.flexion_axis", "a unit 3-vector"),
            (self.motors.kt_nm_per_a > 0, "motors.kt_nm_per_a", "> 0"),
            (self.motors.l.direction in (1, -1) and self.motors.r.direction in (1, -1), "motors.*.direction", "+1 or -1"),
            (self.motors.status_every >= 1, "motors.status_every", ">= 1"),
            (self.safety.imu_max_age_s > 0, "safety.imu_max_age_s", "> 0"),
            (self.safety.rate_limit_nm_per_s > 0, "safety.rate_limit_nm_per_s", "> 0"),
            (self.safety.soft_start_s >= 0 and self.safety.soft_stop_s >= 0, "safety.soft_*_s", ">= 0"),
            (self.safety.angle_min_rad < self.safety.angle_max_rad, "safety.angle_min_rad", "< angle_max_rad"),
            (self.log.format in ("parquet", "csv"), "log.format", "parquet or csv"),
        ]
        for ok, name, expected in checks:
            if not ok:
                raise DeployError(where, f"expected {expected}", field=name)
        if self.imu.backend == "ble":
            for unit in ("pelvis", "thigh_l", "thigh_r"):
                if not getattr(self.imu, unit).address:
                    raise DeployError(where, "BLE address required", field=f"imu.{unit}.address")
            if not self.imu.characteristic:
                raise DeployError(where, "GATT characteristic UUID required", field="imu.characteristic")
        return self


def _build(cls, data: Any, where: str, prefix: str):
    if data is None:
        return cls()
    if not isinstance(data, dict):
        raise DeployError(where, f"expected a mapping, got {type(data).__name__}", field=prefix or None)
    hints = get_type_hints(cls)
    names = {f.name for f in fields(cls)}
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
                kw[key] = typ(value)
            else:
                kw[key] = [float(v) for v in value]
        except (TypeError, ValueError):
            raise DeployError(where, f"{value!r} is not a valid {getattr(typ, '__name__', typ)}", field=name) from None
    return cls(**kw)


def config_from_dict(data: dict[str, Any] | None, where: str = "device config") -> DeviceConfig:
    return _build(DeviceConfig, data or {}, where, "").validate(where)


def load_config(path: str | Path) -> DeviceConfig:
    import yaml

    path = Path(path)
    if not path.is_file():
        raise DeployError(path, "device config not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise DeployError(path, f"not valid YAML ({exc})") from exc
    return config_from_dict(data, where=str(path))
