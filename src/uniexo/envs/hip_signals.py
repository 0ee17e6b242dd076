"""Hip signals of the exoskeleton controller, read from simulation data batched over envs (paper Sec. II-E).

What the Stage-1 predictor learns from and what co-adaptation (Eq. 9's tau_net) needs, per env and
leg, legs in `LEGS` order ("l", "r", as `policies.exo_controller`): the hip flexion angle and angular
velocity, the sagittal hip net moment, foot contact, and (offline, along time) the gait phase.
Every function takes plain tensors shaped (..., nq / nv / nsensor) -- mjlab's `env.sim.data` fields
(MuJoCo-Warp arrays seen as torch, shape (num_envs, ...)) or `torch.from_numpy` of a `mujoco.MjData`
field alike -- so the recorder, the co-adaptation rewards and the tests share one definition.
`read_hip_signals(env)` is the one entry point that touches an mjlab env.

The net moment. The paper does not say how its "sagittal hip moment" is computed. Here it is the
generalized force the muscles and passive structures apply at each `hip_flexion_*` dof:
    tau_net = qfrc_actuator[dof] + qfrc_passive[dof]
qfrc_actuator at that dof is the sum over muscles of moment arm x tendon force (MuJoCo's muscle force
includes the passive fibre force); qfrc_passive is the joint's damping (0.5 N*m*s/rad in MyoLeg, no
joint spring, no tendon springs). Joint-limit forces (constraints, |q| beyond MyoLeg's
[-30, 120] deg hip range) are left out: they are the solver's, not a modelled tissue. With the
exoskeleton on (issue 14) the motor acts on the exo's own joints and reaches the hip through the
cuff constraint, so this stays the human's own share ("tau_muscle" of Eq. 9): tau_net of Eq. 9 is
this plus tau_exo. Sign: positive flexes the hip (MyoLeg's hip_flexion axis), N*m.

Inverse dynamics. `mj_inverse` with the simulator's own accelerations returns qfrc_inverse =
qfrc_actuator exactly (MuJoCo's inverse is the exact inverse of its forward dynamics with soft
constraints), so `inverse_dynamics_hip_moment` (qfrc_inverse + qfrc_passive) equals tau_net to
round-off where the accelerations are known: the forward pass's qacc, or the Euler step's own
(v_{k+1} - v_k) / h at the 300 Hz physics rate with `discrete=True` (mjENBL_INVDISCRETE: the Euler step
treats joint damping implicitly). tests/envs/test_hip_signals.py checks both (1e-6; 1e-3 of the peak
where the forward constraint solver stops at its iteration limit). On states recorded
at 100 Hz, accelerations must be differenced over three physics steps, and mj_inverse turns their error
into contact forces through the soft (stiff) contact model, which reach the hip through the leg's
Jacobian: on 0.6 s of MyoLeg started on a walking clip under random excitations (plain MuJoCo), central
differences at 100 Hz left an RMS difference of 215 N*m against an RMS moment of 22 N*m (median 11 N*m;
the RMS is carried by contact events), 138 N*m at 300 Hz. `record_rollouts` reports the same comparison
on its rollouts (`inverse_dynamics/*` in reports/record_rollouts.json, raw and both low-passed at 6 Hz).
That is why the recorder reads the forward simulation's forces rather than differentiating its states.

Freshness. After `env.step` the task's post-step refresh (`envs/physics.py`) recomputes actuator
forces (qfrc_actuator) at the new state but not the passive forces, so `read_hip_signals` runs
MuJoCo-Warp's `passive` first (its output is recomputed by the next physics step anyway).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import mujoco_warp as mjwarp
import numpy as np
import torch
import warp as wp

from uniexo.envs.layout import FOOT_SENSORS
from uniexo.envs.physics import ensure_fresh
from uniexo.model.myoleg import HIP_FLEXION_JOINTS

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

LEGS = ("l", "r")
assert HIP_FLEXION_JOINTS == tuple(f"hip_flexion_{leg}" for leg in LEGS)
TOUCH_THRESHOLD_N = 1.0  # as the proprioceptive foot-contact observation (observations.py)


@dataclass(frozen=True)
class HipIndex:
    """Where the hip signals live in a compiled model's arrays (leg order `LEGS`)."""

    qpos_adr: torch.Tensor  # (2,) qpos address of hip_flexion_l, hip_flexion_r
    dof_adr: torch.Tensor  # (2,) their dof addresses
    touch_adr: torch.Tensor  # (2, 2) sensordata address of each leg's (foot, toes) touch sensor

    @staticmethod
    def from_model(model: "mujoco.MjModel", prefix: str = "", device: str | torch.device = "cpu") -> "HipIndex":
        """`prefix` is the entity's name prefix in an mjlab scene ("robot/"), "" for a bare MyoLeg."""
        joints = [model.joint(prefix + name) for name in HIP_FLEXION_JOINTS]
        for j in joints:
            if model.jnt_type[j.id] != mujoco.mjtJoint.mjJNT_HINGE:
                raise ValueError(f"{j.name} is not a hinge joint")
        dofs = [int(model.jnt_dofadr[j.id]) for j in joints]
        for i in range(model.nu):  # only muscles may act on the hip flexion dofs (the exo acts on its own joints)
            if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT:
                if int(model.jnt_dofadr[model.actuator_trnid[i, 0]]) in dofs:
                    raise ValueError(f"actuator {model.actuator(i).name} drives a hip flexion dof directly")
        touch = []
        for leg in LEGS:
            names = [s for s in FOOT_SENSORS if s.startswith(f"{leg}_")]  # (foot, toes)
            touch.append([int(model.sensor_adr[model.sensor(prefix + s).id]) for s in names])
        as_t = lambda x: torch.tensor(x, dtype=torch.long, device=device)  # noqa: E731
        return HipIndex(as_t([int(model.jnt_qposadr[j.id]) for j in joints]), as_t(dofs), as_t(touch))


def hip_angle(qpos: torch.Tensor, index: HipIndex) -> torch.Tensor:
    """(..., nq) -> (..., 2) hip flexion angle (rad, flexion positive)."""
    return qpos[..., index.qpos_adr]


def hip_velocity(qvel: torch.Tensor, index: HipIndex) -> torch.Tensor:
    """(..., nv) -> (..., 2) hip flexion angular velocity (rad/s)."""
    return qvel[..., index.dof_adr]


def hip_net_moment(qfrc_actuator: torch.Tensor, qfrc_passive: torch.Tensor, index: HipIndex) -> torch.Tensor:
    """(..., nv) generalized forces -> (..., 2) sagittal hip net moment (N*m): muscles + passive (module docstring)."""
    return qfrc_actuator[..., index.dof_adr] + qfrc_passive[..., index.dof_adr]


def foot_contact(sensordata: torch.Tensor, index: HipIndex, threshold_n: float = TOUCH_THRESHOLD_N) -> torch.Tensor:
    """(..., nsensordata) -> (..., 2) bool: the leg's foot or toes touch sensor reads more than `threshold_n`."""
    return (sensordata[..., index.touch_adr] > threshold_n).any(-1)


@dataclass
class HipSignals:
    angle: torch.Tensor  # (N, 2) rad
    velocity: torch.Tensor  # (N, 2) rad/s
    moment: torch.Tensor  # (N, 2) N*m
    contact: torch.Tensor  # (N, 2) bool


def refresh_passive(sim) -> None:
    """Recompute qfrc_passive at the current state of an mjlab `Simulation` (see the module docstring)."""
    ensure_fresh(sim)
    with wp.ScopedDevice(sim.wp_device):
        mjwarp.passive(sim.wp_model, sim.wp_data)


def read_hip_signals(env: "ManagerBasedRlEnv", index: HipIndex | None = None, entity: str = "robot") -> HipSignals:
    """The hip signals of every env at its current state (after `env.step` or a reset)."""
    if index is None:
        index = getattr(env, "_hip_index", None)
        if index is None:
            index = HipIndex.from_model(env.sim.mj_model, prefix=f"{entity}/", device=env.device)
            env._hip_index = index
    refresh_passive(env.sim)
    d = env.sim.data
    return HipSignals(
        angle=hip_angle(d.qpos, index),
        velocity=hip_velocity(d.qvel, index),
        moment=hip_net_moment(d.qfrc_actuator, d.qfrc_passive, index),
        contact=foot_contact(d.sensordata, index),
    )


# -- gait events along time (dim 0), any trailing batch dims ----------------------------------


def touchdowns(contact: torch.Tensor, min_swing_steps: int = 1) -> torch.Tensor:
    """(T, ...) bool -> (T, ...) bool: a foot comes down at t after at least `min_swing_steps` steps off the
    ground (so contact chatter within a stance is not a new stride). None in the first `min_swing_steps`."""
    if min_swing_steps < 1:
        raise ValueError(f"min_swing_steps must be >= 1, got {min_swing_steps}")
    c, k = contact.bool(), min_swing_steps
    off = torch.cat([torch.zeros_like(c[:1], dtype=torch.long), (~c).long().cumsum(0)])  # off[i]: off steps before i
    out = torch.zeros_like(c)
    if len(c) > k:
        out[k:] = c[k:] & (off[k:-1] - off[: -k - 1] == k)
    return out


def gait_phase(contact: torch.Tensor, min_swing_steps: int = 1) -> torch.Tensor:
    """(T, ...) bool contact -> (T, ...) float64 phase in [0, 1): time since the leg's last touchdown over that
    stride's duration (touchdown to next touchdown); NaN outside complete strides (before the first and from
    the last touchdown of the record on). It needs the future: it labels recorded data, it does not run online."""
    td = touchdowns(contact, min_swing_steps)
    big = len(td)
    t = torch.arange(big, device=td.device).reshape(-1, *([1] * (td.ndim - 1))).expand_as(td)
    last = torch.where(td, t, torch.full_like(t, -1)).cummax(0).values  # latest touchdown <= t
    at_or_after = torch.where(td, t, torch.full_like(t, big)).flip(0).cummin(0).values.flip(0)
    nxt = torch.cat([at_or_after[1:], torch.full_like(at_or_after[:1], big)])  # earliest touchdown > t
    phase = (t - last).double() / (nxt - last).clamp(min=1).double()
    return torch.where((last >= 0) & (nxt < big), phase, torch.full_like(phase, float("nan")))


# -- inverse dynamics on recorded states (plain MuJoCo, CPU) -----------------------------------


def central_difference(x: np.ndarray, dt: float) -> np.ndarray:
    """d/dt along axis 0: central differences inside, one-sided at the ends (T >= 2)."""
    return np.gradient(np.asarray(x, dtype=np.float64), dt, axis=0)


def inverse_dynamics_hip_moment(
    model: "mujoco.MjModel",
    qpos: np.ndarray,
    qvel: np.ndarray,
    qacc: np.ndarray,
    index: HipIndex,
    discrete: bool = False,
) -> np.ndarray:
    """(T, nq), (T, nv), (T, nv) -> (T, 2): qfrc_inverse + qfrc_passive at the hip flexion dofs, i.e. what the
    muscles and passive structures must produce for these accelerations given MuJoCo's (soft) contacts.
    `discrete`: `qacc` are one integrator step's (v_next - v) / timestep (mjENBL_INVDISCRETE)."""

    if discrete:
        model = copy.copy(model)
        model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_INVDISCRETE
    data = mujoco.MjData(model)
    dof = index.dof_adr.cpu().numpy()
    out = np.empty((len(qpos), 2))
    for t in range(len(qpos)):
        data.qpos[:] = qpos[t]
        data.qvel[:] = qvel[t]
        data.qacc[:] = qacc[t]
        mujoco.mj_inverse(model, data)
        out[t] = data.qfrc_inverse[dof] + data.qfrc_passive[dof]
    return out
