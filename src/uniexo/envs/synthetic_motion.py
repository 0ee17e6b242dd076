"""A kinematically consistent, gait-like reference clip built from MyoLeg itself.

For smoke tests and throughput benchmarks, which must run before (or without) the retarget
stage's output: sinusoidal hip/knee/ankle angles, coupled knee coordinates from the model's own
polynomials, a root moving forward at `speed`, and tracked-body positions and velocities by forward
kinematics and finite differences, exactly as the retarget schema defines them.
"""

from __future__ import annotations

import numpy as np

from uniexo.model.myoleg import (
    FORWARD_IN_ROOT, JOINT_NAMES, TRACKED_BODIES, body_indices, coupled_knee_values, joint_qpos_indices,
    knee_coupling_polynomials, myoleg_model,
)
from uniexo.motion.schema import FPS, MotionClip


def synthetic_clip(clip_id: str = "synthetic_walk", seconds: float = 4.0, speed: float = 1.0, cadence_hz: float = 0.9,
                   skill: str = "walk") -> MotionClip:
    import mujoco

    model = myoleg_model()
    data = mujoco.MjData(model)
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
    qadr = joint_qpos_indices(model)
    bids = body_indices(model)
    forward = np.asarray(FORWARD_IN_ROOT, dtype=float)
    root_pos = np.zeros((T, 3))
    root_pos[:, 0:2] = (speed * t)[:, None] * forward[None, 0:2]
    body_pos = np.zeros((T, len(TRACKED_BODIES), 3))
    foot = [model.body(n).id for n in ("calcn_r", "calcn_l", "toes_r", "toes_l")]
    clearance = np.zeros(T)
    for i in range(T):
        data.qpos[:] = model.qpos0
        data.qpos[0:3] = root_pos[i] + [0, 0, 1.0]
        data.qpos[qadr] = q[i]
        mujoco.mj_kinematics(model, data)
        clearance[i] = min(data.xpos[b, 2] for b in foot)
    root_pos[:, 2] = 1.0 - (clearance.min() - 0.04)  # lowest foot-body origin 4 cm above the floor
    for i in range(T):
        data.qpos[0:3] = root_pos[i]
        data.qpos[3:7] = [1, 0, 0, 0]
        data.qpos[qadr] = q[i]
        mujoco.mj_kinematics(model, data)
        body_pos[i] = data.xpos[bids]
    grad = lambda x: np.gradient(x, 1.0 / FPS, axis=0)  # noqa: E731
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (T, 1))
    return MotionClip(
        clip_id=clip_id, skill=np.full(T, skill, dtype=object), time=t, root_pos=root_pos, root_quat=quat,
        root_linvel=grad(root_pos), root_angvel=np.zeros((T, 3)), q=q, qd=grad(q),
        body_pos=body_pos, body_vel=grad(body_pos),
    ).check("synthetic clip")
