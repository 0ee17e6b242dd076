"""Normative gait kinematics the synthetic generator is built on.

Sagittal joint-angle curves over the gait cycle (0 = initial contact of the same leg), speed
laws for cadence, and the timing of foot roll-over. Angles in degrees in the tables, radians out.

Sources
- Walking: D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley 2009,
  normative sagittal hip/knee/ankle angles at natural cadence (Ch. 4 and Appendix A), with the
  event timing of J. Perry and J. M. Burnfield, *Gait Analysis*, 2nd ed. 2010 (foot flat ~8 %,
  heel rise ~31 %, toe-off ~62 % of the cycle).
- Running: T. F. Novacheck, "The biomechanics of running", Gait & Posture 7:77-95, 1998
  (3.2 m/s; toe-off at 39 % of the cycle, stance knee peak ~45 deg, swing knee peak ~90 deg).
- Cadence: walk ratio (step length / cadence) nearly constant over speeds and proportional to
  height: A. Sekiya and H. Nagasaki, Gait & Posture 7:178-186, 1998 (~0.0064 m/(steps/min) for
  adults); equivalently the square-root speed law of Grieve & Gear, Ergonomics 9:379, 1966.
  Backward walking: shorter steps at a given speed (Laufer, Gait & Posture 21:3, 2005), and its
  kinematics are close to forward walking reversed in time (Thorstensson, J. Biomech. 19:469, 1986;
  Grasso et al., J. Neurophysiol. 80:1868, 1998). Running: step frequency rises only slowly with
  speed (Cavanagh & Kram, Med. Sci. Sports Exerc. 21:467, 1989).
- Stance fraction (duty factor, `config.NORMATIVE_DUTY_FACTOR`): walking 60-62 % of the cycle at
  free speed (Perry & Burnfield 2010, toe-off at 62 %; ~1.37 m/s); backward walking 60-65 %, a
  longer stance than forward at the same speed (D. A. Winter, N. Pluck and J. F. Yang, "Backward
  walking: a simple reversal of forward walking?", J. Motor Behav. 21:291-305, 1989; Grasso et
  al. 1998); running at 2.2-3.5 m/s ~0.35-0.40 (Novacheck 1998: toe-off at 39 % at 3.2 m/s,
  falling with speed). The paper's own stance fractions (53 / 45 / 51 %) are results of the
  policy it trains and serve only as evaluation references, never as generator inputs.

The key values below were read off the published mean curves by hand (a few degrees of reading
error); a periodic 6-harmonic Fourier series through them gives smooth, periodic curves. They
shape the swing foot path and the stance knee; the final joint angles come from the leg chain
solved on the planted feet, so small differences in these tables do not break contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

N_HARMONICS = 6

# (percent of gait cycle, degrees). Hip: thigh flexion relative to the pelvis; knee: flexion;
# ankle: dorsiflexion positive.
_WALK_HIP = (
    (0, 30),
    (10, 27),
    (20, 18),
    (30, 8),
    (40, 0),
    (50, -8),
    (55, -10),
    (62, -3),
    (70, 12),
    (80, 25),
    (87, 31),
    (93, 31),
)
_WALK_KNEE = (
    (0, 4),
    (6, 12),
    (14, 18),
    (25, 12),
    (38, 5),
    (45, 6),
    (52, 15),
    (62, 38),
    (68, 55),
    (73, 62),
    (80, 54),
    (88, 30),
    (95, 8),
)
_WALK_ANKLE = (
    (0, 0),
    (5, -5),
    (12, 0),
    (25, 6),
    (40, 10),
    (48, 10),
    (55, 0),
    (62, -17),
    (67, -14),
    (75, -4),
    (85, 0),
    (93, 0),
)
_RUN_HIP = (
    (0, 38),
    (10, 32),
    (20, 20),
    (30, 8),
    (39, -2),
    (45, -5),
    (52, 2),
    (60, 15),
    (70, 30),
    (80, 42),
    (87, 46),
    (94, 42),
)
_RUN_KNEE = (
    (0, 20),
    (8, 35),
    (16, 42),
    (25, 35),
    (33, 24),
    (39, 20),
    (45, 30),
    (55, 60),
    (65, 85),
    (71, 90),
    (78, 80),
    (87, 50),
    (95, 25),
)
_RUN_ANKLE = ((0, 5), (8, 15), (16, 20), (25, 12), (33, -5), (39, -18), (45, -20), (55, -10), (65, 2), (78, 8), (90, 6))


def fourier_fit(points: tuple[tuple[float, float], ...], n_harmonics: int = N_HARMONICS) -> np.ndarray:
    """Coefficients [a0, a1, b1, a2, b2, ...] of a periodic series through (percent, degrees) points."""
    pct = np.array([p for p, _ in points] + [100.0])
    val = np.array([v for _, v in points] + [points[0][1]])
    spline = CubicSpline(pct / 100.0, val, bc_type="periodic")
    x = np.linspace(0.0, 1.0, 400, endpoint=False)
    y = spline(x)
    coef = [y.mean()]
    for k in range(1, n_harmonics + 1):
        coef += [2 * np.mean(y * np.cos(2 * np.pi * k * x)), 2 * np.mean(y * np.sin(2 * np.pi * k * x))]
    return np.deg2rad(np.array(coef))


def fourier_eval(coef: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Evaluate a series from `fourier_fit` at phases in cycles (any real, periodic in 1)."""
    phase = np.asarray(phase, dtype=float)
    z1 = np.exp(2j * np.pi * phase)
    zk = z1.copy()
    out = np.full(phase.shape, coef[0])
    for k in range(1, (len(coef) - 1) // 2 + 1):  # z^k by recurrence: cos/sin of one angle only
        if k > 1:
            zk *= z1
        out += coef[2 * k - 1] * zk.real + coef[2 * k] * zk.imag
    return out


@dataclass(frozen=True)
class GaitPattern:
    """The normative pattern of one gait (walk or run) at its reference speed."""

    hip: np.ndarray  # Fourier coefficients, radians
    knee: np.ndarray
    ankle: np.ndarray
    toe_off: float  # fraction of the cycle at which the tabulated curves leave the ground
    v_ref: float  # m/s at which the tables were measured
    pelvis_tilt: float  # anterior pelvic tilt (rad) used to turn hip angles into thigh-to-vertical angles
    foot_flat: float  # end of the heel rocker, fraction of stance
    heel_off: float  # start of the forefoot rocker, fraction of stance
    hip_gain_exp: float  # hip excursion scales with (v / v_ref) ** hip_gain_exp
    knee_gain_exp: float
    min_toe_clearance: float  # m, minimum clearance of the ball/heel in swing (Winter 2009: shoe tip ~1.3 cm walking)
    speed_fluctuation: float  # fractional amplitude of the within-step pelvis speed change
    pelvis_sway: float  # m, lateral pelvis excursion towards the stance foot (amplitude)
    pelvis_rotation: float  # rad, transverse pelvis rotation amplitude
    pelvis_obliquity: float  # rad, frontal pelvis drop amplitude
    impact_speed: float  # m/s, downward ankle speed lost at touchdown beyond the rocker's own

    def phase_to_table(self, phase: np.ndarray, duty: float) -> np.ndarray:
        """Warp a gait phase with stance fraction `duty` onto the table's phase (its own toe-off)."""
        p = np.mod(phase, 1.0)
        return np.where(p < duty, p * self.toe_off / duty, self.toe_off + (p - duty) * (1 - self.toe_off) / (1 - duty))

    def angles(self, phase: np.ndarray, duty: float, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(thigh-to-vertical, knee flexion, ankle dorsiflexion) in radians at `phase`, scaled to `speed`."""
        q = self.phase_to_table(phase, duty)
        hip_gain = np.clip((speed / self.v_ref) ** self.hip_gain_exp, 0.7, 1.35)
        knee_gain = np.clip((speed / self.v_ref) ** self.knee_gain_exp, 0.8, 1.2)
        hip = self.hip[0] + hip_gain * (_lookup(self.hip, q) - self.hip[0]) - self.pelvis_tilt
        knee = np.maximum(knee_gain * _lookup(self.knee, q), np.deg2rad(1.0))
        ankle = _lookup(self.ankle, q)
        return hip, knee, ankle


_TABLE_N = 2048
_TABLE_X = np.arange(_TABLE_N + 1) / _TABLE_N
_TABLES: dict[bytes, np.ndarray] = {}


def _lookup(coef: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The series sampled on a fine grid and interpolated (same values within 1e-5 rad, 10x faster)."""
    key = coef.tobytes()
    if key not in _TABLES:
        _TABLES[key] = fourier_eval(coef, _TABLE_X)
    return np.interp(q, _TABLE_X, _TABLES[key])


WALK = GaitPattern(
    hip=fourier_fit(_WALK_HIP),
    knee=fourier_fit(_WALK_KNEE),
    ankle=fourier_fit(_WALK_ANKLE),
    toe_off=0.62,
    v_ref=1.3,
    pelvis_tilt=np.deg2rad(8.0),
    foot_flat=0.13,  # 8 % of the cycle over 62 % stance (Perry)
    heel_off=0.50,  # 31 % of the cycle
    hip_gain_exp=0.5,
    knee_gain_exp=0.2,
    min_toe_clearance=0.02,
    speed_fluctuation=0.06,
    pelvis_sway=0.022,
    pelvis_rotation=np.deg2rad(4.0),
    pelvis_obliquity=np.deg2rad(4.0),
    impact_speed=0.15,
)

RUN = GaitPattern(
    hip=fourier_fit(_RUN_HIP),
    knee=fourier_fit(_RUN_KNEE),
    ankle=fourier_fit(_RUN_ANKLE),
    toe_off=0.39,
    v_ref=3.2,
    pelvis_tilt=np.deg2rad(12.0),
    foot_flat=0.15,
    heel_off=0.45,
    hip_gain_exp=0.5,
    knee_gain_exp=0.3,
    min_toe_clearance=0.04,
    speed_fluctuation=0.05,
    pelvis_sway=0.012,
    pelvis_rotation=np.deg2rad(5.0),
    pelvis_obliquity=np.deg2rad(5.0),
    impact_speed=0.6,
)

# Walk ratio per metre of body height, m per (steps/min) per m (Sekiya & Nagasaki 1998: ~0.0064 at ~1.7 m).
WALK_RATIO_PER_HEIGHT = 0.0037
# Backward walking takes shorter steps at a given speed (Laufer 2005: ~0.43 m at ~0.75 m/s).
BACKWARD_WALK_RATIO_FACTOR = 0.62


def walk_step_frequency(speed: float, height: float, backward: bool = False) -> float:
    """Steps per second from the walk-ratio law: v = WR * c^2 / 60 with c in steps/min."""
    ratio = WALK_RATIO_PER_HEIGHT * height * (BACKWARD_WALK_RATIO_FACTOR if backward else 1.0)
    return float(np.sqrt(60.0 * speed / ratio) / 60.0)


def run_step_frequency(speed: float, leg_length: float) -> float:
    """Steps per second for running: ~2.7 Hz at 2.2 m/s to ~2.85 Hz at 3.5 m/s (Cavanagh & Kram 1989),
    scaled by sqrt(g / leg length) about a 0.90 m leg (dynamic similarity)."""
    return float((2.5 + 0.1 * speed) * np.sqrt(0.90 / leg_length))
