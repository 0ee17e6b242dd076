"""Quiet standing: both feet planted, slow postural sway of the pelvis and trunk.

Quiet-stance sway is small and slow: centre-of-pressure excursions of a few millimetres, mostly
below 0.5 Hz, larger antero-posterior than medio-lateral (Prieto et al., IEEE TBME 43:956, 1996).
Here the pelvis follows low-pass filtered noise with those properties; the knees stay slightly
bent and the legs are solved on the planted feet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from uniexo.motion.synthetic.body import Body, UpperBodyMotion, assemble, leg_length_for_knee, rotation, solve_knee


@dataclass(frozen=True)
class StandSpec:
    body: Body
    start_xy: np.ndarray
    heading: float
    duration: float
    fps: float
    stance_width: float  # between the ankle joints, m
    toe_out: float
    sway: float  # rms antero-posterior pelvis sway, m (medio-lateral is half of it)
    knee: float  # mean knee flexion, rad


def _slow_noise(rng: np.random.Generator, n: int, fps: float, rms: float, cutoff: float = 0.4) -> np.ndarray:
    pad = int(4 * fps)
    x = rng.standard_normal(n + 2 * pad)
    sos = butter(2, cutoff, fs=fps, output="sos")
    y = sosfiltfilt(sos, x)[pad : pad + n]
    return y * (rms / max(float(np.std(y)), 1e-12))


def generate_stand(spec: StandSpec, rng: np.random.Generator) -> np.ndarray:
    """(T, 24, 3) SMPL joint positions of a quiet-standing clip."""
    body = spec.body
    n = int(round(spec.duration * spec.fps)) + 1
    c, s = np.cos(spec.heading), np.sin(spec.heading)
    fwd2, left2 = np.array([c, s]), np.array([-s, c])
    ap = _slow_noise(rng, n, spec.fps, spec.sway)
    ml = _slow_noise(rng, n, spec.fps, 0.5 * spec.sway)
    pel_xy = spec.start_xy + ap[:, None] * fwd2 + ml[:, None] * left2
    yaw = spec.heading + _slow_noise(rng, n, spec.fps, np.deg2rad(1.0))
    roll = -ml / 0.9 * 0.5  # the pelvis tilts slightly with the medio-lateral shift
    pel_rot = rotation(yaw, np.full(n, np.deg2rad(2.0)), roll)
    knee = spec.knee + _slow_noise(rng, n, spec.fps, np.deg2rad(1.0))
    legs, z_req = {}, []
    for side in (1, -1):
        ankle = np.zeros((n, 3))
        ankle[:, :2] = spec.start_xy + left2 * side * spec.stance_width / 2
        ankle[:, 2] = body.ankle_height
        hip_off = np.einsum("nij,j->ni", pel_rot, body.hip_offset(side))
        h = np.linalg.norm(pel_xy + hip_off[:, :2] - ankle[:, :2], axis=-1)
        d = leg_length_for_knee(knee, body.thigh, body.shank)
        z_req.append(ankle[:, 2] + np.sqrt(np.maximum(d**2 - h**2, 0.0)) - hip_off[:, 2])
        legs[side] = {"ankle": ankle, "hip_off": hip_off, "yaw": np.full(n, spec.heading + side * spec.toe_out)}
    z = np.minimum(z_req[0], z_req[1])
    pelvis = np.concatenate([pel_xy, z[:, None]], -1)
    for side, leg in legs.items():
        hip = pelvis + leg["hip_off"]
        fwd = np.stack([np.cos(leg["yaw"]), np.sin(leg["yaw"]), np.zeros(n)], -1)
        knee_pos, ankle = solve_knee(hip, leg["ankle"], fwd, body.thigh, body.shank)
        toe = body.foot_points(ankle, leg["yaw"], np.zeros(n))["toe"]
        leg.update(hip=hip, knee=knee_pos, ankle=ankle, toe=toe)
    arm = _slow_noise(rng, n, spec.fps, np.deg2rad(1.5))
    upper = UpperBodyMotion(
        yaw=yaw + _slow_noise(rng, n, spec.fps, np.deg2rad(1.0)),
        lean=np.deg2rad(2.0) + ap / 0.9,
        roll=_slow_noise(rng, n, spec.fps, np.deg2rad(0.7)),
        shoulder_flex=(np.deg2rad(2.0) + arm, np.deg2rad(2.0) - arm),
        elbow_flex=(np.full(n, np.deg2rad(12.0)), np.full(n, np.deg2rad(12.0))),
        arm_abduction=np.deg2rad(7.0),
    )
    return assemble(body, pelvis, pel_rot, legs, upper)
