"""A DAgger round's rollouts on a physics-free env: every state labelled by its own skill's expert, the acting
policy's error to the labels, the skills' sequences merged in order."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import torch

from uniexo.sections.env import EnvConfig
from uniexo.training import dagger as dagger_module
from uniexo.training.dagger import action_error, collect, collect_round, merge

ACTIONS = 3
SIZES = {"proprio": 2, "reference": 4, "scan": 1}


class FakeImitationEnv:
    """What `collect` uses of the imitation env: a skill id per env (the motion command), observations that count
    the steps, every episode truncated after `horizon` steps; the actions it was stepped with are kept."""

    def __init__(self, skills: list[int], horizon: int = 2):
        self.num_envs, self.device, self.horizon = len(skills), "cpu", horizon
        motion = SimpleNamespace(skill_id=torch.tensor(skills))
        self.command_manager = SimpleNamespace(get_term=lambda name: {"motion": motion}[name])
        self.t, self.actions, self.closed = 0, [], False

    def _obs(self) -> dict:
        return {g: torch.full((self.num_envs, n), float(self.t)) for g, n in SIZES.items()}

    def reset(self):
        self.t = 0
        return self._obs(), {}

    def step(self, actions):
        self.t += 1
        self.actions.append(actions.clone())
        trunc = torch.full((self.num_envs,), self.t % self.horizon == 0)
        return self._obs(), torch.zeros(self.num_envs), torch.zeros_like(trunc), trunc, {}

    def close(self):
        self.closed = True


def expert(k: int):
    """Skill k's expert: action k everywhere (a label tells whose it is)."""
    return lambda obs: torch.full((obs["proprio"].shape[0], ACTIONS), float(k))


EXPERTS = {k: expert(k) for k in range(5)}


class Student:
    """Acts 0; records its resets (`None`: all envs)."""

    def __init__(self):
        self.resets = []

    def __call__(self, obs):
        return torch.zeros(obs["proprio"].shape[0], ACTIONS)

    def reset(self, done=None):
        self.resets.append(None if done is None else done.clone())


def test_experts_acting_label_every_state_with_its_own_skill_and_do_not_differ_from_the_labels():
    env = FakeImitationEnv([0, 3, 1])
    seqs, mse = collect(env, EXPERTS, None, 1.0, steps=4)
    assert mse == 0.0
    assert {g: tuple(v.shape) for g, v in seqs["obs"].items()} == {g: (3, 4, n) for g, n in SIZES.items()}
    assert torch.equal(seqs["obs"]["scan"][0, :, 0], torch.tensor([0.0, 1.0, 2.0, 3.0]))  # the state before each step
    assert torch.equal(seqs["teacher_actions"][:, 0, 0], torch.tensor([0.0, 3.0, 1.0]))
    assert torch.equal(seqs["skill_id"], torch.tensor([[0] * 4, [3] * 4, [1] * 4]))
    assert torch.equal(seqs["dones"][0], torch.tensor([False, True, False, True]))
    assert all(torch.equal(a, seqs["teacher_actions"][:, i]) for i, a in enumerate(env.actions))


def test_the_student_acting_is_measured_against_the_labels_and_reset_with_its_envs():
    env, student = FakeImitationEnv([0, 3, 1]), Student()
    seqs, mse = collect(env, EXPERTS, student, 0.0, steps=4)
    assert mse == pytest.approx((0 + 9 + 1) / 3)  # per action, the mean over envs of (0 - label)^2
    assert all(torch.equal(a, torch.zeros(3, ACTIONS)) for a in env.actions)
    assert student.resets[0] is None and len(student.resets) == 5
    assert [bool(d.all()) for d in student.resets[1:]] == [False, True, False, True]
    assert torch.equal(seqs["teacher_actions"][:, 0, 0], torch.tensor([0.0, 3.0, 1.0]))  # labels whoever acts


def test_a_round_collects_each_skill_in_its_own_env_and_merges_them_in_order(monkeypatch):
    env_cfg = EnvConfig(num_envs=64, device="cpu")
    built = []

    def build_env(env, clips, seed, num_envs):
        built.append((env, clips, seed, num_envs))
        sim = FakeImitationEnv([{"w": 0, "r": 3}[clips[0]]] * num_envs)
        built.append(sim)
        return sim

    monkeypatch.setattr(dagger_module, "build_env", build_env)
    lines = []
    merged, mse = collect_round(
        env_cfg, {"walk": ["w"], "run": ["r"]}, 5, EXPERTS, Student(), 0.0, 2, 3, log=lines.append
    )
    assert built[0] == (env_cfg, ["w"], 5, 2) and built[2] == (env_cfg, ["r"], 5, 2)
    assert built[1].closed and built[3].closed
    assert torch.equal(merged["skill_id"][:, 0], torch.tensor([0, 0, 3, 3]))
    assert merged["obs"]["reference"].shape == (4, 3, 4) and merged["dones"].shape == (4, 3)
    assert mse == {"walk": 0.0, "run": 9.0}
    assert lines == [
        "walk 2 x 3 pairs, action MSE to the labels 0.0000",
        "run 2 x 3 pairs, action MSE to the labels 9.0000",
    ]


def test_merge_concatenates_along_the_sequences():
    a, _ = collect(FakeImitationEnv([0]), EXPERTS, None, 1.0, 2)
    b, _ = collect(FakeImitationEnv([4, 4]), EXPERTS, None, 1.0, 2)
    m = merge([a, b])
    assert torch.equal(m["teacher_actions"], torch.cat([a["teacher_actions"], b["teacher_actions"]]))
    assert m["obs"].keys() == a["obs"].keys() and m["obs"]["proprio"].shape == (3, 2, 2)


def test_action_error_unrolls_the_student_on_the_sequences_time_major():
    seqs, _ = collect(FakeImitationEnv([1, 3]), EXPERTS, None, 1.0, 2)
    seen = {}

    class Unrolling:
        def unroll(self, obs, dones, sample):
            seen.update(obs=obs, dones=dones, sample=sample)
            return SimpleNamespace(actions=torch.ones(2, 2, ACTIONS))  # (steps, envs, actions)

    assert action_error(Unrolling(), seqs, "cpu") == pytest.approx((0 + 4) / 2)
    assert seen["obs"]["proprio"].shape == (2, 2, 2) and seen["dones"].shape == (2, 2) and seen["sample"] is False
