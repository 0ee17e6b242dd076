"""The imitation env class: mjlab's `ManagerBasedRlEnv` with a reset path that does not wait on the GPU.

mjlab's reward, termination and action managers and its `CommandTerm` clear per-env buffers with
`x[env_ids] = 0.0` and count terminations with `.item()`. On CUDA each such line copies a host
scalar to the device or reads one back, i.e. synchronises the stream: 11 of the 16 syncs per
`env.step` with mjlab's managers, traced on an H100 (`benchmarks/results/env_throughput_syncs.txt`;
`MotionCommand.reset` removes one more of the same kind). With thousands of
envs some reset every step, so the CPU stalls on each of them and the GPU idles while the CPU
catches up. The managers below do the same writes with `index_fill_` (the scalar travels as a
kernel argument) and log episode sums and termination counts as device tensors, which rsl_rl's
logger averages once per iteration. Their values are unchanged (tested against mjlab's managers).

The syncs left are mjlab's own: `reset_buf.nonzero()` (the reset ids) and four scalar writes in
`ManagerBasedRlEnv.step`, `_reset_idx` and `Simulation.reset`.
"""

from __future__ import annotations

import torch
from mjlab.envs import ManagerBasedRlEnv, ManagerBasedRlEnvCfg
from mjlab.managers.action_manager import ActionManager
from mjlab.managers.reward_manager import RewardManager
from mjlab.managers.termination_manager import TerminationManager

from uniexo.console import quiet_libraries
from uniexo.envs.buffers import fill_rows


class SyncFreeRewardManager(RewardManager):
    def reset(self, env_ids: torch.Tensor | slice | None = None) -> dict[str, torch.Tensor]:
        rows = slice(None) if env_ids is None else env_ids
        extras = {}
        for key, sums in self._episode_sums.items():
            extras["Episode_Reward/" + key] = sums[rows].mean() / self._env.max_episode_length_s
            fill_rows(sums, rows, 0.0)
        for term_cfg in self._class_term_cfgs:
            term_cfg.func.reset(env_ids=env_ids)
        return extras


class SyncFreeTerminationManager(TerminationManager):
    def reset(self, env_ids: torch.Tensor | slice | None = None) -> dict[str, torch.Tensor]:
        rows = slice(None) if env_ids is None else env_ids
        extras = {
            "Episode_Termination/" + key: torch.count_nonzero(done[rows]) for key, done in self._term_dones.items()
        }
        for term_cfg in self._class_term_cfgs:
            term_cfg.func.reset(env_ids=env_ids)
        return extras


class SyncFreeActionManager(ActionManager):
    def reset(self, env_ids: torch.Tensor | slice | None = None) -> dict[str, float]:
        for buf in (self._prev_action, self._prev_prev_action, self._action):
            fill_rows(buf, env_ids, 0.0)
        for term in self._terms.values():
            term.reset(env_ids=env_ids)
        return {}


class ImitationEnv(ManagerBasedRlEnv):
    """`ManagerBasedRlEnv` with the sync-free managers above (`sync_free_resets=False`: mjlab's own)."""

    def __init__(self, cfg: ManagerBasedRlEnvCfg, device: str, sync_free_resets: bool = True, **kwargs):
        self.sync_free_resets = sync_free_resets  # read by load_managers, which the base __init__ calls
        quiet_libraries()  # Warp, mjlab and rsl_rl printouts: only with UNIEXO_VERBOSE=1
        super().__init__(cfg, device, **kwargs)

    def load_managers(self) -> None:
        super().load_managers()
        if not self.sync_free_resets:
            return
        # Rebuilt after the base class built its own: the managers hold no state that others
        # reference at this point, and building them is cheap (function terms, small buffers).
        self.action_manager = SyncFreeActionManager(self.cfg.actions, self)
        self.termination_manager = SyncFreeTerminationManager(self.cfg.terminations, self)
        self.reward_manager = SyncFreeRewardManager(self.cfg.rewards, self, scale_by_dt=self.cfg.scale_rewards_by_dt)
