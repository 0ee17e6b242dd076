"""Co-adaptation through the shared PPO loop: exact resume of both actors and the critic, the update's exact replay
of the joint distribution (ratio 1 at the first mini-batch; an order-one surrogate at the smoke sizes), the stage's
per-iteration summary (eta+, exo and human rewards), and the outputs each consumer loads."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from tests.coadapt.fake_env import FakeCoadaptEnv, human_checkpoint, predictor, tiny_config


def _trainer(seed_env=3, warmup=1):
    from uniexo.coadapt.actor import joint_start
    from uniexo.rl.trainer import PpoTrainer

    start = joint_start(human_checkpoint(), predictor(), 0.2)
    return PpoTrainer(
        FakeCoadaptEnv(seed=seed_env),
        tiny_config(4),
        "cpu",
        seed=7,
        echo=lambda m: None,
        actor=start,
        critic_warmup_iterations=warmup,
    )


def _real_sized(cfg, num_envs: int = 4, warmup: int = 0):
    """The joint actor with the human's 80 excitations (replay errors add up over its summed log-density)."""
    from uniexo.coadapt.actor import joint_start
    from uniexo.rl.trainer import PpoTrainer

    start = joint_start(human_checkpoint(num_actions=80), predictor(), 0.2)
    env = FakeCoadaptEnv(num_envs=num_envs, seed=3, horizon=3, num_human_actions=80)  # dones inside each rollout
    return PpoTrainer(env, cfg, "cpu", seed=7, echo=lambda m: None, actor=start, critic_warmup_iterations=warmup)


def _params(t) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in (*t.alg.actor.parameters(), *t.alg.critic.parameters())])


def test_resume_continues_both_actors_bit_for_bit(tmp_path):
    straight = _trainer()
    straight.learn(4)
    first = _trainer()
    first.learn(2, checkpoint_dir=tmp_path)
    resumed = _trainer(seed_env=11)
    resumed.load(tmp_path / "last.pt")
    assert resumed.iteration == 2
    resumed.learn(4)
    assert torch.equal(_params(straight), _params(resumed))
    assert torch.equal(straight.alg.actor.get_hidden_state(), resumed.alg.actor.get_hidden_state())  # the latent
    assert not torch.equal(_params(_trainer()), _params(straight))


@pytest.mark.parametrize("warmup", [0, 1])
def test_first_mini_batch_replays_the_joint_distribution_exactly(warmup):
    """Importance ratio pi/pi_old = 1 before the update's first step: the human's saved latents and its normaliser
    (frozen: rsl_rl's would learn during the rollout), the exo's window, both heads' std."""
    t = _real_sized(tiny_config(3), warmup=warmup)
    normaliser = t.alg.actor.human.obs_normalizer._mean.clone()
    t.learn()
    assert [m["replay_log_ratio"] for m in t.history] == pytest.approx([0.0] * 3, abs=1e-5)
    assert torch.equal(t.alg.actor.human.obs_normalizer._mean, normaliser)
    assert not torch.equal(_params(t)[:10], _params(_real_sized(tiny_config(3)))[:10])  # the actors did learn


def test_smoke_sizes_give_an_order_one_surrogate():
    """The smoke profile's 2 envs x 8 steps: one env per recurrent mini-batch made rsl_rl's ratio a [T, T] matrix."""
    from uniexo.config import load_config

    cfg = load_config(Path(__file__).resolve().parents[2] / "params.yaml", overrides={"profile": "smoke"})
    sec = replace(cfg.coadapt, iterations=2, critic_warmup_iterations=0)
    t = _real_sized(sec, num_envs=sec.num_envs)
    t.learn()
    for m in t.history:
        assert abs(m["loss/surrogate"]) < 2.0 and m["replay_log_ratio"] < 1e-5


def test_iteration_summary_splits_the_reward_and_takes_eta_plus():
    from uniexo.pipeline.coadapt import iteration_summary

    m = {
        "reward/body_position": 0.4,
        "reward/upright": 0.1,
        "reward/exo_power": 0.05,
        "reward/exo_offload": 2.0,
        "reward/exo_smoothness": -0.01,
        "exo/positive_work_j": 0.3,
        "exo/absolute_work_j": 0.4,
        "mean_reward": 9.0,
    }
    s = iteration_summary(m)
    assert s["mean_human_reward"] == pytest.approx(0.5) and s["mean_exo_reward"] == pytest.approx(2.04)
    assert s["eta_plus"] == pytest.approx(0.75)
    assert math.isnan(iteration_summary({})["eta_plus"])


def test_outputs_load_as_their_consumers_load_them(tmp_path):
    from uniexo.coadapt.export import CRITIC_FORMAT, save_outputs
    from uniexo.policies.exo_controller import Checkpoint, load_checkpoint
    from uniexo.rl.checkpoint import load_actor

    t = _trainer(warmup=0)
    t.learn(1)
    p = predictor()
    save_outputs(tmp_path / "coadapt", t, human_checkpoint(), Checkpoint(p, p.cfg, {"seed": 0}), tau_max=12.0)
    human, state = load_actor(tmp_path / "coadapt" / "human.pt")
    obs = FakeCoadaptEnv().get_observations()
    t.alg.actor.eval()
    t.alg.actor.reset()
    assert torch.equal(human(obs), t.alg.actor(obs)[:, :4]) and state["iteration"] == 1
    exo = load_checkpoint(tmp_path / "coadapt" / "exo.pt")
    assert exo.config.tau_max == 12.0 and exo.meta["predictor_meta"] == {"seed": 0}
    assert torch.equal(exo.model(obs["exo"].reshape(4, 2, -1)), t.alg.actor(obs)[:, 4:])
    assert not torch.equal(exo.model.mlp[0].weight, p.mlp[0].weight)  # trained away from the predictor
    critic = torch.load(tmp_path / "coadapt" / "critic.pt", weights_only=True)
    assert critic["format"] == CRITIC_FORMAT and critic["obs_groups"][-2:] == ["exo", "exo_state"]
