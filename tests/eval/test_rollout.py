"""Policy evaluation from frame 0 on the imitation env (Warp CPU device): known answers for an oracle
that keeps the body on its reference, and for a policy that lets it fall; the env snapshot used by
training resume round-trips the env exactly."""

from __future__ import annotations

import pytest
import torch

pytestmark = pytest.mark.filterwarnings("ignore")


@pytest.fixture(scope="module")
def env():
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.motion.synthetic.reference import synthetic_clip

    clips = [
        synthetic_clip("walk_a", 1.2, speed=1.0, skill="walk"),
        synthetic_clip("run_b", 0.8, speed=2.0, skill="run"),
    ]
    e = make_imitation_env(ImitationTaskConfig(num_envs=2, device="cpu", seed=1, episode_length_s=5.0), clips)
    e.reset()
    yield e
    e.close()


def test_oracle_covers_every_clip_and_a_limp_body_does_not(env):
    from uniexo.eval.rollout import evaluate_policy, summarize

    cmd = env.command_manager.get_term("motion")

    def oracle(obs):  # puts every body back on its reference before each step: the errors stay ~ one step's drift
        cmd.write_reference_state(torch.arange(env.num_envs))
        return torch.zeros(env.num_envs, 80)

    res = evaluate_policy(env, oracle, episodes_per_clip=1)
    assert [(r.clip, r.skill, r.frames) for r in res] == [("walk_a", "walk", 120), ("run_b", "run", 80)]
    for r in res:
        assert r.coverage == 1.0 and not r.terminated and r.track and r.track_full
        assert r.steps in (r.frames - 1, r.frames)
        assert r.mean_world_error_m < 0.05 and r.mean_tracking_error_m < 0.05
        assert r.upright and r.mpjpe_mm == 1000 * r.mean_tracking_error_m and r.min_pelvis_height_m > 0.8

    limp = evaluate_policy(env, lambda obs: torch.zeros(env.num_envs, 80), episodes_per_clip=2)
    assert len(limp) == 4 and [r.episode for r in limp] == [0, 1, 0, 1]
    walk = [r for r in limp if r.clip == "walk_a"]
    assert all(r.terminated and r.coverage < 1.0 and not r.track_full and not r.upright for r in walk)
    s = summarize(limp)
    assert s["episodes"] == 4 and s["coverage"] < 1.0 and s["termination_rate"] >= 0.5


def test_chosen_clips_and_recorded_traces_cover_the_observed_frames(env):
    from uniexo.envs.state import TrackingState
    from uniexo.eval.rollout import evaluate_policy

    cmd = env.command_manager.get_term("motion")

    def oracle(obs):
        cmd.write_reference_state(torch.arange(env.num_envs))
        return torch.zeros(env.num_envs, 80)

    record = {"frame": lambda e: cmd.frame.clone(), "pelvis": lambda e: TrackingState.of(e).kinematics().pos[:, 0]}
    (res,) = evaluate_policy(env, oracle, clips=[1], record=record)
    assert res.clip == "run_b" and res.clip_index == 1
    # the body at frames 0 .. F-2 (the step that reaches the last frame ends the episode, as in training), the
    # reference one frame ahead of it throughout
    assert res.traces["frame"].tolist() == list(range(1, res.frames))
    assert res.traces["pelvis"].shape == (res.frames - 1, 3) and res.coverage == 1.0 and res.steps == res.frames - 1


@torch.inference_mode()
def test_evaluation_sees_what_training_sees_after_a_reset_at_the_same_frame(env):
    """The observation at evaluation step k equals the training env's after its own auto-reset (inside `step`)
    onto the same clip at frame 0 and the same k actions: evaluation starts episodes on training's path."""
    from uniexo.eval.rollout import start_on_clips

    cmd = env.command_manager.get_term("motion")
    clips = torch.tensor([1, 0])
    gen = torch.Generator().manual_seed(3)
    actions = [torch.rand(2, 80, generator=gen) for _ in range(3)]

    def rollout(first):
        seen = [first]
        for a in actions:
            seen.append(env.step(a)[0])
        return [{k: v.clone() for k, v in o.items()} for o in seen]

    evaluated = rollout(start_on_clips(env, clips))
    env.reset()
    env.step(torch.zeros(2, 80))
    cmd.place(clips)
    env.episode_length_buf[:] = env.max_episode_length  # a time-out: the next step resets every env inside it
    trained = rollout(env.step(torch.zeros(2, 80))[0])
    cmd.place(None)
    for k, (e, t) in enumerate(zip(evaluated, trained)):
        for group in e:
            torch.testing.assert_close(e[group], t[group], rtol=0, atol=1e-6, msg=f"step {k}, group {group}")
    assert cmd.frame.tolist() == [1 + len(actions)] * 2


@torch.inference_mode()  # as in training (and after the evaluation above, whose resets made inference tensors)
def test_env_snapshot_round_trip_replays_the_same_steps(env):
    from uniexo.envs.snapshot import env_state_dict, load_env_state_dict

    env.reset()
    gen = torch.Generator().manual_seed(0)
    actions = [torch.rand(2, 80, generator=gen) for _ in range(6)]
    for a in actions[:2]:
        env.step(a)
    saved = env_state_dict(env)
    first = [env.step(a)[0]["proprio"].clone() for a in actions[2:]]
    load_env_state_dict(env, saved)
    again = [env.step(a)[0]["proprio"].clone() for a in actions[2:]]
    for x, y in zip(first, again):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    assert "command_manager._terms[motion].frame" in saved["tensors"] and "qpos" in saved["sim"]
