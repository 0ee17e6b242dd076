"""One control tick without I/O: window -> network -> tau_max*clip -> safety chain -> 6 Hz low-pass.

Order of the chain (per leg): non-finite kinematics or network output -> zero; tau_max * clip(M,
-1, 1); the hip angle/velocity envelope (outside, or NaN: zero); the rate limit; the bundle's
low-pass; the clamp to +-tau_max *after* the low-pass (its step response overshoots by about 4 %
of the step: with the clip before it alone, a reversal from -15 to +15 N*m sent 16.4 N*m); the soft start / soft
stop gain (<= 1). Anything that makes the command untrustworthy (stale IMU, non-finite values, a
leg outside the envelope) zeroes that command *this tick* and resets its rate-limit and filter
state, so it comes back through the rate limit from zero rather than with a jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uniexo_pi.bundle import SIDECAR, Bundle
from uniexo_pi.config import SafetyConfig
from uniexo_pi.errors import DeployError
from uniexo_pi.filters import SosFilter
from uniexo_pi.policy import OnnxPolicy, WindowBuffer

# Log flags (bit mask per tick).
STALE_IMU = 1 << 0
NONFINITE = 1 << 1
ENVELOPE_L = 1 << 2
ENVELOPE_R = 1 << 3
RATE_LIMITED = 1 << 4
SOFT_START = 1 << 5
SOFT_STOP = 1 << 6
MOTOR_FAULT = 1 << 7
REPLY_TIMEOUT = 1 << 8
WARMUP = 1 << 9
DEADLINE_MISSED = 1 << 10
FROZEN_IMU = 1 << 11  # a unit's readings bit-identical for too many samples (counted as stale too)
STALL = 1 << 12  # a loop stall or clock jump longer than safety.max_gap_s: state reset, soft start
TAU_CLAMPED = 1 << 13  # the low-pass output reached +-tau_max and was held there
SEND_RETRY = 1 << 14  # a transient CAN send error was cured by a retry
FLAG_NAMES = {
    STALE_IMU: "stale_imu",
    NONFINITE: "nonfinite",
    ENVELOPE_L: "envelope_l",
    ENVELOPE_R: "envelope_r",
    RATE_LIMITED: "rate_limited",
    SOFT_START: "soft_start",
    SOFT_STOP: "soft_stop",
    MOTOR_FAULT: "motor_fault",
    REPLY_TIMEOUT: "reply_timeout",
    WARMUP: "warmup",
    DEADLINE_MISSED: "deadline_missed",
    FROZEN_IMU: "frozen_imu",
    STALL: "stall",
    TAU_CLAMPED: "tau_clamped",
    SEND_RETRY: "send_retry",
}
_ENVELOPE = (ENVELOPE_L, ENVELOPE_R)


@dataclass
class TickResult:
    moment: np.ndarray  # (2,) network output M (NaN while warming up)
    tau_target: np.ndarray  # (2,) after clip and envelope, before rate limit (N*m)
    tau_cmd: np.ndarray  # (2,) what goes to the motors (N*m)
    gain: float
    flags: int


def check_bundle_fits(bundle: Bundle, rate_hz: float, safety: SafetyConfig, config: str = "device config") -> None:
    """Refuse a bundle this device must not run: trained at another loop rate, or asking for more torque than
    the device's own limit (`safety.tau_max_nm` in `config`), which no bundle can raise."""
    sc, where = bundle.sidecar, bundle.path / SIDECAR
    if abs(sc.rate_hz - rate_hz) > 1e-9:
        raise DeployError(
            where,
            f"{sc.rate_hz:g} Hz, but {config} runs the loop at loop.rate_hz = {rate_hz:g} Hz",
            field="window.rate_hz",
        )
    if sc.tau_max > safety.tau_max_nm:
        raise DeployError(
            where,
            f"{sc.tau_max:g} N*m exceeds this device's limit safety.tau_max_nm = {safety.tau_max_nm:g} N*m ({config}); "
            "refused, not clamped: export within the device's limit",
            field="output.tau_max",
        )


class Controller:
    """Holds the window, the network and the safety state; `step` runs once per tick."""

    def __init__(self, bundle: Bundle, safety: SafetyConfig, rate_hz: float, policy: OnnxPolicy | None = None):
        sc = bundle.sidecar
        check_bundle_fits(bundle, rate_hz, safety)
        # (the device's limit is the ceiling even where a caller skipped the check: min, not the bundle's alone)
        self.safety, self.dt, self.tau_max = safety, 1.0 / rate_hz, min(sc.tau_max, safety.tau_max_nm)
        self.window = WindowBuffer(sc.window_samples)
        self.policy = policy or OnnxPolicy(bundle)
        self.lowpass = SosFilter(sc.filter_sos, 2)
        self._tau_rl = [0.0, 0.0]  # rate-limited torque per leg (N*m), before the low-pass
        self.gain = 0.0
        self.stopping = False

    def request_stop(self) -> None:
        self.stopping = True

    @property
    def stopped(self) -> bool:
        """Soft stop finished: the motors can be switched off."""
        return self.stopping and self.gain <= 0.0

    @property
    def tau_rl(self) -> np.ndarray:
        return np.array(self._tau_rl)

    def _reset_all(self) -> None:
        self._tau_rl[0] = self._tau_rl[1] = 0.0
        self.lowpass.reset()

    def reset(self) -> None:
        """Forget everything (window, rate limit, filter) and ramp up from zero gain again: after a
        gap in the loop the old state describes a gait that is gone."""
        self.window.reset()
        self._reset_all()
        self.gain = 0.0

    def step(self, angle, vel, imu_fresh: bool) -> TickResult:
        """One tick; `angle`, `vel` are the (l, r) hip kinematics (sequences or arrays).

        Two legs of scalar arithmetic: plain floats, the only arrays are the window and the result.
        """
        s = self.safety
        if not imu_fresh:
            # the window would mix old and new samples: drop it, zero now, restart softly
            self.reset()
            return TickResult(np.full(2, np.nan), np.zeros(2), np.zeros(2), 0.0, STALE_IMU | WARMUP)
        if not math.isfinite(float(angle[0]) + float(angle[1]) + float(vel[0]) + float(vel[1])):
            self.reset()  # a NaN in the window would poison the next 30 ticks: start over
            return TickResult(np.full(2, np.nan), np.zeros(2), np.zeros(2), 0.0, NONFINITE | WARMUP)
        self.window.push(angle, vel)
        if not self.window.full:
            return TickResult(np.full(2, np.nan), np.zeros(2), np.zeros(2), self.gain, WARMUP)
        moment = self.policy.moments(self.window.windows())
        m0, m1 = float(moment[0]), float(moment[1])
        if not (math.isfinite(m0) and math.isfinite(m1)):
            self._reset_all()
            self.gain = 0.0
            return TickResult(moment, np.zeros(2), np.zeros(2), 0.0, NONFINITE)
        flags = 0
        if self.stopping:
            flags |= SOFT_STOP
            self.gain = max(0.0, self.gain - (self.dt / s.soft_stop_s if s.soft_stop_s > 0 else 1.0))
        elif self.gain < 1.0:
            flags |= SOFT_START
            self.gain = min(1.0, self.gain + (self.dt / s.soft_start_s if s.soft_start_s > 0 else 1.0))
        gain, tau_max, step_max = self.gain, self.tau_max, s.rate_limit_nm_per_s * self.dt
        tau_rl, lowpass = self._tau_rl, self.lowpass
        target, cmd = [0.0, 0.0], [0.0, 0.0]
        for j, m in enumerate((m0, m1)):
            a, v = float(angle[j]), float(vel[j])
            if not (s.angle_min_rad <= a <= s.angle_max_rad and abs(v) <= s.vel_limit_rad_s):  # NaN: outside
                flags |= _ENVELOPE[j]
                tau_rl[j] = 0.0
                lowpass.reset_channel(j)
                continue  # target and command stay zero
            tau = tau_max * min(1.0, max(-1.0, m))
            target[j] = tau
            delta = tau - tau_rl[j]
            if abs(delta) > step_max:
                flags |= RATE_LIMITED
            tau_rl[j] += min(step_max, max(-step_max, delta))
            y = lowpass.step_channel(j, tau_rl[j])
            if not (-tau_max <= y <= tau_max):  # the filter's overshoot (or a NaN): never past tau_max
                if y != y:
                    flags |= NONFINITE
                    tau_rl[j] = 0.0
                    lowpass.reset_channel(j)
                    y = 0.0
                else:
                    flags |= TAU_CLAMPED
                    y = tau_max if y > 0 else -tau_max
            cmd[j] = gain * y
        return TickResult(moment, np.array(target), np.array(cmd), gain, flags)
