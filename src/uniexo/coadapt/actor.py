"""The two actors of co-adaptation as one rsl_rl model (see the package docstring for the design).

`CoadaptActor` = the human actor (any rsl_rl model named by a policy checkpoint; here the unified
policy) + `ExoActor` (the Stage-1 predictor with a Gaussian head). Actions are [human (80), exo (2)];
every distribution quantity PPO reads is the pair's: log-probability, entropy and KL are sums,
the distribution parameters the concatenation of the two tuples (human first).
"""

from __future__ import annotations

import copy
from dataclasses import asdict
from typing import Any

import torch
from rsl_rl.utils import unpad_trajectories
from tensordict import TensorDict
from torch import nn

from uniexo.policies.exo_controller import ExoController, ExoControllerConfig
from uniexo.rl.checkpoint import check_classes, resolve_distribution_class, resolve_model_class
from uniexo.typed_config import build

MODEL_CLASS = "uniexo.coadapt.actor:CoadaptActor"
EXO_GROUP = "exo"
NUM_LEGS = 2


class ExoActor(nn.Module):
    """pi_e: the per-leg controller on each leg's window (N, 2 x D) -> mean M̂ (N, 2), one std for both legs."""

    def __init__(self, obs, group: str, cfg: ExoControllerConfig, distribution_cfg: dict):
        super().__init__()
        if group not in obs.keys():
            raise ValueError(f"observation group {group!r} is not in the observations ({sorted(obs.keys())})")
        width = int(obs[group].shape[-1])
        if width != NUM_LEGS * cfg.input_dim:
            raise ValueError(f"group {group!r} has {width} values; the controller takes 2 x {cfg.input_dim}")
        self.group = group
        self.controller = ExoController(cfg)
        dist = dict(distribution_cfg)
        # (an allow-listed class only: the config may come from a checkpoint, `rl.checkpoint.check_classes`)
        self.distribution = resolve_distribution_class(dist.pop("class_name"))(1, **dist)  # one std for both legs

    def mean(self, obs, masks: torch.Tensor | None = None) -> torch.Tensor:
        x = obs[self.group]
        if masks is not None:  # rsl_rl's padded trajectories [T, B_traj, ...] -> [T, B_env, ...]
            x = unpad_trajectories(x, masks)
        return self.controller(x.unflatten(-1, (NUM_LEGS, -1))).float()

    def forward(self, obs, masks: torch.Tensor | None = None, stochastic_output: bool = False) -> torch.Tensor:
        m = self.mean(obs, masks)
        if stochastic_output:
            self.distribution.update(m)
            return self.distribution.sample()
        return self.distribution.deterministic_output(m)


class CoadaptActor(nn.Module):
    """The human and exo actors behind rsl_rl's model interface (constructor as rsl_rl calls it).

    `human`: {"model_class", "model_kwargs", "obs_groups" (its groups), "num_actions"} of a policy checkpoint;
    `exo`: an `ExoControllerConfig` as a dict; `distribution_cfg`: the exo actor's Gaussian head.
    """

    def __init__(
        self,
        obs,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        human: dict[str, Any],
        exo: dict[str, Any],
        distribution_cfg: dict,
        exo_group: str = EXO_GROUP,
    ) -> None:
        super().__init__()
        human = copy.deepcopy(human)  # rsl_rl pops keys from the model's distribution config
        groups = list(human["obs_groups"])
        expected = sorted([*groups, exo_group])
        if sorted(obs_groups[obs_set]) != expected:
            raise ValueError(f"obs_groups[{obs_set!r}] = {obs_groups[obs_set]}; the two actors read {expected}")
        self.num_human_actions = int(human["num_actions"])
        if output_dim != self.num_human_actions + NUM_LEGS:
            raise ValueError(f"{output_dim} actions; the actors give {self.num_human_actions} + {NUM_LEGS}")
        check_classes(human, "coadapt actor", "human.")
        cls = resolve_model_class(human["model_class"], "coadapt actor", "human.model_class")
        self.human = cls(obs, {obs_set: groups}, obs_set, self.num_human_actions, **human["model_kwargs"])
        cfg = build(ExoControllerConfig, dict(exo), where="coadapt actor", prefix="exo")
        self.exo = ExoActor(obs, exo_group, cfg, distribution_cfg)
        self.obs_groups = [*groups, exo_group]
        self.is_recurrent = bool(getattr(self.human, "is_recurrent", False))
        self._num_human_params: int | None = None

    # -- acting and replay ----------------------------------------------------------------------------------

    def forward(self, obs, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        a_h = self.human(obs, masks=masks, hidden_state=hidden_state, stochastic_output=stochastic_output)
        a_e = self.exo(obs, masks=masks, stochastic_output=stochastic_output)
        return torch.cat([a_h, a_e.to(a_h.dtype)], dim=-1)

    def split(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Joint actions -> (human, exo)."""
        return actions[..., : self.num_human_actions], actions[..., self.num_human_actions :]

    # -- the joint distribution (after a stochastic forward) ------------------------------------------------

    def get_output_log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        """log pi(a) = log pi_h(a_h) + log pi_e(a_e): the actors sample independently given the state."""
        a_h, a_e = self.split(outputs)
        return self.human.get_output_log_prob(a_h) + self.exo.distribution.log_prob(a_e)

    @property
    def output_entropy(self) -> torch.Tensor:
        return self.human.output_entropy + self.exo.distribution.entropy

    @property
    def output_distribution_params(self) -> tuple[torch.Tensor, ...]:
        human = tuple(self.human.output_distribution_params)
        self._num_human_params = len(human)
        return (*human, *self.exo.distribution.params)

    def get_kl_divergence(self, old_params, new_params) -> torch.Tensor:
        """KL of the product distribution = the sum of the two actors' KLs."""
        k = self._num_human_params
        if k is None:
            raise RuntimeError("distribution parameters were never read (no stochastic forward yet)")
        human = self.human.get_kl_divergence(tuple(old_params[:k]), tuple(new_params[:k]))
        return human + self.exo.distribution.kl_divergence(tuple(old_params[k:]), tuple(new_params[k:]))

    @property
    def output_mean(self) -> torch.Tensor:
        return torch.cat([self.human.output_mean, self.exo.distribution.mean], dim=-1)

    @property
    def output_std(self) -> torch.Tensor:
        return torch.cat([self.human.output_std, self.exo.distribution.std], dim=-1)

    @property
    def exo_std(self) -> float:
        """The exo head's std (one for both legs)."""
        return float(self.exo.distribution.std_param.detach().mean())

    # -- state ----------------------------------------------------------------------------------------------

    def update_normalization(self, obs) -> None:
        """Nothing learns: the exo's normalisation is the predictor's constants and the human's stays the fine-tuned
        policy's (as in fine-tuning, `pipeline.finetune.ppo_start`). rsl_rl calls this after every rollout step; a
        learning normaliser would make the update replay the rollout under other input statistics than the actions
        were drawn with, and move the importance ratios off 1 before any gradient step (`rl.trainer.ReplayMeter`)."""

    def reset(self, dones=None, hidden_state=None) -> None:
        self.human.reset(dones, hidden_state)

    def get_hidden_state(self):
        return self.human.get_hidden_state()

    def detach_hidden_state(self, dones=None) -> None:
        self.human.detach_hidden_state(dones)


def exo_distribution_cfg(init_std: float) -> dict:
    return {"class_name": "GaussianDistribution", "init_std": float(init_std), "std_type": "scalar"}


def joint_start(human: dict, predictor: ExoController, exo_init_std: float, device: str = "cpu") -> dict:
    """A policy-checkpoint-like dict of the joint actor (what `PpoTrainer(actor=...)` takes), its weights the
    human checkpoint's actor and the predictor's; `human` is a policy checkpoint (`rl.checkpoint`) as loaded."""
    human_groups = list(human["obs_groups"]["actor"])
    spec = {
        "model_class": human["model_class"],
        "model_kwargs": human["model_kwargs"],
        "obs_groups": human_groups,
        "num_actions": int(human["num_actions"]),
    }
    cfg = predictor.cfg
    kwargs = {"human": spec, "exo": asdict(cfg), "distribution_cfg": exo_distribution_cfg(exo_init_std)}
    obs_dims = {**{g: int(human["obs_dims"][g]) for g in human_groups}, EXO_GROUP: NUM_LEGS * cfg.input_dim}
    dummy = TensorDict({k: torch.zeros(1, n) for k, n in obs_dims.items()}, batch_size=[1])
    groups = {"actor": [*human_groups, EXO_GROUP]}
    actor = CoadaptActor(dummy, groups, "actor", spec["num_actions"] + NUM_LEGS, **copy.deepcopy(kwargs))
    actor.human.load_state_dict(human["actor_state_dict"])
    actor.exo.controller.load_state_dict(predictor.state_dict())
    return {
        "model_class": MODEL_CLASS,
        "model_kwargs": kwargs,
        "obs_groups": groups,
        "obs_dims": obs_dims,
        "num_actions": spec["num_actions"] + NUM_LEGS,
        "actor_state_dict": {k: v.to(device) for k, v in actor.state_dict().items()},
    }
