"""Policy checkpoints: what later stages load (DAgger teachers, evaluation, export).

A training checkpoint (`PpoTrainer.save`) holds everything needed to resume, env state included.
The policy checkpoint written at the end of a stage holds only the models (with their observation
normalisers), the config that built them, the observation-group sizes and the training counters,
so a stage can rebuild the actor without an env (`load_actor`).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

POLICY_FORMAT = "uniexo-policy-1"


def save_policy(trainer, path: str | Path, **extra: Any) -> Path:
    """Atomically write the trainer's actor-critic as a policy checkpoint (plus `extra` metadata)."""
    from uniexo.io import atomic_path

    alg = trainer.alg
    state = {
        "format": POLICY_FORMAT,
        "config": asdict(trainer.cfg),
        "iteration": trainer.iteration,
        "total_steps": trainer.total_steps,
        "obs_groups": trainer.train_cfg["obs_groups"],
        "obs_dims": {k: int(v.shape[-1]) for k, v in trainer.obs.items()},
        "num_actions": int(trainer.env.num_actions),
        "actor_state_dict": alg.get_policy().state_dict(),
        "critic_state_dict": alg.critic.state_dict(),
        **extra,
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return path


def load_actor(path: str | Path, device: str = "cpu"):
    """The actor of a policy checkpoint, in eval mode: `actor(obs_tensordict)` gives deterministic actions."""
    from tensordict import TensorDict

    from uniexo.errors import InputError
    from uniexo.policies.expert import ExpertModel

    state = torch.load(path, map_location=device, weights_only=False)
    if not isinstance(state, dict) or state.get("format") != POLICY_FORMAT:
        raise InputError(path, f"not a uniexo policy checkpoint (expected format {POLICY_FORMAT})", field="format")
    cfg = state["config"]["actor"]
    dummy = TensorDict({k: torch.zeros(1, n, device=device) for k, n in state["obs_dims"].items()}, batch_size=[1])
    actor = ExpertModel(
        dummy,
        state["obs_groups"],
        "actor",
        state["num_actions"],
        hidden_dims=tuple(cfg["hidden_dims"]),
        activation=cfg["activation"],
        obs_normalization=cfg["obs_normalization"],
        layer_norm=cfg["layer_norm"],
        distribution_cfg={
            "class_name": "GaussianDistribution",
            "init_std": state["config"]["init_std"],
            "std_type": "scalar",
        },
    ).to(device)
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    return actor, state
