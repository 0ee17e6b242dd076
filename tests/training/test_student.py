"""DAgger's round-0 student: the dagger params' sizes on the experts' observations and actions, their initial
std; and the experts' learned std it may start from instead."""

from __future__ import annotations

from types import SimpleNamespace

import torch

from tests.coadapt.fake_env import human_checkpoint
from uniexo.policies.unified import UnifiedModel
from uniexo.rl.checkpoint import build_actor
from uniexo.sections.dagger import DaggerStageConfig
from uniexo.training.student import STUDENT_CLASS, experts_std, fresh_student, student_kwargs

SEC = DaggerStageConfig(latent_dim=3, encoder_hidden_dims=(8,), decoder_hidden_dims=(8, 8))


def test_a_fresh_student_has_the_dagger_sizes_and_the_experts_observations_and_actions():
    expert = {**human_checkpoint(num_actions=5), "model_kwargs": {"distribution_cfg": {"init_std": 0.4}}}
    header = fresh_student(SEC, expert)
    assert header == {
        "model_class": STUDENT_CLASS,
        "model_kwargs": student_kwargs(SEC, 0.4),
        "obs_dims": expert["obs_dims"],
        "obs_groups": {"actor": ["reference", "proprio", "scan"]},
        "num_actions": 5,
    }
    assert header["model_kwargs"]["hidden_dims"] == (8, 8) and header["model_kwargs"]["latent_dim"] == 3
    student = build_actor(header, "cpu")
    assert isinstance(student, UnifiedModel)
    assert torch.allclose(student.distribution.std_param, torch.full((5,), 0.4))


def test_experts_std_is_the_mean_of_their_clamped_learned_stds():
    def expert(std):
        return SimpleNamespace(distribution=SimpleNamespace(std_param=torch.tensor(std), std_range=(0.05, 1.0)))

    std = experts_std({0: expert([0.2, 2.0]), 3: expert([0.0, 0.4])})
    assert torch.allclose(std, torch.tensor([(0.2 + 0.05) / 2, (1.0 + 0.4) / 2]))
