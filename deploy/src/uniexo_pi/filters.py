"""Causal filters of the runtime, over a few independent channels (legs, signals).

- `SosFilter`: the command low-pass, second-order sections from the bundle's sidecar, transposed
  direct form II per section (the same recursion as scipy.signal.sosfilt, so the device and the
  training side compute the same numbers).
- `OneEuroFilter`: Casiez, Roussel & Vogel (CHI 2012), the reference algorithm: an adaptive
  first-order low-pass whose cutoff rises with the filtered speed of the signal
  (fc = mincutoff + beta * |dx_hat|), so slow motion is smoothed and fast motion lags little.

Both run on 2 or 4 channels per 10 ms tick, where numpy's per-call overhead (~1 us a ufunc, far
more with cold caches) costs more than the arithmetic: the state lives in Python floats and
`step_floats` / `filter_floats` are the hot path. The ndarray methods wrap them; the operations
and their order are those of the vectorised form, so results are bit-identical either way.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

_TWO_PI = 2.0 * math.pi


class SosFilter:
    """y = sosfilt(sos, x) one sample at a time for C independent channels."""

    def __init__(self, sos: np.ndarray, channels: int):
        self.sos = np.asarray(sos, dtype=np.float64)
        self.channels = channels
        self._coef = [tuple(float(c) for c in row) for row in self.sos]  # (b0, b1, b2, a0, a1, a2)
        # per section, per channel: [z0, z1] (transposed direct form II state)
        self._z = [[[0.0, 0.0] for _ in range(channels)] for _ in self._coef]

    @property
    def zi(self) -> np.ndarray:
        """The state as scipy lays it out per channel: (sections, 2, channels)."""
        return np.array([[[z[c][k] for c in range(self.channels)] for k in (0, 1)] for z in self._z])

    def reset(self, mask: np.ndarray | Sequence[bool] | None = None) -> None:
        """Zero the state (of the channels where `mask` is True)."""
        for zs in self._z:
            for c, z in enumerate(zs):
                if mask is None or mask[c]:
                    z[0] = z[1] = 0.0

    def reset_channel(self, c: int) -> None:
        for zs in self._z:
            z = zs[c]
            z[0] = z[1] = 0.0

    def step_channel(self, c: int, x: float) -> float:
        """One sample of channel c (a Python float in, a float out)."""
        y = x
        for (b0, b1, b2, _a0, a1, a2), zs in zip(self._coef, self._z):
            z = zs[c]
            out = b0 * y + z[0]
            z[0] = b1 * y - a1 * out + z[1]
            z[1] = b2 * y - a2 * out
            y = out
        return y

    def step(self, x: np.ndarray) -> np.ndarray:
        return np.array([self.step_channel(c, float(v)) for c, v in enumerate(np.asarray(x, dtype=np.float64))])


def _alpha(cutoff: float, dt: float) -> float:
    tau = 1.0 / (_TWO_PI * cutoff)
    return 1.0 / (1.0 + tau / dt)


class OneEuroFilter:
    """One Euro filter over a vector of channels; `dt` from sample timestamps (first sample passes)."""

    def __init__(self, channels: int, mincutoff: float = 1.0, beta: float = 0.0, dcutoff: float = 1.0):
        if mincutoff <= 0 or dcutoff <= 0 or beta < 0:
            raise ValueError(
                f"One Euro params need mincutoff > 0, dcutoff > 0, beta >= 0; got {mincutoff}, {dcutoff}, {beta}"
            )
        self.mincutoff, self.beta, self.dcutoff = float(mincutoff), float(beta), float(dcutoff)
        self.channels = channels
        self._x = [0.0] * channels  # x_hat of the previous sample
        self._dx = [0.0] * channels  # dx_hat of the previous sample
        self.t_prev: float | None = None

    @property
    def x_prev(self) -> np.ndarray:
        return np.array(self._x)

    @property
    def dx_prev(self) -> np.ndarray:
        return np.array(self._dx)

    def reset(self) -> None:
        self.t_prev = None

    def filter_floats(self, x: Sequence[float], t: float) -> list[float]:
        """Filter one sample of every channel (Python floats); returns a new list."""
        if self.t_prev is None:
            self._x = [float(v) for v in x]
            self._dx = [0.0] * len(self._x)
            self.t_prev = t
            return list(self._x)
        dt = t - self.t_prev
        if dt <= 0:  # a repeated sample: nothing new to filter
            return list(self._x)
        a_d = _alpha(self.dcutoff, dt)
        xs, dxs = self._x, self._dx
        for c in range(len(xs)):
            xc = float(x[c])
            dx_hat = a_d * ((xc - xs[c]) / dt) + (1.0 - a_d) * dxs[c]
            a = _alpha(self.mincutoff + self.beta * abs(dx_hat), dt)
            xs[c] = a * xc + (1.0 - a) * xs[c]
            dxs[c] = dx_hat
        self.t_prev = t
        return list(xs)

    def __call__(self, x: np.ndarray, t: float) -> np.ndarray:
        return np.array(self.filter_floats(np.asarray(x, dtype=np.float64).tolist(), t))
