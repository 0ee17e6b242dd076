"""The PPO loop: exact resume, device-side episode statistics, checkpoints, progress and metrics."""

from __future__ import annotations

import math

import pytest
import torch

from tests.rl.fake_env import FakeVecEnv, tiny_config


def _params(trainer) -> torch.Tensor:
    return torch.cat(
        [p.detach().flatten() for p in (*trainer.alg.actor.parameters(), *trainer.alg.critic.parameters())]
    )


def _buffers(trainer) -> torch.Tensor:
    return torch.cat([b.float().flatten() for b in trainer.alg.actor.buffers()])


def test_resume_continues_bit_for_bit(tmp_path):
    """4 iterations in one go == 2 iterations, a checkpoint, a new process state, 2 more (same seed)."""
    from uniexo.rl.trainer import PpoTrainer

    straight = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    straight.learn(4)

    first = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    first.learn(2, checkpoint_dir=tmp_path)
    assert (tmp_path / "last.pt").exists() and first.iteration == 2
    torch.manual_seed(999)  # whatever happens between the runs must not matter
    resumed = PpoTrainer(FakeVecEnv(seed=11), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    resumed.load(tmp_path / "last.pt")
    assert resumed.iteration == 2 and resumed.alg.learning_rate == first.alg.learning_rate
    resumed.learn(4)

    assert torch.equal(_params(straight), _params(resumed))
    assert torch.equal(_buffers(straight), _buffers(resumed))  # observation normaliser (mean, var, count)
    opt_a, opt_b = straight.alg.optimizer.state_dict()["state"], resumed.alg.optimizer.state_dict()["state"]
    assert all(torch.equal(opt_a[k]["exp_avg"], opt_b[k]["exp_avg"]) for k in opt_a)
    assert [h["mean_reward"] for h in straight.history] == pytest.approx(
        [h["mean_reward"] for h in resumed.history], nan_ok=True
    )
    # and training moved the weights at all (the comparison is not between two untouched nets)
    fresh = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    assert not torch.equal(_params(fresh), _params(straight))


def test_fresh_process_without_resume_differs_from_resumed(tmp_path):
    """The check above can fail: continuing without the saved env/RNG state gives other weights."""
    from uniexo.rl.trainer import PpoTrainer

    straight = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    straight.learn(4)
    first = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    first.learn(2, checkpoint_dir=tmp_path)
    state = torch.load(tmp_path / "last.pt", weights_only=True)
    partial = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    partial.alg.load(state["alg"], None, strict=True)  # models and optimiser only
    partial.iteration = 2
    partial.learn(4)
    assert not torch.equal(_params(straight), _params(partial))


def test_progress_line_and_metrics_per_iteration(tmp_path):
    from uniexo.rl.trainer import PpoTrainer

    lines, logged = [], []
    t = PpoTrainer(
        FakeVecEnv(),
        tiny_config(iterations=3),
        "cpu",
        seed=0,
        name="train_expert@walk",
        echo=lines.append,
        log_metrics=lambda m, it: logged.append((it, m)),
    )
    t.learn(checkpoint_dir=tmp_path)
    assert len(lines) == 3 and lines[-1].startswith("[train_expert@walk] it 3/3 |")
    assert all(k in lines[0] for k in ("steps/s", "reward", "ep len", "ETA"))
    assert [it for it, _ in logged] == [1, 2, 3]
    m = logged[-1][1]
    for key in (
        "mean_reward",
        "mean_episode_length",
        "termination_rate",
        "loss/surrogate",
        "loss/value",
        "learning_rate",
        "steps_per_s",
        "metric",
        "action_std",
        "kl",
    ):
        assert key in m and math.isfinite(m[key]), key
    assert m["kl"] > 0.0  # the update moved the policy (the mean KL rsl_rl adapts the learning rate to)
    assert m["mean_episode_length"] == 5.0 and m["termination_rate"] == 0.0  # fake env: time-outs every 5 steps
    assert (tmp_path / "last.pt").exists()  # written at the end (3 is not a multiple of save_interval 2)


def test_progress_line_never_prints_nan_before_an_episode_ends():
    from uniexo.rl.trainer import PpoTrainer

    lines = []
    t = PpoTrainer(FakeVecEnv(horizon=1000), tiny_config(iterations=2), "cpu", seed=0, echo=lines.append)
    t.learn()
    assert math.isnan(t.history[-1]["mean_reward"])  # the metric stays NaN (MLflow skips it) ...
    assert all("no episode finished yet" in line and "nan" not in line for line in lines)  # ... the line says so


def test_episode_progress_is_a_running_mean_over_the_episodes_that_ended():
    from uniexo.rl.trainer import episode_progress

    nothing = {"episodes": 0.0, "mean_reward": math.nan, "mean_episode_length": math.nan, "termination_rate": math.nan}
    first = {"episodes": 1.0, "mean_reward": 1.0, "mean_episode_length": 10.0, "termination_rate": 1.0}
    later = {"episodes": 3.0, "mean_reward": 2.0, "mean_episode_length": 30.0, "termination_rate": 0.0}
    assert episode_progress([nothing]) == "no episode finished yet"
    assert episode_progress([first, nothing, later]) == "reward 1.750 | ep len 25.0 | term 0.25 (4 ep)"
    assert episode_progress([first, nothing, later], window=3) == "reward 2.000 | ep len 30.0 | term 0.00 (3 ep)"


def test_episode_stats_count_only_finished_episodes():
    from uniexo.rl.trainer import EpisodeStats

    s = EpisodeStats(3, "cpu")
    s.add(torch.tensor([1.0, 2.0, 3.0]), torch.tensor([0, 1, 0]), {"time_outs": torch.tensor([False, True, False])})
    s.add(torch.tensor([1.0, 2.0, 3.0]), torch.tensor([1, 0, 0]), {"time_outs": torch.tensor([False, False, False])})
    out = s.summary()
    assert out["episodes"] == 2 and out["mean_reward"] == pytest.approx((2.0 + 2.0) / 2)
    assert out["mean_episode_length"] == pytest.approx(1.5) and out["termination_rate"] == pytest.approx(0.5)
    assert s.ret.tolist() == [0.0, 2.0, 6.0]  # env 2 still running


def test_bf16_precision_keeps_distribution_float32():
    from uniexo.rl.trainer import PpoTrainer

    cfg = tiny_config(iterations=1)
    cfg.precision = "bf16"
    t = PpoTrainer(FakeVecEnv(), cfg, "cpu", seed=0, echo=lambda m: None)
    with t.autocast():
        a = t.alg.act(t.env.get_observations())
    assert a.dtype == torch.float32 and t.alg.transition.actions_log_prob.dtype == torch.float32
    t.learn(1)
    assert math.isfinite(t.history[-1]["loss/surrogate"])


def test_actor_from_a_policy_checkpoint_and_critic_warmup(tmp_path):
    """Fine-tuning starts from a saved actor; during the warm-up only the critic learns, and the adaptive
    learning rate holds still (a frozen actor's KL is 0)."""
    from uniexo.rl.checkpoint import save_policy
    from uniexo.rl.trainer import PpoTrainer

    teacher = PpoTrainer(FakeVecEnv(seed=1), tiny_config(iterations=1), "cpu", seed=0, echo=lambda m: None)
    teacher.learn(1)
    state = torch.load(save_policy(teacher, tmp_path / "start.pt"), weights_only=True)
    t = PpoTrainer(
        FakeVecEnv(seed=2),
        tiny_config(iterations=3),
        "cpu",
        seed=4,
        echo=lambda m: None,
        actor=state,
        critic_warmup_iterations=2,
    )
    start_actor = torch.cat([p.detach().flatten().clone() for p in t.alg.actor.parameters()])
    assert torch.equal(start_actor, torch.cat([p.detach().flatten() for p in teacher.alg.actor.parameters()]))
    critic0 = torch.cat([p.detach().flatten().clone() for p in t.alg.critic.parameters()])
    lr0 = t.alg.learning_rate
    t.learn(2)
    assert torch.equal(torch.cat([p.detach().flatten() for p in t.alg.actor.parameters()]), start_actor)
    assert not torch.equal(torch.cat([p.detach().flatten() for p in t.alg.critic.parameters()]), critic0)
    assert t.alg.learning_rate == lr0 and t.alg.schedule == "adaptive"
    assert all(p.requires_grad for p in t.alg.actor.parameters())
    t.learn(3)  # after the warm-up the actor learns too
    assert not torch.equal(torch.cat([p.detach().flatten() for p in t.alg.actor.parameters()]), start_actor)


def test_replay_meter_sees_what_moves_the_first_ratio():
    """ReplayMeter: 0 where the update replays the rollout exactly, with or without the observation normalisers
    (they learn between iterations, `DeferredNormalization`); a normaliser learning during the rollout (rsl_rl's
    per-step update, restored here) moves PPO's importance ratio before any gradient step."""
    from dataclasses import replace

    from uniexo.rl.trainer import PpoTrainer

    for normalised in (False, True):
        cfg = tiny_config(iterations=2)
        cfg = replace(cfg, actor=replace(cfg.actor, obs_normalization=normalised))
        t = PpoTrainer(FakeVecEnv(), cfg, "cpu", seed=0, echo=lambda m: None)
        t.learn()
        assert [m["replay_log_ratio"] for m in t.history] == [0.0, 0.0]
        if normalised:  # the warm-up's rollout and the two iterations' rollouts, 6 steps x 4 envs each
            assert t.normalizer_warmed and int(t.alg.actor.obs_normalizer.count) == 3 * 6 * 4
    t = PpoTrainer(FakeVecEnv(), tiny_config(iterations=2), "cpu", seed=0, echo=lambda m: None)
    per_step = t.normalization.updates[0]  # rsl_rl's own update_normalization, as it was before the fix
    t.alg.actor.update_normalization = per_step
    t.learn()
    assert all(m["replay_log_ratio"] > 1e-3 for m in t.history)


def test_first_update_of_an_unchanged_policy_has_no_kl_and_the_rate_stays_off_its_floor():
    """The learning-rate collapse: with rsl_rl's normaliser learning during the rollout from mean 0 / std 1, the
    first update's KL is far above the target before any step, and the adaptive schedule falls to its 1e-5 floor.
    With the normalisers deferred, a zero learning-rate update (the policy cannot move) measures a KL of 0."""
    from dataclasses import replace

    from uniexo.rl.trainer import PpoTrainer

    def trainer(lr: float, env_scale: float = 50.0):
        cfg = tiny_config(iterations=3)
        cfg = replace(cfg, ppo=replace(cfg.ppo, learning_rate=lr, schedule="adaptive", desired_kl=0.01))
        env = FakeVecEnv(seed=5)
        for v in env.state.values():  # raw observations far from mean 0 / std 1 (forces in N)
            v.mul_(env_scale).add_(env_scale)
        t = PpoTrainer(env, cfg, "cpu", seed=0, echo=lambda m: None)
        return t

    frozen = trainer(lr=1e-12)
    frozen.learn(1)
    assert frozen.history[0]["kl"] == pytest.approx(0.0, abs=1e-9)
    learning = trainer(lr=1e-3)
    learning.learn(3)
    assert min(m["learning_rate"] for m in learning.history) > 1e-5
    # the same run with rsl_rl's per-step normaliser learning (the old behaviour) collapses: the check can fail
    old = trainer(lr=1e-3)
    old.normalizer_warmed = True  # no warm-up, as before
    old.alg.actor.update_normalization = old.normalization.updates[0]
    old.learn(3)
    assert old.history[0]["kl"] > 0.02 and old.history[-1]["learning_rate"] < learning.history[-1]["learning_rate"]


def test_one_env_mini_batches_of_a_recurrent_actor_are_an_error():
    """rsl_rl squeezes a 1-env recurrent mini-batch's [T, 1, 1] log-probabilities to [T]: a [T, T] ratio."""
    from tests.coadapt.fake_env import human_checkpoint
    from uniexo.errors import InputError
    from uniexo.rl.trainer import PpoTrainer

    with pytest.raises(InputError, match=r"ppo.num_mini_batches.*1 envs .*per mini-batch"):
        PpoTrainer(
            FakeVecEnv(num_envs=2, num_actions=4),
            tiny_config(),
            "cpu",
            echo=lambda m: None,
            actor=human_checkpoint(),
            name="finetune",
        )
    PpoTrainer(
        FakeVecEnv(num_envs=4, num_actions=4), tiny_config(), "cpu", echo=lambda m: None, actor=human_checkpoint()
    )


def test_compiled_networks_train_as_eager_and_keep_checkpoint_keys(tmp_path):
    """`compile`: the same seed gives the same weights as eager (to float tolerance: fused kernels round
    differently), the layer stacks are compiled, and the checkpoint loads into an eager trainer."""
    from uniexo.rl.trainer import PpoTrainer

    eager = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    eager.learn(2)
    cfg = tiny_config()
    cfg.compile = True
    compiled = PpoTrainer(FakeVecEnv(seed=3), cfg, "cpu", seed=7, echo=lambda m: None)
    assert compiled.alg.actor.mlp._compiled_call_impl is not None  # nn.Module.compile, in place
    compiled.learn(2)
    assert torch.allclose(_params(eager), _params(compiled), atol=1e-4)
    compiled.save(tmp_path / "c.pt")
    again = PpoTrainer(FakeVecEnv(seed=3), tiny_config(), "cpu", seed=7, echo=lambda m: None)
    again.load(tmp_path / "c.pt")  # same keys: no `_orig_mod.` prefix
    assert torch.equal(_params(again), _params(compiled))
