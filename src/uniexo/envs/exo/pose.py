"""The exo's passive joints solved at every reset, batched, so the cuffs start unstrained.

A reset writes the reference pose (root + 28 joints) into the simulation; the exo joints would keep
their last values and the soft cuff connect would snap the thigh towards the device on the first
step. Only the hip joints matter: the belt is rigid on the pelvis, so in the pelvis frame the strap
point each femur carries depends on that hip's three hinges alone. `femur_in_pelvis` is MuJoCo's
kinematics of that chain (body offset, then each hinge about its axis through its anchor, as
`mj_kinematics`), `model.exoskeleton.solve_exo_joints` the closed-form exo joints for the strap
point; the exo joint velocities are its central difference along the reference hip velocities, so
the cuff point also starts with the femur's velocity. All in float64 on the reset envs only, with
tensor indexing (no device sync).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import mujoco
import numpy as np
import torch

from uniexo.model import exoskeleton as exo

HIP_JOINTS = ("hip_flexion", "hip_adduction", "hip_rotation")
VELOCITY_STEP_S = 1e-4  # central-difference step of the exo joint velocities (float64: error ~1e-8)


@dataclass(frozen=True)
class FemurChain:
    """One femur relative to the pelvis: body offset and its hinge joints (femur frame), in MuJoCo's order."""

    pos: np.ndarray  # (3,) body_pos
    rot: np.ndarray  # (3, 3) body_quat as a matrix
    joint_pos: np.ndarray  # (J, 3)
    joint_axis: np.ndarray  # (J, 3) unit
    qpos0: np.ndarray  # (J,)


def femur_chain(model: "mujoco.MjModel", side: str, prefix: str = "") -> FemurChain:
    """The chain pelvis -> femur_<side> of a compiled model; its joints must be the three hip hinges."""
    body = model.body(f"{prefix}femur_{side}")
    if model.body(int(body.parentid[0])).name != f"{prefix}pelvis":
        raise ValueError(f"femur_{side} is not a child of the pelvis")
    ids = [int(body.jntadr[0]) + k for k in range(int(body.jntnum[0]))]
    names = [model.joint(i).name.removeprefix(prefix) for i in ids]
    hinges = all(model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE for i in ids)
    if names != [f"{j}_{side}" for j in HIP_JOINTS] or not hinges:
        raise ValueError(f"femur_{side} joints {names}: expected the hinges {[f'{j}_{side}' for j in HIP_JOINTS]}")
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, body.quat)
    axes = model.jnt_axis[ids]
    return FemurChain(
        pos=body.pos.copy(),
        rot=rot.reshape(3, 3),
        joint_pos=model.jnt_pos[ids].copy(),
        joint_axis=axes / np.linalg.norm(axes, axis=1, keepdims=True),
        qpos0=model.qpos0[model.jnt_qposadr[ids]].copy(),
    )


def axis_angle_matrix(axis: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) about a unit `axis` (3,) by `angle` (...) (Rodrigues)."""
    x, y, z = axis.unbind()
    zero = torch.zeros((), dtype=axis.dtype, device=axis.device)
    k = torch.stack([torch.stack([zero, -z, y]), torch.stack([z, zero, -x]), torch.stack([-y, x, zero])])
    s, c = torch.sin(angle)[..., None, None], torch.cos(angle)[..., None, None]
    eye = torch.eye(3, dtype=axis.dtype, device=axis.device)
    return eye + s * k + (1 - c) * (k @ k)


def femur_in_pelvis(chain: FemurChain, q: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Femur position (..., 3) and orientation (..., 3, 3) in the pelvis frame for hip angles q (..., J)."""
    kw = {"dtype": q.dtype, "device": q.device}
    pos = torch.as_tensor(chain.pos, **kw).expand(*q.shape[:-1], 3)
    rot = torch.as_tensor(chain.rot, **kw).expand(*q.shape[:-1], 3, 3)
    jpos, jaxis, q0 = (torch.as_tensor(v, **kw) for v in (chain.joint_pos, chain.joint_axis, chain.qpos0))
    for j in range(q.shape[-1]):
        anchor = pos + (rot @ jpos[j][:, None])[..., 0]
        rot = rot @ axis_angle_matrix(jaxis[j], q[..., j] - q0[j])
        pos = anchor - (rot @ jpos[j][:, None])[..., 0]
    return pos, rot


def _on_device(constants, device: str):
    """A copy of a dataclass of numpy arrays with float64 torch tensors on `device` instead."""
    return replace(
        constants,
        **{
            f.name: torch.as_tensor(getattr(constants, f.name), dtype=torch.float64, device=device)
            for f in fields(constants)
        },
    )


class ExoPoseSolver:
    """Writes exo joint positions and velocities consistent with the hip pose of the given envs.

    `model` is the compiled exo model without mjlab's entity prefix (the chain constants);
    `env_model` the env's (with it), for the qpos/qvel addresses.
    """

    def __init__(self, model: "mujoco.MjModel", env_model: "mujoco.MjModel", prefix: str, device: str):
        # the constants as float64 device tensors once: converting numpy arrays at every reset would copy them from
        # pageable host memory, which waits on the GPU
        self.kin = {s: _on_device(k, device) for s, k in exo.exo_kinematics(model).items()}
        self.chains = {s: _on_device(femur_chain(model, s), device) for s in exo.SIDES}
        self.device = device

        def adr(names, table):
            return torch.tensor([int(table[env_model.joint(prefix + n).id]) for n in names], device=device)

        self.hip_q = {s: adr([f"{j}_{s}" for j in HIP_JOINTS], env_model.jnt_qposadr) for s in exo.SIDES}
        self.hip_v = {s: adr([f"{j}_{s}" for j in HIP_JOINTS], env_model.jnt_dofadr) for s in exo.SIDES}
        names = {s: [f"exo_{k}_{s}" for k in ("flexion", "abduction", "slide")] for s in exo.SIDES}
        self.exo_q = torch.cat([adr(names[s], env_model.jnt_qposadr) for s in exo.SIDES])
        self.exo_v = torch.cat([adr(names[s], env_model.jnt_dofadr) for s in exo.SIDES])

    def joints(self, side: str, q: torch.Tensor) -> torch.Tensor:
        """(..., 3) exo (flexion, abduction, slide) of one side for hip angles q (..., 3)."""
        pos, rot = femur_in_pelvis(self.chains[side], q)
        anchor = torch.as_tensor(self.kin[side].femur_anchor, dtype=q.dtype, device=q.device)
        strap = pos + (rot @ anchor[:, None])[..., 0]
        return torch.stack(exo.solve_exo_joints(self.kin[side], strap), dim=-1)

    def solve(self, qpos: torch.Tensor, qvel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Exo joint positions and velocities (K, 6), sides (l, r) x (flexion, abduction, slide)."""
        h = VELOCITY_STEP_S
        pos, vel = [], []
        for s in exo.SIDES:
            q, qd = qpos[:, self.hip_q[s]].double(), qvel[:, self.hip_v[s]].double()
            pos.append(self.joints(s, q))
            vel.append((self.joints(s, q + h * qd) - self.joints(s, q - h * qd)) / (2 * h))
        return torch.cat(pos, dim=-1), torch.cat(vel, dim=-1)

    def apply(self, data, env_ids: torch.Tensor) -> None:
        """Solve and write the exo joints of `env_ids` into `data` (mjlab's torch view of the sim data)."""
        qpos, qvel = self.solve(data.qpos[env_ids], data.qvel[env_ids])
        data.qpos[env_ids[:, None], self.exo_q[None, :]] = qpos.to(data.qpos.dtype)
        data.qvel[env_ids[:, None], self.exo_v[None, :]] = qvel.to(data.qvel.dtype)
