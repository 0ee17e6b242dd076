"""The hip signals of the exo-on task, from `envs.hip_signals` (the one definition the recorder shares).

Legs ("l", "r"). The human's moment is `hip_signals.hip_net_moment`, what the muscles and passive
structures put on the `hip_flexion_*` dofs; the exo motors act on their own coaxial joints, so it
does not include the device: it is the muscle's share tau_muscle of Eq. 9, and the net moment is
tau_net = tau_muscle + tau_exo.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from uniexo.envs import hip_signals as hs

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


class HipKinematics:
    """The two hip flexion joints of an env's model (entity prefix `entity_name/`)."""

    def __init__(self, env: "ManagerBasedRlEnv", entity_name: str = "robot"):
        self.env = env
        self.index = hs.HipIndex.from_model(env.sim.mj_model, prefix=f"{entity_name}/", device=env.device)

    def angle_velocity(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Hip flexion angle (rad) and angular velocity (rad/s), (N, 2) each (integration state: never stale)."""
        d = self.env.sim.data
        return hs.hip_angle(d.qpos, self.index), hs.hip_velocity(d.qvel, self.index)

    def human_moment(self) -> torch.Tensor:
        """(N, 2) sagittal hip moment of muscles + passive forces (N m, + = flexion), passive forces refreshed."""
        hs.refresh_passive(self.env.sim)
        d = self.env.sim.data
        return hs.hip_net_moment(d.qfrc_actuator, d.qfrc_passive, self.index)
