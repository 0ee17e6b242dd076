"""mjlab env -> rsl_rl `VecEnv`, with per-step training metrics that never wait on the device.

mjlab's `RslRlVecEnvWrapper` already returns the observation groups as a TensorDict, which rsl_rl
routes to each model by `obs_groups`. This subclass adds, in `extras["step"]`, the mean over envs
of each weighted reward term and of whatever `metrics_fn` computes (e.g. the tracking error), as
device scalars the trainer averages once per iteration, and `state_dict()`/`load_state_dict()` of
the env for exact resume (`uniexo.envs.snapshot`).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from mjlab.rl import RslRlVecEnvWrapper

from uniexo.envs.snapshot import env_state_dict, load_env_state_dict


class TrainingVecEnv(RslRlVecEnvWrapper):
    def __init__(
        self,
        env,
        metrics_fn: "Callable[[object], dict[str, torch.Tensor]] | None" = None,
        clip_actions: float | None = None,
    ):
        super().__init__(env, clip_actions=clip_actions)
        self.metrics_fn = metrics_fn
        self._reward_names = list(self.unwrapped.reward_manager.active_terms)

    def step(self, actions: torch.Tensor):
        obs, rew, dones, extras = super().step(actions)
        step = reward_term_means(self.unwrapped.reward_manager, self._reward_names)
        if self.metrics_fn is not None:
            step.update(self.metrics_fn(self.unwrapped))
        extras["step"] = step
        return obs, rew, dones, extras

    def state_dict(self) -> dict:
        return env_state_dict(self.unwrapped)

    def load_state_dict(self, state: dict) -> None:
        load_env_state_dict(self.unwrapped, state)


def reward_term_means(reward_manager, names: list[str]) -> dict[str, torch.Tensor]:
    """Mean over envs of each weighted reward term of the last step (device scalars)."""
    means = reward_manager._step_reward.mean(0)  # (num_envs, num_terms) in active_terms order
    return {f"reward/{n}": means[i] for i, n in enumerate(names)}
