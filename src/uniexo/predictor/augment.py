"""Domain randomization of the predictor's input kinematics (paper Sec. "Stage 1"); the target is untouched.

One function per randomization, each on one rollout's (T, 2) hip angle / velocity arrays (legs l, r,
100 Hz), then `randomize` composing them with one seeded draw per rollout:
1. `stance_bump`: a velocity bump in each stance phase (the soft-tissue / sensor bump seen on the thigh
   IMU in mid-stance): a Hann pulse over the middle `bump_width` of the stance, amplitude N(0, 0.35 rad/s),
   on the velocity only (the IMU's angle comes from its fused orientation, not from integrating the gyro).
   Stance = the recorded foot contact; only complete stance phases `bump_stance_s` long get one, so quiet
   standing (one long contact) does not.
2. `time_warp`: the time axis of the rollout is resampled through w(t) = t + a/(2 pi f) (sin(2 pi f t + phi)
   - sin phi): the local rate 1 + a cos(.) moves within +-`time_warp` (30 %: strides that speed up and slow
   down), while the input stays within a/(pi f) of the target's time (95 ms at 30 %, 1 Hz) so that the
   unchanged target still belongs to it. Velocities are resampled and multiplied by the rate, so they stay
   the derivative of the warped angle. Resampling is linear interpolation: the angle's range is kept.
3. `scale_offset`: per leg, angle -> s * angle + o and velocity -> s * velocity (a larger range of motion at
   the same timing), s ~ U(1 - angle_scale, 1 + angle_scale), o ~ N(0, angle_offset_std).
4. `shift`: for each leg's own input the *other* leg is delayed by N(0, 15 ms) (an independent draw per leg:
   the network always sees its own leg unshifted, as the target is its own leg's).
5. Gaussian sensor noise on angle and velocity, per sample.
"""

from __future__ import annotations

import numpy as np

from uniexo.predictor.config import RandomizationConfig

DT = 0.01  # 100 Hz


def _times(n: int, dt: float) -> np.ndarray:
    return np.arange(n) * dt


def warp_times(n: int, rate_dev: float, freq_hz: float, phase: float, dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    """The warped sample times w(t) (clamped to the record) and the local rate dw/dt, both (n,)."""
    t = _times(n, dt)
    om = 2 * np.pi * freq_hz
    w = t + rate_dev / om * (np.sin(om * t + phase) - np.sin(phase))
    return np.clip(w, 0.0, t[-1] if n else 0.0), 1.0 + rate_dev * np.cos(om * t + phase)


def time_warp(
    angle: np.ndarray, velocity: np.ndarray, rate_dev: float, freq_hz: float, phase: float, dt: float = DT
) -> tuple[np.ndarray, np.ndarray]:
    """Both legs resampled at w(t); velocity times the local rate (see the module docstring)."""
    n = len(angle)
    t = _times(n, dt)
    w, rate = warp_times(n, rate_dev, freq_hz, phase, dt)
    a = np.stack([np.interp(w, t, angle[:, j]) for j in range(angle.shape[1])], axis=1)
    v = np.stack([np.interp(w, t, velocity[:, j]) for j in range(velocity.shape[1])], axis=1) * rate[:, None]
    return a, v


def scale_offset(angle: np.ndarray, velocity: np.ndarray, scale: np.ndarray, offset: np.ndarray):
    """Per leg: s * angle + o, s * velocity."""
    return angle * scale + offset, velocity * scale


def shift(x: np.ndarray, delay_s: float, dt: float = DT) -> np.ndarray:
    """x delayed by `delay_s` (x(t - delay), linear interpolation, held at the record's ends), along axis 0."""
    t = _times(len(x), dt)
    if x.ndim == 1:
        return np.interp(t - delay_s, t, x)
    return np.stack([np.interp(t - delay_s, t, x[:, j]) for j in range(x.shape[1])], axis=1)


def stance_runs(contact: np.ndarray, min_steps: int, max_steps: int) -> list[tuple[int, int]]:
    """[start, stop) of the complete contact runs (touchdown and lift-off both inside the record) of one leg
    whose length is within [min_steps, max_steps]."""
    c = np.asarray(contact, dtype=bool)
    edges = np.flatnonzero(np.diff(c.astype(np.int8))) + 1  # first sample after each change
    starts, stops = edges[c[edges]], edges[~c[edges]]
    runs = []
    for s in starts:
        k = np.searchsorted(stops, s, side="right")
        if k < len(stops) and min_steps <= stops[k] - s <= max_steps:
            runs.append((int(s), int(stops[k])))
    return runs


def stance_bump(n: int, runs: list[tuple[int, int]], amplitudes: np.ndarray, width: float) -> np.ndarray:
    """(n,) sum of Hann pulses, one per run, spanning the middle `width` of it, peak `amplitudes[k]`."""
    out = np.zeros(n)
    for (s, e), amp in zip(runs, amplitudes):
        length = e - s
        half = width * length / 2
        mid = s + (length - 1) / 2
        k = np.arange(s, e)
        x = (k - mid) / half if half > 0 else np.full(len(k), np.inf)
        out[s:e] += amp * np.where(np.abs(x) < 1, 0.5 * (1 + np.cos(np.pi * x)), 0.0)
    return out


def randomize(
    angle: np.ndarray,
    velocity: np.ndarray,
    contact: np.ndarray,
    cfg: RandomizationConfig,
    rng: np.random.Generator,
    dt: float = DT,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """One randomized variant of a rollout per leg j (that leg's own input: the other leg shifted for it):
    [(angle (T, 2), velocity (T, 2)) for j in (l, r)]."""
    n = len(angle)
    angle, velocity = np.array(angle, dtype=np.float64), np.array(velocity, dtype=np.float64)
    lo, hi = (int(round(s / dt)) for s in cfg.bump_stance_s)
    for j in range(2):
        runs = stance_runs(contact[:, j], lo, hi)
        velocity[:, j] += stance_bump(n, runs, rng.normal(0.0, cfg.bump_std, len(runs)), cfg.bump_width)
    if n >= 2:
        angle, velocity = time_warp(
            angle,
            velocity,
            rng.uniform(-cfg.time_warp, cfg.time_warp),
            rng.uniform(*cfg.time_warp_hz),
            rng.uniform(0, 2 * np.pi),
            dt,
        )
    scale = rng.uniform(1 - cfg.angle_scale, 1 + cfg.angle_scale, 2)
    angle, velocity = scale_offset(angle, velocity, scale, rng.normal(0.0, cfg.angle_offset_std, 2))
    out = []
    for j in range(2):
        o = 1 - j
        a, v = angle.copy(), velocity.copy()
        delay = rng.normal(0.0, cfg.other_leg_shift_std_s)
        a[:, o], v[:, o] = shift(angle[:, o], delay, dt), shift(velocity[:, o], delay, dt)
        a += rng.normal(0.0, cfg.angle_noise_std, a.shape)
        v += rng.normal(0.0, cfg.velocity_noise_std, v.shape)
        out.append((a, v))
    return out
