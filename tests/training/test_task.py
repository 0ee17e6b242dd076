"""The one task builder gives every stage the task it built by hand before (`ImitationTaskConfig` literals of
train_expert, dagger, finetune, record_rollouts, coadapt and evaluate, kept here as the reference)."""

from __future__ import annotations

from dataclasses import fields, replace
from types import SimpleNamespace

import pytest

from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, episode_length
from uniexo.errors import InputError
from uniexo.sections.env import EnvConfig
from uniexo.training import task as task_module
from uniexo.training.task import build_env, build_task

ENV = EnvConfig(num_envs=6, device="cpu", episode_length_s=None)
SEED = 3


def clips(*frames: int) -> list:
    return [SimpleNamespace(num_frames=n) for n in frames]


TRAIN, HELD, SEQUENCES = clips(420, 1230, 800), clips(310, 505), clips(3610, 2000)


def longest(motions) -> float:
    return max(c.num_frames for c in motions) / 100.0


def test_the_expert_stages_get_the_env_params_task():
    """train_expert (training and held-out env), dagger and finetune's round selection: only num_envs differs."""
    for motions, num_envs in ((TRAIN, None), (HELD, min(ENV.num_envs, 4)), (TRAIN, 5), (HELD, len(HELD))):
        before = ImitationTaskConfig(
            num_envs=num_envs or ENV.num_envs,
            device=ENV.device,
            episode_length_s=ENV.episode_length(longest(motions)),
            seed=SEED,
        )
        assert build_task(ENV, motions, SEED, num_envs=num_envs) == before
    assert build_task(ENV, TRAIN, SEED).episode_length_s == 12.3


def test_finetune_turns_the_root_velocity_reward_on_and_keeps_the_termination():
    motions = TRAIN + SEQUENCES
    before = ImitationTaskConfig(
        num_envs=ENV.num_envs,
        device=ENV.device,
        seed=SEED,
        episode_length_s=ENV.episode_length(longest(motions)),
        root_velocity_reward=True,
        termination_threshold_m=0.3,
    )
    assert build_task(ENV, motions, SEED, root_velocity_reward=True) == before


@pytest.mark.parametrize("max_seconds", [None, 20.0, 60.0])
def test_record_rollouts_caps_the_episode_at_max_seconds(max_seconds):
    motions = TRAIN + SEQUENCES + HELD
    limit = ENV.episode_length(longest(motions))
    if max_seconds is not None:
        limit = min(limit, max_seconds)
    before = ImitationTaskConfig(
        num_envs=4, device=ENV.device, seed=SEED, episode_length_s=limit, termination_threshold_m=0.3
    )
    assert build_task(ENV, motions, SEED, num_envs=4, max_episode_s=max_seconds) == before


def test_coadapt_sizes_the_task_by_its_own_params():
    motions = TRAIN + SEQUENCES
    for root_velocity in (False, True):
        before = ImitationTaskConfig(
            num_envs=2048,
            device=ENV.device,
            seed=SEED,
            episode_length_s=ENV.episode_length(longest(motions)),
            root_velocity_reward=root_velocity,
        )
        assert build_task(ENV, motions, SEED, num_envs=2048, root_velocity_reward=root_velocity) == before


def test_evaluate_fits_both_envs_to_the_longest_clip_or_sequence_and_drops_the_termination_for_sequences():
    push = max(max([0.0, 20.0, 40.0]), 1.0)
    before = ImitationTaskConfig(
        num_envs=5,
        device=ENV.device,
        seed=SEED,
        episode_length_s=ENV.episode_length(longest(HELD + SEQUENCES)),
        push_impulse_ns=push,
    )
    task = build_task(ENV, HELD + SEQUENCES, SEED, num_envs=5, push_impulse_ns=push)
    assert task == before and task.episode_length_s == 36.1
    seq = build_task(ENV, HELD + SEQUENCES, SEED, num_envs=2, push_impulse_ns=push, termination_threshold_m=1e9)
    assert seq == replace(before, num_envs=2, termination_threshold_m=1e9)


def test_a_set_episode_length_wins_and_an_empty_motion_is_an_input_error():
    fixed = EnvConfig(num_envs=2, device="cpu", episode_length_s=20.0)
    assert build_task(fixed, TRAIN, SEED).episode_length_s == 20.0
    assert build_task(fixed, TRAIN, SEED, max_episode_s=5.0).episode_length_s == 5.0
    with pytest.raises(InputError, match="episode_length_s"):
        build_task(ENV, clips(0), SEED)


def test_build_env_tracks_the_clips_it_sized_the_task_by(monkeypatch):
    built = []
    monkeypatch.setattr(task_module, "make_imitation_env", lambda task, motions: built.append((task, motions)))
    build_env(ENV, HELD, SEED, num_envs=2, root_velocity_reward=True)
    assert built == [(build_task(ENV, HELD, SEED, num_envs=2, root_velocity_reward=True), HELD)]


def test_a_task_built_in_code_defaults_to_the_env_sections_values():
    """`ImitationTaskConfig` does not shadow the `env` section: each field the two share defaults to the section's
    default, so a task built in code (a benchmark, a test) runs what the stages run."""
    shared = {f.name for f in fields(EnvConfig)} & {f.name for f in fields(ImitationTaskConfig)}
    assert {"num_envs", "termination_threshold_m", "episode_length_s", "rewards", "cpu_engine"} <= shared
    task, env = ImitationTaskConfig(), EnvConfig()
    assert {k: getattr(task, k) for k in sorted(shared)} == {k: getattr(env, k) for k in sorted(shared)}


def test_no_episode_length_is_the_longest_clips_as_in_the_env_section():
    task = ImitationTaskConfig()
    assert task.episode_length_s is None
    assert episode_length(task, TRAIN) == longest(TRAIN) == ENV.episode_length(longest(TRAIN))
    assert episode_length(replace(task, episode_length_s=4.0), TRAIN) == 4.0
    with pytest.raises(InputError, match="episode_length_s"):
        episode_length(task, None)
