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
        assert r.coverage == 1.0 and not r.terminated and r.track and r.steps in (r.frames - 1, r.frames)
        assert r.mean_world_error_m < 0.05 and r.mean_tracking_error_m < 0.05
        assert r.upright and r.mpjpe_mm == 1000 * r.mean_tracking_error_m and r.min_pelvis_height_m > 0.8

    limp = evaluate_policy(env, lambda obs: torch.zeros(env.num_envs, 80), episodes_per_clip=2)
    assert len(limp) == 4 and [r.episode for r in limp] == [0, 1, 0, 1]
    walk = [r for r in limp if r.clip == "walk_a"]
    assert all(r.terminated and r.coverage < 1.0 and not r.track and not r.upright for r in walk)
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
    # frame 0, then one row per surviving step: every frame of the clip (its end is detected one step later)
    assert res.traces["frame"].tolist() == list(range(res.frames))
    assert res.traces["pelvis"].shape == (res.frames, 3) and res.coverage == 1.0 and res.steps == res.frames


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
