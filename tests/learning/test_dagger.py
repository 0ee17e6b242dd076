"""Eq. 7's pieces: the latent prior KL against torch's closed form, the loss's two terms, the beta
schedule and each env labelled by its own skill's expert."""

from __future__ import annotations

import math

import pytest
import torch
from torch.distributions import Normal, kl_divergence

from tests.conftest import REPO
from uniexo.config import load_config


def test_latent_prior_kl_equals_torch_closed_form():
    from uniexo.learning.dagger import latent_prior_kl

    g = torch.Generator().manual_seed(0)
    mu, z_prev = torch.randn(5, 7, 32, generator=g), torch.randn(5, 7, 32, generator=g)
    std = torch.rand(5, 7, 32, generator=g) + 0.05
    for rho in (0.95, 0.5, 0.0):
        want = kl_divergence(Normal(mu, std), Normal(rho * z_prev, math.sqrt(1 - rho**2))).sum(-1)
        got = latent_prior_kl(mu, std, z_prev, rho)
        assert got.shape == (5, 7) and torch.allclose(got, want, atol=1e-5)
    at_prior = latent_prior_kl(0.95 * z_prev, torch.full_like(std, math.sqrt(1 - 0.95**2)), z_prev)
    assert torch.allclose(at_prior, torch.zeros(5, 7), atol=1e-5)
    with pytest.raises(ValueError, match="rho"):
        latent_prior_kl(mu, std, z_prev, rho=1.0)


def test_dagger_loss_is_summed_squared_error_plus_weighted_kl():
    from uniexo.learning.dagger import dagger_loss, latent_prior_kl

    student = torch.tensor([[1.0, 2.0], [0.0, 0.0]])
    teacher = torch.tensor([[0.0, 0.0], [1.0, 1.0]])  # squared norms 5 and 2: mean 3.5
    mu, std, z = torch.zeros(2, 3), torch.ones(2, 3), torch.ones(2, 3)
    loss = dagger_loss(student, teacher, mu, std, z, lambda_kl=0.5)
    kl = latent_prior_kl(mu, std, z).mean()
    assert loss.action.item() == pytest.approx(3.5)
    assert loss.kl.item() == pytest.approx(kl.item()) and loss.kl.item() > 0
    assert loss.total.item() == pytest.approx(3.5 + 0.5 * kl.item())
    assert dagger_loss(student, teacher, mu, std, z).total.item() == pytest.approx(3.5 + 0.001 * kl.item())
    with pytest.raises(ValueError, match="teacher"):
        dagger_loss(student, teacher[:1], mu, std, z)


def test_beta_is_the_rounds_entry_of_the_params_schedule():
    from uniexo.learning.dagger import beta, expert_acts
    from uniexo.sections.dagger import DAGGER_STAGE_ROUNDS

    schedule = load_config(REPO / "params.yaml", sections=("dagger",)).dagger.beta
    assert len(schedule) == DAGGER_STAGE_ROUNDS  # one per stage dagger@r
    assert [beta((0.9, 0.5, 0.25), r) for r in range(3)] == [0.9, 0.5, 0.25]
    for outside in (-1, len(schedule)):
        with pytest.raises(ValueError, match="one beta per round"):
            beta(schedule, outside)
    assert expert_acts(beta((1.0, 0.0), 0), 6).all() and not expert_acts(beta((1.0, 0.0), 1), 6).any()
    half = expert_acts(0.5, 4000, generator=torch.Generator().manual_seed(0))
    assert 0.45 < half.float().mean().item() < 0.55


def test_each_env_is_labelled_by_its_own_skills_expert():
    from tensordict import TensorDict

    from uniexo.learning.dagger import route_teacher_actions

    skill = torch.tensor([2, 0, 1, 3, 0, 2, 2, 1])
    obs = TensorDict({"reference": torch.arange(8.0)[:, None].repeat(1, 4)}, batch_size=[8])
    seen = {}

    def expert(k):
        def act(o):
            seen[k] = o["reference"][:, 0].tolist()
            return torch.full((o.batch_size[0], 3), 10.0 * k + 1)

        return act

    labels = route_teacher_actions(skill, obs, {k: expert(k) for k in range(4)})
    assert labels.shape == (8, 3)
    assert torch.equal(labels, (10.0 * skill + 1)[:, None].expand(8, 3))
    assert {k: sorted(v) for k, v in seen.items()} == {0: [1, 4], 1: [2, 7], 2: [0, 5, 6], 3: [3]}

    plain = route_teacher_actions(
        skill, {"x": torch.arange(8.0)[:, None]}, {k: lambda o, k=k: o["x"] * k for k in range(4)}
    )
    assert torch.equal(plain[:, 0], torch.arange(8.0) * skill)
    with pytest.raises(ValueError, match=r"skill ids \[3\] have no expert"):
        route_teacher_actions(skill, obs, {k: expert(k) for k in range(3)})
