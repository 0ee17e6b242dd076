"""A physics-free VecEnv with the exo-on task's observation groups, a tiny fine-tuned human policy checkpoint and
a tiny Stage-1 predictor, for tests of the co-adaptation actor and stage."""

from __future__ import annotations

import torch

from tests.rl.fake_env import FakeVecEnv
from uniexo.policies.exo_controller import ExoController, ExoControllerConfig

EXO_CFG = ExoControllerConfig(window_s=0.03, hidden_dims=(8,))  # 3 samples: 14 inputs per leg
HUMAN_GROUPS = ["reference", "proprio", "scan"]
SIZES = {"proprio": 6, "reference": 5, "scan": 3, "exo": 2 * EXO_CFG.input_dim, "exo_state": 8}


class FakeCoadaptEnv(FakeVecEnv):
    """FakeVecEnv (observations drift with the actions) with the exo groups and 4 + 2 actions."""

    def __init__(self, num_envs: int = 4, seed: int = 0, horizon: int = 5, num_human_actions: int = 4):
        super().__init__(num_envs=num_envs, num_actions=num_human_actions + 2, seed=seed, horizon=horizon)
        self.state = {k: torch.randn(num_envs, n, generator=self.gen) for k, n in SIZES.items()}


def human_checkpoint(seed: int = 0, num_actions: int = 4) -> dict:
    """A policy checkpoint (`rl.checkpoint` format) of a tiny unified policy, as `finetune` writes it (the real one
    has 80 actions: a summed log-density of that many dimensions is what makes replay errors blow up)."""
    from tensordict import TensorDict

    from uniexo.policies.unified import UnifiedModel
    from uniexo.rl.checkpoint import POLICY_FORMAT

    torch.manual_seed(seed)
    dims = {g: SIZES[g] for g in HUMAN_GROUPS}
    obs = TensorDict({k: torch.randn(3, n) for k, n in dims.items()}, batch_size=[3])
    gaussian = {"class_name": "GaussianDistribution", "init_std": 0.3, "std_type": "scalar"}
    kwargs = {
        "latent_dim": 3,
        "encoder_hidden_dims": (8,),
        "hidden_dims": (8, 8),
        "sample_latent": False,
        "distribution_cfg": gaussian,
    }
    groups = {"actor": HUMAN_GROUPS, "critic": HUMAN_GROUPS}
    model = UnifiedModel(
        obs, groups, "actor", num_actions, **{**kwargs, "distribution_cfg": dict(kwargs["distribution_cfg"])}
    )
    model.update_normalization(obs)
    return {
        "format": POLICY_FORMAT,
        "model_class": "uniexo.policies.unified:UnifiedModel",
        "model_kwargs": kwargs,
        "obs_groups": groups,
        "obs_dims": dims,
        "num_actions": num_actions,
        "actor_state_dict": model.state_dict(),
    }


def predictor(seed: int = 1) -> ExoController:
    torch.manual_seed(seed)
    model = ExoController(EXO_CFG)
    model.obs_mean.normal_()
    model.obs_std.uniform_(0.5, 2.0)
    return model.eval()


def tiny_config(iterations: int = 2):
    from uniexo.coadapt.config import CRITIC_GROUPS, CoadaptConfig
    from uniexo.rl.config import ModelConfig, PpoConfig

    return CoadaptConfig(
        num_steps_per_env=6,
        iterations=iterations,
        save_interval=1,
        num_envs=4,
        critic=ModelConfig(hidden_dims=(16, 16), obs_groups=CRITIC_GROUPS),
        ppo=PpoConfig(num_learning_epochs=2, num_mini_batches=2, learning_rate=1e-3),
    )
