"""The joint actor of multi-agent PPO: the log-probability, entropy and KL are the two actors' sums, the
start reproduces the fine-tuned human policy and the Stage-1 predictor exactly, rsl_rl's recurrent
storage replays both actors exactly, and one PPO update with the shared critic trains both."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch.distributions import Normal

from tests.coadapt.fake_env import EXO_CFG, HUMAN_GROUPS, SIZES, FakeCoadaptEnv, human_checkpoint, predictor


def _obs(n=5, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict({k: torch.randn(n, s, generator=g) for k, s in SIZES.items()}, batch_size=[n])


def _actor(std=0.2):
    from uniexo.coadapt.actor import CoadaptActor, joint_start

    start = joint_start(human_checkpoint(), predictor(), std)
    actor = CoadaptActor(_obs(), start["obs_groups"], "actor", start["num_actions"], **start["model_kwargs"])
    actor.load_state_dict(start["actor_state_dict"])
    return actor, start


def test_joint_log_prob_entropy_and_kl_are_the_sums_of_the_two_actors():
    actor, _ = _actor()
    obs = _obs()
    a = actor(obs, stochastic_output=True)
    assert a.shape == (5, 4 + 2)
    human_lp = actor.human.get_output_log_prob(a[:, :4])
    mean_e = actor.exo.mean(obs)
    exo_lp = Normal(mean_e, 0.2).log_prob(a[:, 4:]).sum(-1)  # one std for both legs
    torch.testing.assert_close(actor.get_output_log_prob(a), human_lp + exo_lp)
    torch.testing.assert_close(actor.output_entropy, actor.human.output_entropy + Normal(mean_e, 0.2).entropy().sum(-1))
    old = tuple(p.detach().clone() for p in actor.output_distribution_params)
    assert len(old) == 4 and old[2].shape == (5, 2) and torch.allclose(old[3], torch.full((5, 2), 0.2))
    new = (old[0] + 0.1, old[1] * 1.1, old[2] - 0.05, old[3] * 0.9)
    kl_h = torch.distributions.kl_divergence(Normal(old[0], old[1]), Normal(new[0], new[1])).sum(-1)
    kl_e = torch.distributions.kl_divergence(Normal(old[2], old[3]), Normal(new[2], new[3])).sum(-1)
    torch.testing.assert_close(actor.get_kl_divergence(old, new), kl_h + kl_e)


def test_start_reproduces_the_predictor_and_the_fine_tuned_policy():
    from uniexo.rl.checkpoint import build_actor

    actor, start = _actor()
    actor.eval()
    obs = _obs(seed=3)
    out = actor(obs)
    p = predictor()
    windows = obs["exo"].reshape(5, 2, EXO_CFG.input_dim)
    assert torch.equal(out[:, 4:], p(windows))  # the exo actor's mean is the predictor's M̂, both legs
    ckpt = human_checkpoint()
    human = build_actor(ckpt)
    human.load_state_dict(ckpt["actor_state_dict"])
    human.eval()
    assert torch.equal(out[:, :4], human(obs))
    assert start["obs_groups"]["actor"] == [*HUMAN_GROUPS, "exo"] and actor.is_recurrent


def test_recurrent_storage_replays_both_actors_exactly():
    """rsl_rl's storage pads trajectories for the recurrent human; the exo actor unpads its windows: at the first
    mini-batch of an update the replayed joint log-probabilities equal the stored ones (ratio 1)."""
    from rsl_rl.storage import RolloutStorage

    actor, _ = _actor()
    actor.train()
    n, steps = 4, 6
    first = _obs(n)
    storage = RolloutStorage("rl", n, steps, first, [6])
    tr = RolloutStorage.Transition()
    obs = first
    for t in range(steps):
        tr.hidden_states = (actor.get_hidden_state(), None)
        tr.actions = actor(obs, stochastic_output=True).detach()
        tr.actions_log_prob = actor.get_output_log_prob(tr.actions).detach()
        tr.distribution_params = tuple(p.detach() for p in actor.output_distribution_params)
        tr.values, tr.rewards = torch.zeros(n, 1), torch.zeros(n)
        tr.observations = obs
        tr.dones = torch.tensor([t == 2, False, t == 4, False])
        storage.add_transition(tr)
        tr.clear()
        actor.reset(storage.dones[t, :, 0])
        obs = _obs(n, seed=t + 1)
    for batch in storage.recurrent_mini_batch_generator(2, 1):
        actor(batch.observations, masks=batch.masks, hidden_state=batch.hidden_states[0], stochastic_output=True)
        torch.testing.assert_close(actor.get_output_log_prob(batch.actions), batch.old_actions_log_prob[..., 0])


@pytest.mark.parametrize("warmup", [0, 1])
def test_one_ppo_update_trains_both_actors_and_the_shared_critic(warmup):
    from tests.coadapt.fake_env import tiny_config
    from uniexo.coadapt.actor import joint_start
    from uniexo.rl.trainer import PpoTrainer

    start = joint_start(human_checkpoint(), predictor(), 0.2)
    trainer = PpoTrainer(
        FakeCoadaptEnv(seed=1),
        tiny_config(),
        "cpu",
        seed=0,
        echo=lambda m: None,
        actor=start,
        critic_warmup_iterations=warmup,
    )
    assert trainer.train_cfg["obs_groups"]["critic"] == ["proprio", "reference", "scan", "exo", "exo_state"]
    exo0 = [p.detach().clone() for p in trainer.alg.actor.exo.parameters()]
    human0 = [p.detach().clone() for p in trainer.alg.actor.human.parameters()]
    critic0 = [p.detach().clone() for p in trainer.alg.critic.parameters()]
    trainer.learn(1)
    changed = lambda before, net: any(not torch.equal(a, b) for a, b in zip(before, net.parameters()))  # noqa: E731
    assert changed(critic0, trainer.alg.critic)
    frozen = bool(warmup)  # a critic warm-up iteration leaves both actors as they started
    assert changed(exo0, trainer.alg.actor.exo) != frozen and changed(human0, trainer.alg.actor.human) != frozen
    assert trainer.history[-1]["action_std"] > 0
