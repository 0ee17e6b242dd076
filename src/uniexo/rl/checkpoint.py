"""Policy checkpoints: what later stages load (DAgger teachers and students, evaluation, export).

A training checkpoint (`PpoTrainer.save`) holds everything needed to resume, env state included.
A policy checkpoint holds one actor (with its observation normaliser), the class and keyword
arguments that rebuild it, the observation-group sizes, and metadata (training counters, skill,
...), so a stage can rebuild the actor without an env (`load_actor`): the experts' `ExpertModel`
and the unified policy's `UnifiedModel` alike.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from rsl_rl.utils import resolve_callable
from tensordict import TensorDict

from uniexo.errors import InputError
from uniexo.io import atomic_path, read_checkpoint

POLICY_FORMAT = "uniexo-policy-2"
EXPERT_CLASS = "uniexo.policies.expert:ExpertModel"
# The only classes a checkpoint may name: a name is resolved by importing and calling it with the checkpoint's own
# arguments, so an arbitrary one would run whatever code a crafted file chooses (`weights_only` keeps pickles out,
# not names). The distributions are rsl_rl's simple names, as rsl_rl resolves them.
MODEL_CLASSES = frozenset({EXPERT_CLASS, "uniexo.policies.unified:UnifiedModel", "uniexo.coadapt.actor:CoadaptActor"})
DISTRIBUTION_CLASSES = frozenset({"GaussianDistribution", "HeteroscedasticGaussianDistribution"})


def expert_model_kwargs(cfg) -> dict[str, Any]:
    """Constructor arguments of the expert actor of a `TrainConfig` (what `rsl_rl_train_cfg` passes)."""
    a = cfg.actor
    gaussian = {"class_name": "GaussianDistribution", "init_std": cfg.init_std, "std_type": "scalar"}
    return {
        "hidden_dims": tuple(a.hidden_dims),
        "activation": a.activation,
        "layer_norm": a.layer_norm,
        "obs_normalization": a.obs_normalization,
        "distribution_cfg": gaussian,
    }


def save_actor(
    path: str | Path,
    actor,
    *,
    model_class: str,
    model_kwargs: dict,
    obs_groups: dict,
    obs_dims: dict[str, int],
    num_actions: int,
    **extra: Any,
) -> Path:
    """Atomically write one actor as a policy checkpoint."""
    state = {
        "format": POLICY_FORMAT,
        "model_class": model_class,
        "model_kwargs": model_kwargs,
        "obs_groups": obs_groups,
        "obs_dims": obs_dims,
        "num_actions": int(num_actions),
        "actor_state_dict": actor.state_dict(),
        **extra,
    }
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return path


def save_policy(trainer, path: str | Path, **extra: Any) -> Path:
    """The trainer's expert actor (and its critic, for reference) as a policy checkpoint."""
    return save_actor(
        path,
        trainer.alg.get_policy(),
        model_class=EXPERT_CLASS,
        model_kwargs=expert_model_kwargs(trainer.cfg),
        obs_groups=trainer.train_cfg["obs_groups"],
        obs_dims={k: int(v.shape[-1]) for k, v in trainer.obs.items()},
        num_actions=trainer.env.num_actions,
        config=asdict(trainer.cfg),
        iteration=trainer.iteration,
        total_steps=trainer.total_steps,
        critic_state_dict=trainer.alg.critic.state_dict(),
        **extra,
    )


def check_classes(spec: Any, where: str | Path, prefix: str = "") -> None:
    """Refuse a checkpoint header (`model_class`, `model_kwargs`) that names a class outside the allow-lists: the
    model, its `distribution_cfg`, and for the co-adapted actor the human model and the exo head inside it."""
    if not isinstance(spec, dict):
        raise InputError(where, f"expected a mapping, got {type(spec).__name__}", field=prefix.rstrip(".") or None)
    model = spec.get("model_class")
    if not isinstance(model, str) or model not in MODEL_CLASSES:
        raise InputError(where, f"{model!r}; expected one of {sorted(MODEL_CLASSES)}", field=f"{prefix}model_class")
    kwargs = spec.get("model_kwargs", {})
    if not isinstance(kwargs, dict):
        raise InputError(where, f"expected a mapping, got {type(kwargs).__name__}", field=f"{prefix}model_kwargs")
    _check_distribution(kwargs.get("distribution_cfg"), where, f"{prefix}model_kwargs.distribution_cfg")
    if model == "uniexo.coadapt.actor:CoadaptActor":
        check_classes(kwargs.get("human"), where, f"{prefix}model_kwargs.human.")


def _check_distribution(cfg: Any, where: str | Path, field: str) -> None:
    if cfg is None:
        return
    name = cfg.get("class_name") if isinstance(cfg, dict) else cfg
    if not isinstance(name, str) or name not in DISTRIBUTION_CLASSES:
        raise InputError(
            where, f"{name!r}; expected one of {sorted(DISTRIBUTION_CLASSES)}", field=f"{field}.class_name"
        )


def resolve_model_class(name: str, where: str | Path = "checkpoint", field: str = "model_class"):
    """The class an allow-listed name stands for (`MODEL_CLASSES`); anything else is refused unresolved."""
    if name not in MODEL_CLASSES:
        raise InputError(where, f"{name!r}; expected one of {sorted(MODEL_CLASSES)}", field=field)
    return resolve_callable(name)


def resolve_distribution_class(name: str, where: str | Path = "checkpoint", field: str = "distribution_cfg"):
    """The distribution an allow-listed simple name stands for (`DISTRIBUTION_CLASSES`)."""
    _check_distribution(name, where, field.removesuffix(".class_name"))
    return resolve_callable(name)


def build_actor(state: dict, device: str = "cpu"):
    """A fresh actor of the class and sizes a policy checkpoint names (weights not loaded)."""
    dummy = TensorDict({k: torch.zeros(1, n, device=device) for k, n in state["obs_dims"].items()}, batch_size=[1])
    kwargs = dict(state["model_kwargs"])
    if "distribution_cfg" in kwargs:
        kwargs["distribution_cfg"] = dict(kwargs["distribution_cfg"])  # rsl_rl pops its class name
    check_classes(state, state.get("path", "policy checkpoint"))
    cls = resolve_model_class(state["model_class"])
    return cls(dummy, state["obs_groups"], "actor", state["num_actions"], **kwargs).to(device)


def read_policy(path: str | Path, device: str = "cpu") -> dict:
    """A policy checkpoint's contents (plain data and tensors only: `uniexo.io.read_checkpoint`), format checked."""
    state = read_checkpoint(path, device, what="policy checkpoint")
    if not isinstance(state, dict) or state.get("format") != POLICY_FORMAT or "actor_state_dict" not in state:
        raise InputError(path, f"not a uniexo policy checkpoint (expected format {POLICY_FORMAT})", field="format")
    check_classes(state, path)
    return state


def load_actor(path: str | Path, device: str = "cpu"):
    """The actor of a policy checkpoint, in eval mode: `actor(obs_tensordict)` gives deterministic actions."""
    state = read_policy(path, device)
    actor = build_actor(state, device)
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    return actor, state
