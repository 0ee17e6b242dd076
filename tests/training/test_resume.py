"""A training stage's resume: the run's identity is its name, its params section, the env params, the seed, its
inputs and the training code (`rl.resume` checks it)."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.rl.fake_env import FakeVecEnv, tiny_config
from uniexo.errors import InputError
from uniexo.rl.trainer import PpoTrainer
from uniexo.sections.env import EnvConfig
from uniexo.training.resume import resume_or_start

ENV = EnvConfig(num_envs=4, device="cpu")


def _trainer(cfg):
    return PpoTrainer(FakeVecEnv(seed=3), cfg, "cpu", seed=7, echo=lambda m: None)


@pytest.fixture
def finished(tmp_path):
    """A run of stage `train_expert@walk` that saved its state; (state dir, input file, the trainer)."""
    data = tmp_path / "train.parquet"
    data.write_bytes(b"clips v1")
    trainer = _trainer(tiny_config())
    state = resume_or_start(trainer, tmp_path / "state", "train_expert@walk", tiny_config(), ENV, 0, [data], print)
    assert state == tmp_path / "state"
    trainer.learn(2, checkpoint_dir=state)
    return state, data, trainer


def test_the_same_run_resumes(finished):
    state, data, first = finished
    cfg = dataclasses.replace(tiny_config(), resume=True)
    again, lines = _trainer(cfg), []
    resume_or_start(again, state, "train_expert@walk", cfg, ENV, 0, [data], lines.append)
    assert again.iteration == first.iteration == 2 and "resumed from" in lines[0]
    assert all(torch.equal(a, b) for a, b in zip(again.alg.actor.parameters(), first.alg.actor.parameters()))


@pytest.mark.parametrize(
    "run, env, seed, difference",
    [
        ("train_expert@run", ENV, 0, r"stage: 'train_expert@walk' -> 'train_expert@run'"),
        ("train_expert@walk", dataclasses.replace(ENV, num_envs=8), 0, r"env\.num_envs: 4 -> 8"),
        ("train_expert@walk", ENV, 1, r"seed: 0 -> 1"),
    ],
)
def test_another_stage_env_or_seed_is_another_run(finished, run, env, seed, difference):
    state, data, _ = finished
    cfg = dataclasses.replace(tiny_config(), resume=True)
    with pytest.raises(InputError, match=difference):
        resume_or_start(_trainer(cfg), state, run, cfg, env, seed, [data], print)


def test_a_fresh_run_deletes_the_old_state(finished):
    state, data, _ = finished
    resume_or_start(_trainer(tiny_config()), state, "train_expert@walk", tiny_config(), ENV, 0, [data], print)
    assert not (state / "last.pt").exists()
