"""A MyoLeg-space reference clip straight from joint-angle curves: no source skeleton, no IK.

For env smoke tests and throughput benchmarks, which must run before (or without) the retarget
stage's output. Sinusoidal hip/knee/ankle angles, coupled knee coordinates from the model's own
polynomials, a root moving forward at `speed` with the lowest foot body 4 cm above the floor; FK
positions and orientations and finite-difference velocities come from `complete_motion`, exactly
as the retarget stage makes them. The embedded motion *set* (SMPL-layout source clips on
normative gait) is `generate_clips`; this clip only has to be kinematically consistent.
"""

from __future__ import annotations

import numpy as np

from uniexo.model.myoleg import (
    FORWARD_IN_ROOT,
    JOINT_NAMES,
    coupled_knee_values,
    knee_coupling_polynomials,
    myoleg_model,
)
from uniexo.motion.kinematics import complete_motion, fk_trajectory, myoleg_qpos
from uniexo.motion.schema import FPS, MotionClip

FOOT_CLEARANCE_M = 0.04  # lowest foot-body origin above the floor


def synthetic_clip(
    clip_id: str = "synthetic_walk",
    seconds: float = 4.0,
    speed: float = 1.0,
    cadence_hz: float = 0.9,
    skill: str = "walk",
) -> MotionClip:
    """A gait-like MotionClip of `seconds` at 100 Hz with the given forward speed and cadence."""
    model = myoleg_model()
    T = int(round(seconds * FPS))
    t = np.arange(T) / FPS
    ph = 2 * np.pi * cadence_hz * t
    q = np.zeros((T, len(JOINT_NAMES)))
    col = {n: i for i, n in enumerate(JOINT_NAMES)}
    for side, sign in (("r", 1.0), ("l", -1.0)):
        q[:, col[f"hip_flexion_{side}"]] = 0.35 * np.sin(ph * sign) + 0.1
        knee_lo, knee_hi = model.jnt_range[model.joint(f"knee_angle_{side}").id]
        knee = 0.5 * (1 - np.cos(ph * sign + 0.6))  # 0..1
        q[:, col[f"knee_angle_{side}"]] = np.clip(-0.9 * knee if knee_lo < 0 else 0.9 * knee, knee_lo, knee_hi)
        q[:, col[f"ankle_angle_{side}"]] = 0.15 * np.sin(ph * sign - 0.8)
    for name, (driver, coeffs) in knee_coupling_polynomials(model).items():
        if name in col:
            q[:, col[name]] = coupled_knee_values(q[:, col[driver]], coeffs)
    forward = np.asarray(FORWARD_IN_ROOT, dtype=float)
    root_pos = np.zeros((T, 3))
    root_pos[:, 0:2] = (speed * t)[:, None] * forward[None, 0:2]
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    feet = [model.body(n).id for n in ("calcn_r", "calcn_l", "toes_r", "toes_l")]
    lifted, _ = fk_trajectory(model, myoleg_qpos(root_pos + [0.0, 0.0, 1.0], quat, q, model), feet)
    root_pos[:, 2] = 1.0 - (lifted[..., 2].min() - FOOT_CLEARANCE_M)
    return complete_motion(clip_id, np.full(T, skill, dtype=object), root_pos, quat, q, fps=FPS).check("synthetic clip")
