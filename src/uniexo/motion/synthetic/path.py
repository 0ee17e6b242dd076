"""Ground-plane paths parameterised by arc length: straight (with slight drift) or with one turn."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Path2D:
    """A planar curve sampled on a fine arc-length grid; heading `psi` is unwrapped (rad)."""

    s: np.ndarray
    xy: np.ndarray
    psi: np.ndarray
    kappa: np.ndarray

    @staticmethod
    def from_curvature(
        start_xy: np.ndarray, start_psi: float, s_lo: float, s_hi: float, kappa_fn, ds: float = 0.005
    ) -> "Path2D":
        """Integrate heading and position from a curvature function kappa(s), with s = 0 at `start_xy`."""
        s = np.arange(s_lo, s_hi + ds, ds)
        kappa = kappa_fn(s)
        psi = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s))])
        i0 = int(np.argmin(np.abs(s)))
        psi = psi - psi[i0] + start_psi
        d = np.stack([np.cos(psi), np.sin(psi)], -1)
        xy = np.concatenate([[[0.0, 0.0]], np.cumsum(0.5 * (d[1:] + d[:-1]) * np.diff(s)[:, None], axis=0)])
        xy = xy - xy[i0] + start_xy
        return Path2D(s, xy, psi, kappa)

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(xy, heading, curvature) at arc lengths `s` (clamped to the sampled range)."""
        x = np.interp(s, self.s, self.xy[:, 0])
        y = np.interp(s, self.s, self.xy[:, 1])
        return np.stack([x, y], -1), np.interp(s, self.s, self.psi), np.interp(s, self.s, self.kappa)


def straight_path(start_xy: np.ndarray, start_psi: float, length: float, drift: float, margin: float) -> Path2D:
    """A path of constant small curvature `drift` (rad/m), extended by `margin` metres at both ends."""
    return Path2D.from_curvature(start_xy, start_psi, -margin, length + margin, lambda s: np.full_like(s, drift))


def turn_path(
    start_xy: np.ndarray, start_psi: float, lead_in: float, radius: float, angle: float, length: float, margin: float
) -> Path2D:
    """Straight for `lead_in` m, then an arc of `radius` turning by signed `angle` (rad, + left), then straight.

    The curvature ramps in and out over 0.3 m (a clothoid-like entry) so the heading rate is continuous.
    """
    arc = radius * abs(angle)
    k = np.sign(angle) / radius
    ramp = min(0.3, 0.25 * arc)

    def kappa(s: np.ndarray) -> np.ndarray:
        x = s - lead_in
        up = np.clip(x / ramp, 0.0, 1.0)
        down = np.clip((arc - x) / ramp, 0.0, 1.0)
        shape = np.minimum(up, down)
        shape = shape * shape * (3 - 2 * shape)
        return k * shape * (abs(angle) * radius / _shape_area(arc, ramp))

    return Path2D.from_curvature(start_xy, start_psi, -margin, length + margin, kappa)


def _shape_area(arc: float, ramp: float) -> float:
    """Integral over s of the smoothstep-ramped unit curvature profile (so the net turn is exact)."""
    return arc - ramp  # each smoothstep ramp of length `ramp` integrates to ramp / 2
