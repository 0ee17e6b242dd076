"""One control tick without I/O: window -> network -> tau_max*clip -> safety chain -> 6 Hz low-pass.

Order of the chain (per leg): non-finite network output -> zero; tau_max * clip(M, -1, 1); the
hip angle/velocity envelope (outside: zero); the rate limit; the bundle's low-pass; the soft
start / soft stop gain. Anything that makes the command untrustworthy (stale IMU, non-finite
output, a leg outside the envelope) zeroes that command *this tick* and resets its rate-limit and
filter state, so it comes back through the rate limit from zero rather than with a jump.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uniexo_pi.bundle import Bundle
from uniexo_pi.config import SafetyConfig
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
FLAG_NAMES = {STALE_IMU: "stale_imu", NONFINITE: "nonfinite", ENVELOPE_L: "envelope_l", ENVELOPE_R: "envelope_r",
              RATE_LIMITED: "rate_limited", SOFT_START: "soft_start", SOFT_STOP: "soft_stop",
              MOTOR_FAULT: "motor_fault", REPLY_TIMEOUT: "reply_timeout", WARMUP: "warmup",
              DEADLINE_MISSED: "deadline_missed"}


@dataclass
class TickResult:
    moment: np.ndarray  # (2,) network output M (NaN while warming up)
    tau_target: np.ndarray  # (2,) after clip and envelope, before rate limit (N*m)
    tau_cmd: np.ndarray  # (2,) what goes to the motors (N*m)
    gain: float
    flags: int


class Controller:
    """Holds the window, the network and the safety state; `step` runs once per tick."""

    def __init__(self, bundle: Bundle, safety: SafetyConfig, rate_hz: float, policy: OnnxPolicy | None = None):
        sc = bundle.sidecar
        if abs(sc.rate_hz - rate_hz) > 1e-9:
            raise ValueError(f"bundle trained at {sc.rate_hz} Hz; the loop runs at {rate_hz} Hz")
        self.safety, self.dt, self.tau_max = safety, 1.0 / rate_hz, sc.tau_max
        self.window = WindowBuffer(sc.window_samples)
        self.policy = policy or OnnxPolicy(bundle)
        self.lowpass = SosFilter(sc.filter_sos, 2)
        self.tau_rl = np.zeros(2)
        self.gain = 0.0
        self.stopping = False

    def request_stop(self) -> None:
        self.stopping = True

    @property
    def stopped(self) -> bool:
        """Soft stop finished: the motors can be switched off."""
        return self.stopping and self.gain <= 0.0

    def _reset(self, legs: np.ndarray) -> None:
        self.tau_rl[legs] = 0.0
        self.lowpass.reset(legs)

    def step(self, angle: np.ndarray, vel: np.ndarray, imu_fresh: bool) -> TickResult:
        s = self.safety
        flags = 0
        zero = np.zeros(2)
        if not imu_fresh:
            # the window would mix old and new samples: drop it, zero now, restart softly
            self.window.reset()
            self._reset(np.ones(2, dtype=bool))
            self.gain = 0.0
            return TickResult(np.full(2, np.nan), zero, zero.copy(), 0.0, STALE_IMU | WARMUP)
        self.window.push(angle, vel)
        if not self.window.full:
            return TickResult(np.full(2, np.nan), zero, zero.copy(), self.gain, WARMUP)
        moment = self.policy.moments(self.window.windows())
        bad = ~np.isfinite(moment)
        if bad.any():
            flags |= NONFINITE
            self._reset(np.ones(2, dtype=bool))
            self.gain = 0.0
            return TickResult(moment, zero, zero.copy(), 0.0, flags)
        tau = self.tau_max * np.clip(moment, -1.0, 1.0)
        outside = (angle < s.angle_min_rad) | (angle > s.angle_max_rad) | (np.abs(vel) > s.vel_limit_rad_s)
        if outside[0]:
            flags |= ENVELOPE_L
        if outside[1]:
            flags |= ENVELOPE_R
        tau = np.where(outside, 0.0, tau)
        self._reset(outside)
        step_max = s.rate_limit_nm_per_s * self.dt
        delta = tau - self.tau_rl
        if np.any(np.abs(delta) > step_max):
            flags |= RATE_LIMITED
        self.tau_rl = np.where(outside, 0.0, self.tau_rl + np.clip(delta, -step_max, step_max))
        filtered = self.lowpass.step(self.tau_rl)
        if self.stopping:
            flags |= SOFT_STOP
            self.gain = max(0.0, self.gain - (self.dt / s.soft_stop_s if s.soft_stop_s > 0 else 1.0))
        elif self.gain < 1.0:
            flags |= SOFT_START
            self.gain = min(1.0, self.gain + (self.dt / s.soft_start_s if s.soft_start_s > 0 else 1.0))
        cmd = np.where(outside, 0.0, self.gain * filtered)
        return TickResult(moment, tau, cmd, self.gain, flags)
