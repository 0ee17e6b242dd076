"""A tiny rsl_rl VecEnv with the imitation env's observation groups, for tests of the training loop
that need no physics (the distributed test runs it in two processes)."""

from __future__ import annotations

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

SIZES = {"proprio": 6, "reference": 5, "scan": 3}


class FakeVecEnv(VecEnv):
    """Observations drift with the actions; reward = -|action - target|; episodes end every `horizon` steps."""

    def __init__(self, num_envs: int = 4, num_actions: int = 3, seed: int = 0, horizon: int = 5):
        self.num_envs, self.num_actions, self.device = num_envs, num_actions, "cpu"
        self.max_episode_length = horizon
        self.episode_length_buf = torch.zeros(num_envs, dtype=torch.long)
        self.gen = torch.Generator().manual_seed(seed)
        self.target = torch.rand(num_actions, generator=self.gen)
        self.state = {k: torch.randn(num_envs, n, generator=self.gen) for k, n in SIZES.items()}
        self.cfg = {}

    def get_observations(self) -> TensorDict:
        return TensorDict({k: v.clone() for k, v in self.state.items()}, batch_size=[self.num_envs])

    def step(self, actions: torch.Tensor):
        for k, v in self.state.items():
            v.mul_(0.9).add_(0.1 * actions.mean(-1, keepdim=True) + 0.05 * torch.randn(v.shape, generator=self.gen))
        rew = -(actions - self.target).abs().mean(-1)
        self.episode_length_buf += 1
        dones = (self.episode_length_buf >= self.max_episode_length).long()
        self.episode_length_buf[dones.bool()] = 0
        return self.get_observations(), rew, dones, {"time_outs": dones.bool(), "step": {"metric": rew.mean()}}

    def state_dict(self) -> dict:
        return {
            "gen": self.gen.get_state(),
            "target": self.target.clone(),
            "state": {k: v.clone() for k, v in self.state.items()},
            "len": self.episode_length_buf.clone(),
        }

    def load_state_dict(self, s: dict) -> None:
        self.gen.set_state(s["gen"])
        self.target.copy_(s["target"])
        for k, v in s["state"].items():
            self.state[k].copy_(v)
        self.episode_length_buf.copy_(s["len"])


def tiny_config(iterations: int = 4):
    from uniexo.rl.config import ModelConfig, PpoConfig, TrainConfig

    return TrainConfig(
        num_steps_per_env=6,
        iterations=iterations,
        save_interval=2,
        actor=ModelConfig(hidden_dims=(16, 16)),
        critic=ModelConfig(hidden_dims=(16, 16)),
        ppo=PpoConfig(num_learning_epochs=2, num_mini_batches=2, learning_rate=1e-3),
    )
