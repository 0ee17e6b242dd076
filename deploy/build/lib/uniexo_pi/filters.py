"""Causal filters of the runtime, vectorised over channels (legs, signals).

- `SosFilter`: the command low-pass, second-order sections from the bundle's sidecar, transposed
  direct form II per section (the same recursion as scipy.signal.sosfilt, so the device and the
  training side compute the same numbers).
- `OneEuroFilter`: Casiez, Roussel & Vogel (CHI 2012), the reference algorithm: an adaptive
  first-order low-pass whose cutoff rises with the filtered speed of the signal
  (fc = mincutoff + beta * |dx_hat|), so slow motion is smoothed and fast motion lags little.
"""

from __future__ import annotations

import math

import numpy as np


class SosFilter:
    """y = sosfilt(sos, x) one sample at a time for C independent channels."""

    def __init__(self, sos: np.ndarray, channels: int):
        self.sos = np.asarray(sos, dtype=np.float64)
        self.channels = channels
        self.zi = np.zeros((self.sos.shape[0], 2, channels))

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Zero the state (of the channels where `mask` is True)."""
        if mask is None:
            self.zi[:] = 0.0
        else:
            self.zi[:, :, np.asarray(mask, dtype=bool)] = 0.0

    def step(self, x: np.ndarray) -> np.ndarray:
        y = np.array(x, dtype=np.float64)
        for s, (b0, b1, b2, _a0, a1, a2) in enumerate(self.sos):
            z = self.zi[s]
            out = b0 * y + z[0]
            z[0] = b1 * y - a1 * out + z[1]
            z[1] = b2 * y - a2 * out
            y = out
        return y


def _alpha(cutoff: np.ndarray | float, dt: float) -> np.ndarray | float:
    tau = 1.0 / (2.0 * math.pi * cutoff)
    return 1.0 / (1.0 + tau / dt)


class OneEuroFilter:
    """One Euro filter over a vector of channels; `dt` from sample timestamps (first sample passes)."""

    def __init__(self, channels: int, mincutoff: float = 1.0, beta: float = 0.0, dcutoff: float = 1.0):
        if mincutoff <= 0 or dcutoff <= 0 or beta < 0:
            raise ValueError(f"One Euro params need mincutoff > 0, dcutoff > 0, beta >= 0; got {mincutoff}, {dcutoff}, {beta}")
        self.mincutoff, self.beta, self.dcutoff = float(mincutoff), float(beta), float(dcutoff)
        self.x_prev = np.zeros(channels)
        self.dx_prev = np.zeros(channels)
        self.t_prev: float | None = None

    def reset(self) -> None:
        self.t_prev = None

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if self.t_prev is None:
            self.x_prev = x.copy()
            self.dx_prev = np.zeros_like(x)
            self.t_prev = t
            return x.copy()
        dt = t - self.t_prev
        if dt <= 0:  # a repeated sample: nothing new to filter
            return self.x_prev.copy()
        dx = (x - self.x_prev) / dt
        a_d = _alpha(self.dcutoff, dt)
        dx_hat = a_d * dx + (1.0 - a_d) * self.dx_prev
        cutoff = self.mincutoff + self.beta * np.abs(dx_hat)
        a = _alpha(cutoff, dt)
        x_hat = a * x + (1.0 - a) * self.x_prev
        self.x_prev, self.dx_prev, self.t_prev = x_hat, dx_hat, t
        return x_hat.copy()
