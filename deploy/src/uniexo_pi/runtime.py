"""The 100 Hz control loop: IMUs -> kinematics -> One Euro -> controller -> motors -> log.

Ticks run on absolute deadlines (t0 + k * dt, no drift); a tick whose work ends after the next
deadline counts as missed and the schedule skips ahead rather than bursting. A gap longer than
`safety.max_gap_s` (a stall of the loop, the process stopped, a forward clock jump), between two
wake-ups or inside a tick before its command goes out, zeroes that command and resets the filters,
the window and the gain, so torque comes back through the soft start: the motor may already have
switched itself off on its comm-loss timeout, and the old state spans a gap it never saw.
An IMU counts as stale when its newest sample (one whose own counter moved on) is older than
`imu_max_age_s`, or when its readings have been bit-identical for `imu_max_identical` samples.
Motor replies are collected within `reply_timeout_s`; motor error bits, over-temperature, too many
consecutive missing replies or a CAN send that still fails after its bounded retries latch a
fault: both motors get 0x80 (off) and the session ends. 0x80 also goes to both motors on every
exit path (normal end, soft stop, exception, signal).
"""

from __future__ import annotations

import gc
import math
import os
import sys
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from uniexo_pi.bundle import Bundle
from uniexo_pi.config import DeviceConfig
from uniexo_pi.controller import (
    DEADLINE_MISSED,
    FROZEN_IMU,
    MOTOR_FAULT,
    NONFINITE,
    REPLY_TIMEOUT,
    SEND_RETRY,
    STALL,
    Controller,
)
from uniexo_pi.errors import MotorFault, MotorIOError
from uniexo_pi.filters import OneEuroFilter
from uniexo_pi.imu import IMU_NAMES, ImuSource
from uniexo_pi.kinematics import hip_kinematics_tick
from uniexo_pi.log import INDEX, SessionLog
from uniexo_pi.motor import (
    CMD_STATUS1,
    CMD_TORQUE,
    MotorLink,
    comm_timeout_frame,
    decode_state,
    decode_status1,
    describe_errors,
    simple_frame,
)

LEGS = ("l", "r")
_NAN2 = (math.nan, math.nan)
_ZERO2 = np.zeros(2)
# log columns, looked up once (no string formatting or dict lookups by f-string inside a tick)
_C = {k: INDEX[k] for k in ("t", "tick", "late_ms", "compute_ms", "tick_ms", "gain", "flags", "imu_age_pelvis")}
_CL = [
    {
        k: INDEX[f"{k}_{leg}"]
        for k in (
            "imu_age_thigh",
            "hip_angle",
            "hip_vel",
            "moment",
            "tau_target",
            "tau_cmd",
            "tau_meas",
            "motor_speed",
            "motor_temp",
            "missed_replies",
        )
    }
    for leg in LEGS
]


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
    frozen_ticks: int = 0  # ticks with an IMU's readings frozen (also counted in stale_ticks)
    stalls: int = 0  # gaps longer than safety.max_gap_s (state reset, soft start again)
    send_retries: int = 0  # CAN sends that needed a retry (transient errors)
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
    gc_every_ticks = 100  # young-generation collection once a second at 100 Hz
    gc_min_slack_s = 0.005  # ... only with this much time left before the next deadline

    def __init__(
        self,
        cfg: DeviceConfig,
        bundle: Bundle,
        imus: dict[str, ImuSource],
        motors: dict[str, MotorLink],
        log: SessionLog | None = None,
        clock=None,
        policy=None,
    ):
        """`policy`: the bundle's network when the caller loaded it already (`uniexo-pi run` does, before any
        hardware is opened, so a bad graph is a bad-input exit)."""
        missing = [n for n in IMU_NAMES if n not in imus] + [f"motor {leg}" for leg in LEGS if leg not in motors]
        if missing:
            raise ValueError(f"runtime needs {missing}")
        self.cfg, self.bundle, self.imus, self.motors, self.log = cfg, bundle, imus, motors, log
        self.clock = clock or RealClock()
        self.dt = 1.0 / cfg.loop.rate_hz
        self.controller = Controller(bundle, cfg.safety, cfg.loop.rate_hz, policy=policy)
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
                raise MotorFault(f"motor {leg} (id {link.motor_id}): no reply to 0xB3")
            reply = link.request(simple_frame(CMD_STATUS1), 10 * mc.reply_timeout_s)
            if reply is None:
                raise MotorFault(f"motor {leg}: no reply to 0x9A")
            st = decode_status1(reply)
            if st.error_bits:
                raise MotorFault(f"motor {leg} reports errors: {describe_errors(st.error_bits)}")
            if not st.temperature_c <= self.cfg.safety.max_temp_c:
                raise MotorFault(f"motor {leg} over temperature at start ({st.temperature_c:.0f} C)")

    def motors_off(self) -> None:
        for link in self.motors.values():
            try:
                link.off(self.cfg.motors.reply_timeout_s * 5)
            except Exception:  # keep trying the other motor
                pass
        self.stats.motors_off_sent = True

    def _exchange(self, tau_cmd: np.ndarray, tick: int, row: np.ndarray) -> int:
        """Send both commands, collect the replies; a CAN failure that outlived its retries is a fault."""
        try:
            return self._exchange_frames(tau_cmd, tick, row)
        except MotorIOError as exc:
            self.stats.fault = f"CAN: {exc}"
            return 0

    def _exchange_frames(self, tau_cmd: np.ndarray, tick: int, row: np.ndarray) -> int:
        mc, s = self.cfg.motors, self.cfg.safety
        flags = 0
        status_tick = tick % mc.status_every == 0
        retries = 0
        for j, leg in enumerate(LEGS):
            link = self.motors[leg]
            retries += link.send_torque(float(tau_cmd[j]))
            if status_tick:
                retries += link.send(simple_frame(CMD_STATUS1))
        if retries:
            self.stats.send_retries += retries
            flags |= SEND_RETRY
        deadline = time.perf_counter() + mc.reply_timeout_s
        for j, leg in enumerate(LEGS):
            link = self.motors[leg]
            col = _CL[j]
            want = {CMD_TORQUE, CMD_STATUS1} if status_tick else {CMD_TORQUE}
            while want:
                reply = link.recv(max(0.0, deadline - time.perf_counter()))
                if reply is None:
                    break
                want.discard(reply[0])
                if reply[0] == CMD_TORQUE:
                    st = decode_state(reply)
                    row[col["tau_meas"]] = link.torque_of(st)
                    row[col["motor_speed"]] = link.speed_of(st)
                    row[col["motor_temp"]] = st.temperature_c
                    if st.temperature_c > s.max_temp_c:
                        self.stats.fault = (
                            f"motor {leg} over temperature ({st.temperature_c:.0f} C > {s.max_temp_c:.0f} C)"
                        )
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
            row[col["missed_replies"]] = self._missed[leg]
        return flags

    # --- loop ---------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> RunStats:
        """The loop until `duration_s` (then a soft stop), a stop/abort event or a motor fault.

        Python's cyclic garbage collector is the one source of multi-millisecond pauses in the
        loop (a full collection walks every object of the process, in whichever thread happens
        to allocate): for the session, everything alive at the start is frozen out of it, the
        automatic collector is off, and the young generations are collected every
        `gc_every_ticks` ticks right after a tick's work, only when the next deadline is far enough.
        """
        clock, dt, st, lim = self.clock, self.dt, self.stats, self.cfg.safety.imu_max_age_s
        max_run, max_gap = self.cfg.safety.imu_max_identical, self.cfg.safety.max_gap_s
        self.scheduling = set_realtime(self.cfg.loop.realtime_priority, self.cfg.loop.cpu)
        if self.cfg.loop.gil_switch_interval_s > 0:
            # other Python threads (BLE callbacks, log writer) hand the GIL back to the loop sooner
            sys.setswitchinterval(self.cfg.loop.gil_switch_interval_s)
        gc_was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        pc = time.perf_counter
        imus = [self.imus[n] for n in IMU_NAMES]
        axis, assist, controller, one_euro = self.axis, self.cfg.loop.assist, self.controller, self.one_euro
        c_t, c_tick, c_late, c_compute, c_tickms = _C["t"], _C["tick"], _C["late_ms"], _C["compute_ms"], _C["tick_ms"]
        c_gain, c_flags, c_age_p = _C["gain"], _C["flags"], _C["imu_age_pelvis"]
        t0 = clock.now()
        for src in self.imus.values():
            if hasattr(src, "start"):  # simulated units play back from the loop's start
                src.start(t0)
        t_sched = t_prev = t0
        tick = slot = 0
        try:
            while not self.abort_event.is_set():
                clock.sleep_until(t_sched)
                t_wake = clock.now()
                gap = t_wake - t_prev
                t_prev = t_wake
                if self.on_tick is not None:
                    self.on_tick(tick, t_sched - t0)
                row = self.log.row() if self.log is not None else np.full(len(INDEX), np.nan)
                r0 = pc()
                # (a BLE unit decodes in its own thread; the simulated one decodes its LpBus bytes here)
                p, tl, tr = samples = [src.latest(t_wake) for src in imus]
                c0 = pc()
                ages = [t_wake - s.t_host if s is not None else math.inf for s in samples]
                fresh = ages[0] <= lim and ages[1] <= lim and ages[2] <= lim
                pre = 0  # the runtime's own flags of this tick
                if fresh and not (p.run < max_run and tl.run < max_run and tr.run < max_run):
                    fresh = False  # a frozen unit: its counter ticks but its readings do not change
                    pre |= FROZEN_IMU
                    st.frozen_ticks += 1
                if not 0.0 <= gap <= max_gap:  # stalled or the clock jumped: nothing before the gap holds
                    pre |= STALL
                    st.stalls += 1
                    one_euro.reset()
                    controller.reset()
                if fresh:
                    a, v = hip_kinematics_tick(p.quat, (tl.quat, tr.quat), p.gyro, (tl.gyro, tr.gyro), axis)
                    filt = one_euro.filter_floats(a + v, t_sched - t0)
                    angle, vel = filt[:2], filt[2:]
                    if not math.isfinite(filt[0] + filt[1] + filt[2] + filt[3]):
                        # (finite but huge gyro readings overflow; NaN in its state would never leave the filter)
                        pre |= NONFINITE
                        fresh = False
                if not fresh:
                    angle = vel = _NAN2
                    one_euro.reset()
                if duration_s is not None and t_sched - t0 >= duration_s:
                    self.stop_event.set()
                if self.stop_event.is_set():
                    controller.request_stop()
                res = controller.step(angle, vel, fresh)
                compute = pc() - c0
                if not fresh:
                    st.stale_ticks += 1
                st.imu_read_ms.append((c0 - r0) * 1e3)
                flags = res.flags | pre
                tau_cmd = res.tau_cmd if assist else _ZERO2
                gain = res.gain
                t_prev = clock.now()
                if t_prev - t_wake > max_gap:  # stalled inside this tick: its command is too old to send
                    flags |= STALL
                    st.stalls += 1
                    tau_cmd = _ZERO2
                    gain = 0.0
                    one_euro.reset()
                    controller.reset()
                else:
                    t_prev = t_wake  # (the next gap is measured wake to wake)
                if st.fault is None:
                    flags |= self._exchange(tau_cmd, tick, row)
                if st.fault is not None:
                    flags |= MOTOR_FAULT
                    tau_cmd = _ZERO2
                    self.motors_off()
                t_end = clock.now()
                if t_end > t_sched + dt:
                    st.missed_deadlines += 1
                    flags |= DEADLINE_MISSED
                for j in (0, 1):
                    col = _CL[j]
                    row[col["imu_age_thigh"]] = ages[1 + j]
                    row[col["hip_angle"]] = angle[j]
                    row[col["hip_vel"]] = vel[j]
                    row[col["moment"]] = res.moment[j]
                    row[col["tau_target"]] = res.tau_target[j]
                    row[col["tau_cmd"]] = tau_cmd[j]
                    if math.isnan(row[col["missed_replies"]]):
                        row[col["missed_replies"]] = self._missed[LEGS[j]]
                row[c_age_p] = ages[0]
                row[c_t] = t_sched - t0
                row[c_tick] = tick
                late_ms = (t_wake - t_sched) * 1e3
                tick_ms = (pc() - r0) * 1e3
                row[c_late] = late_ms
                row[c_compute] = compute * 1e3
                row[c_tickms] = tick_ms
                row[c_gain] = gain
                row[c_flags] = flags
                st.ticks += 1
                st.compute_ms.append(compute * 1e3)
                st.tick_ms.append(tick_ms)
                st.late_ms.append(late_ms)
                if self.log is not None:
                    self.log.commit()  # (may recycle `row`: read it before)
                if st.fault is not None or controller.stopped:
                    break
                tick += 1
                slot += 1
                t_sched = t0 + slot * dt  # absolute, so rounding never accumulates
                if tick % self.gc_every_ticks == 0 and t_sched - clock.now() > self.gc_min_slack_s:
                    gc.collect(1)  # young objects only: everything older was frozen at the start
                now = clock.now()
                if now > t_sched:  # overran: skip the slots already gone
                    slot += math.ceil((now - t_sched) / dt)
                    t_sched = t0 + slot * dt
        finally:
            self.motors_off()
            gc.unfreeze()
            if gc_was_enabled:
                gc.enable()
        return st
