"""Quantities shared by the imitation observations, rewards and terminations, computed once.

mjlab calls every term separately; the termination, reward and observation terms of one step all
need the same body kinematics and reference errors. `TrackingState` reads the simulation once per
`MotionCommand.version` (bumped by every frame advance and state write) and caches what the terms
derive from it, so each quantity costs one batched computation per step.

The pure functions below take plain tensors so unit tests can feed hand-made states.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import torch

from uniexo.envs import frames
from uniexo.envs.layout import FOOT_SENSORS, OBS_BODIES
from uniexo.envs.motion_command import POS, QD, ROT, VEL, MotionCommand, Q
from uniexo.envs.physics import ensure_fresh
from uniexo.model.myoleg import TRACKED_BODIES

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv

COMMAND_NAME = "motion"
NB = len(TRACKED_BODIES)
# The tracked bodies lead OBS_BODIES (layout.py), so they are the slice [:NB] of the body arrays.
assert OBS_BODIES[:NB] == TRACKED_BODIES


@dataclass
class BodyKinematics:
    """World-frame kinematics of the OBS_BODIES and the heading frame of the root."""

    pos: torch.Tensor  # (N, 15, 3)
    mat: torch.Tensor  # (N, 15, 3, 3)
    linvel: torch.Tensor  # (N, 15, 3)
    angvel: torch.Tensor  # (N, 15, 3)
    root_mat: torch.Tensor  # (N, 3, 3) orientation of the free-joint body
    root_quat: torch.Tensor  # (N, 4)
    heading: torch.Tensor  # (N, 3, 3) yaw-only rotation of the root frame


def body_kinematics(pos, mat, cvel, root_com, root_mat, root_quat) -> BodyKinematics:
    linvel = frames.point_velocity(cvel, pos, root_com[:, None, :])
    heading = frames.heading_matrix(*frames.yaw_cos_sin_from_matrix(root_mat))
    return BodyKinematics(pos, mat, linvel, cvel[..., 0:3], root_mat, root_quat, heading)


@dataclass
class ReferenceErrors:
    """Eq. (1) errors of the current frame (world frame), pelvis row of the body errors = 0."""

    pos: torch.Tensor  # (N, 7, 3) (p_ref_i - p_ref_1) - (p_i - p_1)
    vel: torch.Tensor  # (N, 7, 3)
    q: torch.Tensor  # (N, 28) q_ref - q
    qd: torch.Tensor  # (N, 28)
    pelvis_pos: torch.Tensor  # (N, 3) p_ref_1 - p_1
    pelvis_vel: torch.Tensor  # (N, 3) v_ref_1 - v_1


def reference_errors(
    kin: BodyKinematics, ref_row: torch.Tensor, origin: torch.Tensor, q: torch.Tensor, qd: torch.Tensor
) -> ReferenceErrors:
    n = ref_row.shape[0]
    p = kin.pos[:, :NB]
    v = kin.linvel[:, :NB]
    p_ref = ref_row[:, POS].reshape(n, NB, 3) + origin[:, None, :]
    v_ref = ref_row[:, VEL].reshape(n, NB, 3)
    dp = p_ref - p
    dv = v_ref - v
    return ReferenceErrors(
        pos=dp - dp[:, :1],
        vel=dv - dv[:, :1],
        q=ref_row[:, Q] - q,
        qd=ref_row[:, QD] - qd,
        pelvis_pos=dp[:, 0],
        pelvis_vel=dv[:, 0],
    )


def tracking_error_obs(kin: BodyKinematics, err: ReferenceErrors, ref_row: torch.Tensor) -> torch.Tensor:
    """The 84-value tracking error (see layout.py)."""
    n = ref_row.shape[0]
    pos = torch.cat([err.pelvis_pos[:, None], err.pos[:, 1:]], dim=1)
    vel = torch.cat([err.pelvis_vel[:, None], err.vel[:, 1:]], dim=1)
    ref6 = ref_row[:, ROT].reshape(n, NB, 2, 3)  # two world columns per body
    mat_t = kin.mat[:, :NB].transpose(-1, -2)  # R^T
    rot_err = torch.einsum("nkij,nkcj->nkci", mat_t, ref6).reshape(n, NB * 6)  # columns of R^T R_ref
    vecs = frames.to_frame(torch.cat([pos, vel], dim=1), kin.heading)
    return torch.cat([vecs[:, :NB].reshape(n, -1), rot_err, vecs[:, NB:].reshape(n, -1)], dim=1)


def reference_window_obs(
    kin: BodyKinematics, window: torch.Tensor, origin: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(reference pose 21, future frames 5x140) in the root frame (see layout.py)."""
    n, k, _ = window.shape
    pelvis = kin.pos[:, 0]
    pos = window[:, :, POS].reshape(n, k, NB, 3) + (origin - pelvis)[:, None, None, :]
    rot = window[:, :, ROT].reshape(n, k, 2 * NB, 3)
    vel = window[:, :, VEL].reshape(n, k, NB, 3)
    vecs = frames.to_frame(torch.cat([pos, rot, vel], dim=2), kin.heading)  # (n, k, 4*NB, 3)
    ref_pose = vecs[:, 0, :NB].reshape(n, NB * 3)
    fut = vecs[:, 1:].reshape(n, k - 1, 4 * NB * 3)
    future = torch.cat([fut, window[:, 1:, Q.start : QD.stop]], dim=2).reshape(n, -1)
    return ref_pose, future


def body_state_obs(kin: BodyKinematics) -> torch.Tensor:
    """The 222-value body state (see layout.py)."""
    n, nb, _ = kin.pos.shape
    rel = kin.pos - kin.pos[:, :1]
    cols = kin.mat.transpose(-1, -2)[:, :, 0:2, :].reshape(n, 2 * nb, 3)  # columns 0 and 1 as rows
    vecs = frames.to_frame(torch.cat([rel[:, 1:], cols, kin.linvel, kin.angvel], dim=1), kin.heading)
    return vecs.reshape(n, -1)


class TrackingState:
    """Per-env cache of the shared quantities, keyed by the motion command's version."""

    def __init__(self, env: "ManagerBasedRlEnv", command: MotionCommand):
        mj = env.sim.mj_model
        prefix = f"{command.cfg.entity_name}/"
        dev = env.device
        self.env = env
        self.command = command
        root_body = mj.body(prefix + command.cfg.root_body).id
        self.body_ids = torch.tensor([mj.body(prefix + b).id for b in OBS_BODIES], device=dev)
        self.mat_ids = torch.cat([self.body_ids, torch.tensor([root_body], device=dev)])
        self.root_body = int(root_body)
        self.root_tree = int(mj.body_rootid[root_body])
        self.qpos_adr = command.qpos_adr
        self.qvel_adr = command.qvel_adr
        touch = []
        for name in FOOT_SENSORS:
            sid = mj.sensor(prefix + name).id
            touch.append(int(mj.sensor_adr[sid]))
        self.touch_adr = torch.tensor(touch, device=dev)

        muscles = [i for i in range(mj.nu) if mj.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE]
        self.muscle_ids = torch.tensor(muscles, device=dev)
        self.muscle_act_adr = torch.tensor([int(mj.actuator_actadr[i]) for i in muscles], device=dev)
        self.muscle_tendons = torch.tensor([int(mj.actuator_trnid[i, 0]) for i in muscles], device=dev)
        peak = torch.tensor(mj.actuator_gainprm[muscles, 2], dtype=torch.float32, device=dev)
        self.inv_peak_force = 1.0 / torch.where(peak > 0, peak, torch.ones_like(peak))
        self._version = -1
        self._cache: dict[str, object] = {}

    @staticmethod
    def of(env: "ManagerBasedRlEnv") -> "TrackingState":
        """The env's state; every term reaches the sim through it, so a deferred refresh runs first."""
        ensure_fresh(env.sim)
        command = env.command_manager.get_term(COMMAND_NAME)
        state = getattr(command, "tracking_state", None)
        if state is None:
            state = TrackingState(env, command)
            command.tracking_state = state
        return state

    def _get(self, key: str, make):
        if self.command.version != self._version or self._step != self.env._sim_step_counter:
            self._cache.clear()
            self._version = self.command.version
            self._step = self.env._sim_step_counter
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    _step = -1

    @property
    def data(self):
        return self.env.sim.data

    def kinematics(self) -> BodyKinematics:
        def make():
            d = self.data
            ids = self.body_ids
            mat = d.xmat[:, self.mat_ids]
            return body_kinematics(
                d.xpos[:, ids],
                mat[:, :-1],
                d.cvel[:, ids],
                d.subtree_com[:, self.root_tree],
                mat[:, -1],
                d.xquat[:, self.root_body],
            )

        return self._get("kin", make)

    def window(self) -> torch.Tensor:
        return self._get("window", self.command.window)

    def errors(self) -> ReferenceErrors:
        def make():
            d = self.data
            return reference_errors(
                self.kinematics(),
                self.window()[:, 0],
                self.command.env_origins,
                d.qpos[:, self.qpos_adr],
                d.qvel[:, self.qvel_adr],
            )

        return self._get("err", make)

    def reference_obs(self) -> tuple[torch.Tensor, torch.Tensor]:
        return self._get(
            "refobs", lambda: reference_window_obs(self.kinematics(), self.window(), self.command.env_origins)
        )

    def activations(self) -> torch.Tensor:
        return self._get("act", lambda: self.data.act[:, self.muscle_act_adr])
