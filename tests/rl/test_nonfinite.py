"""A NaN in training stops the stage with an error naming the stage, the iteration and the tensor, before any write."""

from __future__ import annotations

import pytest
import torch

from tests.rl.fake_env import FakeVecEnv, tiny_config
from uniexo.errors import NonFiniteError, check_finite


class PoisonedEnv(FakeVecEnv):
    """Turns its reward (or observation) to NaN from step `at` on."""

    def __init__(self, what: str, at: int = 8 + 6):  # 8 steps after the normaliser warm-up's rollout (6 steps)
        super().__init__(seed=3)
        self.what, self.at, self.steps = what, at, 0

    def step(self, actions):
        obs, rew, dones, extras = super().step(actions)
        self.steps += 1
        if self.steps >= self.at:
            if self.what == "reward":
                rew = torch.full_like(rew, float("nan"))
            else:
                obs["proprio"][0, 0] = float("nan")
        return obs, rew, dones, extras


@pytest.mark.parametrize("what, tensor", [("reward", "rewards"), ("observation", "observations")])
def test_a_nan_in_the_rollout_names_stage_iteration_and_tensor(tmp_path, what, tensor):
    from uniexo.rl.trainer import PpoTrainer

    trainer = PpoTrainer(
        PoisonedEnv(what), tiny_config(iterations=6), "cpu", seed=0, name="train_expert@walk", echo=lambda m: None
    )
    with pytest.raises(NonFiniteError, match=rf"train_expert@walk: iteration 2 .*{tensor} is not finite"):
        trainer.learn(checkpoint_dir=tmp_path)
    assert trainer.iteration == 1 and not (tmp_path / "last.pt").exists()  # save_interval 2: nothing was written


def test_a_nan_in_the_normaliser_warm_up_is_caught_there(tmp_path):
    from uniexo.rl.trainer import PpoTrainer

    trainer = PpoTrainer(
        PoisonedEnv("observation", at=3), tiny_config(iterations=6), "cpu", seed=0, name="s", echo=lambda m: None
    )
    with pytest.raises(NonFiniteError, match=r"s: observation-normaliser warm-up: normalizers is not finite"):
        trainer.learn(checkpoint_dir=tmp_path)
    assert trainer.iteration == 0 and not (tmp_path / "last.pt").exists()


def test_an_absurd_learning_rate_is_caught_at_the_update(tmp_path):
    from uniexo.rl.trainer import PpoTrainer

    trainer = PpoTrainer(
        FakeVecEnv(seed=3), tiny_config(iterations=4), "cpu", seed=0, name="finetune", echo=lambda m: None
    )
    with torch.no_grad():
        next(trainer.alg.actor.parameters()).fill_(float("inf"))
    with pytest.raises(NonFiniteError, match=r"finetune: iteration 1"):
        trainer.learn(checkpoint_dir=tmp_path)
    assert not (tmp_path / "last.pt").exists()


def test_check_finite_takes_floats_tensors_and_parameters():
    check_finite("s", "step 1", a=1.0, b=torch.ones(3), c=torch.nn.Linear(2, 2).parameters())
    with pytest.raises(NonFiniteError, match=r"s: step 1: b is not finite \(1 of 3"):
        check_finite("s", "step 1", a=1.0, b=torch.tensor([1.0, float("nan"), 2.0]))
    with pytest.raises(NonFiniteError, match="loss is not finite"):
        check_finite("s", "epoch 0", loss=float("inf"))
