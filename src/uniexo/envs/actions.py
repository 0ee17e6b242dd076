"""The human policy's action: 80 muscle excitations, clamped to [0, 1] and written to `ctrl`.

MuJoCo's muscle activation dynamics then map excitation to activation. The excitation is held for
all physics substeps of a policy step, so it is written once per policy step, not per substep.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import torch
from mjlab.managers.action_manager import ActionTerm, ActionTermCfg

from uniexo.envs.buffers import fill_rows

if TYPE_CHECKING:
    from mjlab.envs import ManagerBasedRlEnv


@dataclass(kw_only=True)
class MuscleExcitationActionCfg(ActionTermCfg):
    entity_name: str = "robot"

    def build(self, env: "ManagerBasedRlEnv") -> "MuscleExcitationAction":
        return MuscleExcitationAction(self, env)


class MuscleExcitationAction(ActionTerm):
    cfg: MuscleExcitationActionCfg

    def __init__(self, cfg: MuscleExcitationActionCfg, env: "ManagerBasedRlEnv"):
        super().__init__(cfg, env)

        mj = env.sim.mj_model
        ids = [i for i in range(mj.nu) if mj.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_MUSCLE]
        if not ids:
            raise ValueError("model has no muscle actuators")
        contiguous = ids == list(range(ids[0], ids[-1] + 1))
        self._ctrl_cols = slice(ids[0], ids[-1] + 1) if contiguous else torch.tensor(ids, device=self.device)
        self._raw = torch.zeros(self.num_envs, len(ids), device=self.device)
        self._processed = torch.zeros_like(self._raw)

    @property
    def action_dim(self) -> int:
        return self._raw.shape[1]

    @property
    def raw_action(self) -> torch.Tensor:
        return self._raw

    @property
    def processed_action(self) -> torch.Tensor:
        return self._processed

    def process_actions(self, actions: torch.Tensor) -> None:
        self._raw.copy_(actions)
        torch.clamp(actions, 0.0, 1.0, out=self._processed)
        self._env.sim.data.ctrl[:, self._ctrl_cols] = self._processed

    def apply_actions(self) -> None:
        # ctrl was written in process_actions and nothing else writes muscle ctrl between substeps.
        pass

    def reset(self, env_ids: torch.Tensor | slice | None = None) -> None:
        fill_rows(self._raw, env_ids, 0.0)
        fill_rows(self._processed, env_ids, 0.0)
