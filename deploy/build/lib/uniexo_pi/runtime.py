"""The 100 Hz control loop: IMUs -> kinematics -> One Euro -> controller -> motors -> log.

Ticks run on absolute deadlines (t0 + k * dt, no drift); a tick whose work ends after the next
deadline counts as missed and the schedule skips ahead rather than bursting. Motor replies are
collected within `reply_timeout_s`; motor error bits, over-temperature or too many consecutive
missing replies latch a fault: both motors get 0x80 (off) and the session ends. 0x80 also goes to
both motors on every exit path (normal end, soft stop, exception, signal).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from uniexo_pi.bundle import Bundle
from uniexo_pi.config import DeviceConfig
from uniexo_pi.controller import DEADLINE_MISSED, MOTOR_FAULT, REPLY_TIMEOUT, Controller
from uniexo_pi.filters import OneEuroFilter
from uniexo_pi.imu import IMU_NAMES, ImuSource
from uniexo_pi.kinematics import hip_kinematics_tick
from uniexo_pi.log import INDEX, SessionLog
from uniexo_pi.motor import (CMD_STATUS1, CMD_TORQUE, MotorLink, comm_timeout_frame, decode_state, decode_status1,
                             describe_errors, simple_frame)

LEGS = ("l", "r")


class RealClock:
    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, t: float) -> None:
        remaining = t - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)


class SimClock:
    """Simulated time for fast replays: sleeping jumps to the deadline; compute takes no time."""

    def __init__(self, t0: float = 0.0):
        self.t = t0

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)


@dataclass
class RunStats:
    ticks: int = 0
    missed_deadlines: int = 0
    stale_ticks: int = 0
    reply_timeouts: dict[str, int] = field(default_factory=lambda: {"l": 0, "r": 0})
    fault: str | None = None
    compute_ms: list[float] = field(default_factory=list)
    tick_ms: list[float] = field(default_factory=list)
    late_ms: list[float] = field(default_factory=list)
    imu_read_ms: list[float] = field(default_factory=list)
    motors_off_sent: bool = False


def set_realtime(priority: int, cpu: int) -> str:
    """SCHED_FIFO (and a core) for the calling thread; returns what was applied or why not."""
    tid = threading.get_native_id()
    notes = []
    if cpu >= 0:
        try:
            os.sched_setaffinity(tid, {cpu})
            notes.append(f"cpu {cpu}")
        except OSError as exc:
            notes.append(f"cpu pinning refused ({exc.strerror})")
    if priority > 0:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            notes.append(f"SCHED_FIFO {priority}")
        except (OSError, AttributeError) as exc:
            notes.append(f"SCHED_FIFO refused ({getattr(exc, 'strerror', exc)})")
    return ", ".join(notes) or "default scheduling"


class Runtime:
    def __init__(self, cfg: DeviceConfig, bundle: Bundle, imus: dict[str, ImuSource], motors: dict[str, MotorLink],
                 log: SessionLog | None = None, clock=None):
        missing = [n for n in IMU_NAMES if n not in imus] + [f"motor {leg}" for leg in LEGS if leg not in motors]
        if missing:
            raise ValueError(f"runtime needs {missing}")
        self.cfg, self.bundle, self.imus, self.motors, self.log = cfg, bundle, imus, motors, log
        self.clock = clock or RealClock()
        self.dt = 1.0 / cfg.loop.rate_hz
        self.controller = Controller(bundle, cfg.safety, cfg.loop.rate_hz)
        oe = cfg.imu.one_euro
        self.one_euro = OneEuroFilter(4, oe.mincutoff, oe.beta, oe.dcutoff)
        self.axis = np.asarray(cfg.imu.flexion_axis, dtype=np.float64)
        self.stop_event = threading.Event()  # soft stop (first signal)
        self.abort_event = threading.Event()  # immediate stop (second signal)
        self.stats = RunStats()
        self._missed = {"l": 0, "r": 0}
        self.on_tick = None  # optional hook(tick, t): fault injection in tests and the HIL replay

    # --- motors -------------------------------------------------------------------------
    def start_motors(self) -> None:
        """Arm the comm-loss timeout and check the status of both motors before any torque."""
        mc = self.cfg.motors
        for leg, link in self.motors.items():
            if link.request(comm_timeout_frame(mc.comm_timeout_ms), 10 * mc.reply_timeout_s) is None:
                raise ConnectionError(f"motor {leg} (id {link.motor_id}): no reply to 0xB3")
            reply = link.request(simple_frame(CMD_STATUS1), 10 * mc.reply_timeout_s)
            if reply is None:
                raise ConnectionError(f"motor {leg}: no reply to 0x9A")
            st = decode_status1(reply)
            if st.error_bits:
                raise RuntimeError(f"motor {leg} reports errors: {describe_errors(st.error_bits)}")

    def motors_off(self) -> None:
        for link in self.motors.values():
            try:
                link.off(self.cfg.motors.reply_timeout_s * 5)
            except Exception:  # keep trying the other motor
                pass
        self.stats.motors_off_sent = True

    def _exchange(self, tau_cmd: np.ndarray, tick: int, row: np.ndarray) -> int:
        mc, s = self.cfg.motors, self.cfg.safety
        flags = 0
        status_tick = tick % mc.status_every == 0
        for j, leg in enumerate(LEGS):
            link = self.motors[leg]
            link.send_torque(float(tau_cmd[j]))
            if status_tick:
                link.send(simple_frame(CMD_STATUS1))
        deadline = time.perf_counter() + mc.reply_timeout_s
        for j, leg in enumerate(LEGS):
            link = self.motors[leg]
            want = {CMD_TORQUE} | ({CMD_STATUS1} if status_tick else set())
            while want:
                reply = link.recv(max(0.0, deadline - time.perf_counter()))
                if reply is None:
                    break
                want.discard(reply[0])
                if reply[0] == CMD_TORQUE:
                    st = decode_state(reply)
                    row[INDEX[f"tau_meas_{leg}"]] = link.torque_of(st)
                    row[INDEX[f"motor_speed_{leg}"]] = link.speed_of(st)
                    row[INDEX[f"motor_temp_{leg}"]] = st.temperature_c
                    if st.temperature_c > s.max_temp_c:
                        self.stats.fault = f"motor {leg} over temperature ({st.temperature_c:.0f} C > {s.max_temp_c:.0f} C)"
                elif reply[0] == CMD_STATUS1:
                    st1 = decode_status1(reply)
                    if st1.error_bits:
                        self.stats.fault = f"motor {leg} error bits: {describe_errors(st1.error_bits)}"
                    if st1.temperature_c > s.max_temp_c:
                        self.stats.fault = f"motor {leg} over temperature ({st1.temperature_c:.0f} C)"
            if CMD_TORQUE in want:
                self._missed[leg] += 1
                self.stats.reply_timeouts[leg] += 1
                flags |= REPLY_TIMEOUT
                if self._missed[leg] >= s.max_missed_replies:
                    self.stats.fault = f"motor {leg}: {self._missed[leg]} consecutive replies missing"
            else:
                self._missed[leg] = 0
            row[INDEX[f"missed_replies_{leg}"]] = self._missed[leg]
        return flags

    # --- loop ---------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> RunStats:
        clock, dt, st, lim = self.clock, self.dt, self.stats, self.cfg.safety.imu_max_age_s
        self.scheduling = set_realtime(self.cfg.loop.realtime_priority, self.cfg.loop.cpu)
        if self.cfg.loop.gil_switch_interval_s > 0:
            # other Python threads (BLE callbacks, log writer) hand the GIL back to the loop sooner
            sys.setswitchinterval(self.cfg.loop.gil_switch_interval_s)
        t0 = clock.now()
        for src in self.imus.values():
            if hasattr(src, "start"):  # simulated units play back from the loop's start
                src.start(t0)
        t_sched = t0
        tick = slot = 0
        try:
            while not self.abort_event.is_set():
                clock.sleep_until(t_sched)
                t_wake = clock.now()
                if self.on_tick is not None:
                    self.on_tick(tick, t_sched - t0)
                row = self.log.row() if self.log is not None else np.full(len(INDEX), np.nan)
                r0 = time.perf_counter()
                # (a BLE unit decodes in its own thread; the simulated one decodes its LpBus bytes here)
                samples = [self.imus[n].latest(t_wake) for n in IMU_NAMES]
                c0 = time.perf_counter()
                st.imu_read_ms.append((c0 - r0) * 1e3)
                ages = [t_wake - s.t_host if s is not None else math.inf for s in samples]
                fresh = all(a <= lim for a in ages)
                angle = vel = np.full(2, np.nan)
                if fresh:
                    p, tl, tr = samples
                    a, v = hip_kinematics_tick(p.quat, (tl.quat, tr.quat), p.gyro, (tl.gyro, tr.gyro), self.axis)
                    filt = self.one_euro(np.array(a + v), t_sched - t0)
                    angle, vel = filt[:2], filt[2:]
                else:
                    st.stale_ticks += 1
                    self.one_euro.reset()
                if duration_s is not None and t_sched - t0 >= duration_s:
                    self.stop_event.set()
                if self.stop_event.is_set():
                    self.controller.request_stop()
                res = self.controller.step(angle, vel, fresh)
                compute = time.perf_counter() - c0
                flags = res.flags
                tau_cmd = res.tau_cmd if self.cfg.loop.assist else np.zeros(2)
                if st.fault is None:
                    flags |= self._exchange(tau_cmd, tick, row)
                if st.fault is not None:
                    flags |= MOTOR_FAULT
                    tau_cmd = np.zeros(2)
                    self.motors_off()
                t_end = clock.now()
                if t_end > t_sched + dt:
                    st.missed_deadlines += 1
                    flags |= DEADLINE_MISSED
                for j, leg in enumerate(LEGS):
                    row[INDEX[f"imu_age_{'thigh_' + leg}"]] = ages[1 + j]
                    row[INDEX[f"hip_angle_{leg}"]] = angle[j]
                    row[INDEX[f"hip_vel_{leg}"]] = vel[j]
                    row[INDEX[f"moment_{leg}"]] = res.moment[j]
                    row[INDEX[f"tau_target_{leg}"]] = res.tau_target[j]
                    row[INDEX[f"tau_cmd_{leg}"]] = tau_cmd[j]
                    if np.isnan(row[INDEX[f"missed_replies_{leg}"]]):
                        row[INDEX[f"missed_replies_{leg}"]] = self._missed[leg]
                row[INDEX["imu_age_pelvis"]] = ages[0]
                row[INDEX["t"]] = t_sched - t0
                row[INDEX["tick"]] = tick
                row[INDEX["late_ms"]] = (t_wake - t_sched) * 1e3
                row[INDEX["compute_ms"]] = compute * 1e3
                row[INDEX["tick_ms"]] = (time.perf_counter() - r0) * 1e3
                row[INDEX["gain"]] = res.gain
                row[INDEX["flags"]] = flags
                st.ticks += 1
                st.compute_ms.append(compute * 1e3)
                st.tick_ms.append(float(row[INDEX["tick_ms"]]))
                st.late_ms.append(float(row[INDEX["late_ms"]]))
                if self.log is not None:
                    self.log.commit()  # (may recycle `row`: read it before)
                if st.fault is not None or self.controller.stopped:
                    break
                tick += 1
                slot += 1
                t_sched = t0 + slot * dt  # absolute, so rounding never accumulates
                now = clock.now()
                if now > t_sched:  # overran: skip the slots already gone
                    slot += math.ceil((now - t_sched) / dt)
                    t_sched = t0 + slot * dt
        finally:
            self.motors_off()
        return st
