"""Fine-tuning's PPO start: the student replayed exactly by PPO's update (importance ratio 1 at the first
mini-batch) and, at the smoke profile's sizes, a surrogate loss of order 1."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import torch

from tests.coadapt.fake_env import human_checkpoint
from tests.rl.fake_env import FakeVecEnv, tiny_config

ROOT = Path(__file__).resolve().parents[2]


ACTIONS = 80  # the 80 excitations: replay errors add up over the summed log-density


def _student() -> dict:
    """A DAgger student as `dagger` writes it: sampled latent, a normaliser that has seen a few samples."""
    ckpt = human_checkpoint(num_actions=ACTIONS)
    return {**ckpt, "model_kwargs": {**ckpt["model_kwargs"], "sample_latent": True}}


def _trainer(start: dict, cfg, num_envs: int = 4):
    from uniexo.rl.trainer import PpoTrainer

    env = FakeVecEnv(num_envs=num_envs, num_actions=ACTIONS, seed=2, horizon=3)  # dones inside every rollout
    return PpoTrainer(env, cfg, "cpu", seed=5, echo=lambda m: None, actor=start)


def test_ppo_start_replays_the_rollout_exactly():
    from uniexo.pipeline.finetune import ppo_start

    start = ppo_start(_student())
    t = _trainer(start, tiny_config(iterations=3))
    t.learn()
    assert [m["replay_log_ratio"] for m in t.history] == pytest.approx([0.0] * 3, abs=1e-5)
    assert torch.equal(t.alg.actor.obs_normalizer._mean, start["actor_state_dict"]["obs_normalizer._mean"])
    # a learning normaliser replays exactly too, since the trainer defers its updates to after each update
    # (`rl.trainer.DeferredNormalization`); rsl_rl's own per-step update, restored, moves the ratio
    learning = {**start, "model_kwargs": {**start["model_kwargs"], "freeze_obs_normalization": False}}
    deferred = _trainer(learning, tiny_config(iterations=1))
    deferred.learn()
    assert deferred.history[0]["replay_log_ratio"] == pytest.approx(0.0, abs=1e-5)
    moved = _trainer(learning, tiny_config(iterations=1))
    moved.alg.actor.update_normalization = moved.normalization.updates[0]
    moved.learn()
    assert moved.history[0]["replay_log_ratio"] > 1e-2


def test_smoke_sizes_give_an_order_one_surrogate():
    """2 envs x 8 steps: rsl_rl's ratio squeezes a 1-env recurrent mini-batch into a [T, T] matrix (1e3-1e9)."""
    from uniexo.config import load_config
    from uniexo.pipeline.finetune import ppo_start

    cfg = load_config(ROOT / "params.yaml", overrides={"profile": "smoke"})
    sec = replace(cfg.finetune, iterations=2, critic_warmup_iterations=0)
    t = _trainer(ppo_start(_student()), sec, num_envs=cfg.env.num_envs)
    t.learn()
    for m in t.history:
        assert abs(m["loss/surrogate"]) < 2.0 and m["replay_log_ratio"] < 1e-5
