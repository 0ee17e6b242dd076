"""The unified student DAgger distils the experts into (paper Sec. III-B, Eq. 6): its model and first std."""

from __future__ import annotations

import torch

from uniexo.sections.dagger import DaggerStageConfig

STUDENT_CLASS = "uniexo.policies.unified:UnifiedModel"


def student_kwargs(sec: DaggerStageConfig, init_std: float) -> dict:
    """The unified model's kwargs (rsl_rl's `class_name` form) from the dagger params, a scalar Gaussian of
    `init_std`."""
    gaussian = {"class_name": "GaussianDistribution", "init_std": init_std, "std_type": "scalar"}
    return {
        "latent_dim": sec.latent_dim,
        "encoder_hidden_dims": tuple(sec.encoder_hidden_dims),
        "hidden_dims": tuple(sec.decoder_hidden_dims),
        "sample_latent": sec.sample_latent,
        "distribution_cfg": gaussian,
    }


def fresh_student(sec: DaggerStageConfig, expert: dict) -> dict:
    """The policy-checkpoint header (`rl.checkpoint.build_actor` builds from it) of a round-0 student: the dagger
    params' sizes, the observations and actions of the experts (`expert`: one of their checkpoints) and their
    initial std."""
    kwargs = student_kwargs(sec, expert["model_kwargs"]["distribution_cfg"]["init_std"])
    return {
        "model_class": STUDENT_CLASS,
        "model_kwargs": kwargs,
        "obs_dims": expert["obs_dims"],
        "obs_groups": {"actor": ["reference", "proprio", "scan"]},  # the unified model splits them
        "num_actions": expert["num_actions"],
    }


def experts_std(experts: dict) -> torch.Tensor:
    """Per action, the mean over the experts of their learned action std (rsl_rl's scalar Gaussian `std_param`,
    clamped as it acts): the exploration noise the skills were trained to, where the student would keep the experts'
    *initial* std (nothing in Eq. 7 trains it) into PPO fine-tuning."""
    stds = [e.distribution.std_param.detach().clamp(*e.distribution.std_range) for e in experts.values()]
    return torch.stack(stds).mean(0)
