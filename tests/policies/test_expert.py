"""The expert actor-critic: the paper's LayerNorm-SiLU MLP inside rsl_rl's MLPModel, float32 heads,
checkpoint round trip without an env."""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch import nn

from tests.rl.fake_env import SIZES, FakeVecEnv, tiny_config


def _obs(n=3):
    g = torch.Generator().manual_seed(0)
    return TensorDict({k: torch.randn(n, s, generator=g) for k, s in SIZES.items()}, batch_size=[n])


def test_paper_sizes_layernorm_and_silu():
    from uniexo.policies.expert import ExpertModel

    groups = {"actor": ["proprio", "reference", "scan"]}
    m = ExpertModel(
        _obs(), groups, "actor", 80, distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.3}
    )
    linears = [x for x in m.mlp if isinstance(x, nn.Linear)]
    assert [lin.out_features for lin in linears] == [2048, 1536, 1024, 1024, 512, 512, 80]
    assert linears[0].in_features == sum(SIZES.values())
    assert sum(isinstance(x, nn.LayerNorm) for x in m.mlp) == 6 and sum(isinstance(x, nn.SiLU) for x in m.mlp) == 6
    assert torch.allclose(m.distribution.std_param, torch.full((80,), 0.3))
    assert m.obs_normalization  # empirical normaliser, a buffer of the state dict
    assert "obs_normalizer._mean" in m.state_dict()


def test_output_is_float32_under_bf16_autocast():
    from uniexo.policies.expert import ExpertModel

    m = ExpertModel(_obs(), {"critic": ["proprio"]}, "critic", 1, hidden_dims=(8,))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert m.mlp[0](torch.randn(2, 6)).dtype == torch.bfloat16
        assert m(_obs()).dtype == torch.float32


def test_policy_checkpoint_round_trip_gives_the_same_actions(tmp_path):
    from uniexo.rl.checkpoint import load_actor, save_policy
    from uniexo.rl.trainer import PpoTrainer

    t = PpoTrainer(FakeVecEnv(), tiny_config(iterations=1), "cpu", seed=0, echo=lambda m: None)
    t.learn(1)
    path = save_policy(t, tmp_path / "model.pt", skill="walk")
    actor, state = load_actor(path)
    obs = t.env.get_observations()
    policy = t.alg.get_policy().eval()
    assert torch.equal(actor(obs), policy(obs)) and state["skill"] == "walk" and state["iteration"] == 1


def test_load_actor_refuses_other_files(tmp_path):
    import pytest

    from uniexo.errors import InputError
    from uniexo.rl.checkpoint import load_actor

    torch.save({"weights": 1}, tmp_path / "x.pt")
    with pytest.raises(InputError, match="not a uniexo policy checkpoint"):
        load_actor(tmp_path / "x.pt")
