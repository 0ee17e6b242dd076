"""The imitation env on the CPU (Warp CPU device, 2 envs): shapes, reset, terms on known states,
time-outs, the push, and one policy step against MuJoCo's C engine."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytestmark = pytest.mark.filterwarnings("ignore")


@pytest.fixture(scope="module")
def env():
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.envs.synthetic_motion import synthetic_clip

    clips = [synthetic_clip("walk_a", 2.0, speed=1.0, skill="walk"), synthetic_clip("run_b", 1.5, speed=2.0, skill="run")]
    e = make_imitation_env(ImitationTaskConfig(num_envs=2, device="cpu", seed=3), clips)
    e.reset()
    yield e
    e.close()


def _cmd(env):
    return env.command_manager.get_term("motion")


def _obs(env):
    _cmd(env).version += 1  # recompute from the current sim state
    return env.observation_manager.compute(update_history=True)["actor"]


def test_model_runs_at_300_hz_with_100_hz_policy(env):
    assert abs(env.sim.mj_model.opt.timestep - 1 / 300) < 1e-12
    assert env.cfg.decimation == 3 and abs(env.step_dt - 0.01) < 1e-12


def test_observation_layout_and_values(env):
    from uniexo.envs.layout import ACTOR_OBS_SIZE, term_slices

    obs = _obs(env)
    assert obs.shape == (2, ACTOR_OBS_SIZE) and torch.isfinite(obs).all()
    s = term_slices()
    pelvis_z = env.sim.data.xpos[:, env.sim.mj_model.body("robot/pelvis").id, 2]
    assert torch.allclose(obs[:, s["height_scan"]], pelvis_z[:, None].expand(-1, 117))
    assert torch.allclose(obs[:, s["root_height_tilt"]][:, 0], pelvis_z)
    assert set(obs[:, s["foot_contacts"]].unique().tolist()) <= {0.0, 1.0}
    assert torch.allclose(obs[:, s["phase"]][:, 0], _cmd(env).phase)


def test_skill_id_follows_the_clip_label(env):
    from uniexo.motion.skills import SKILL_ID

    cmd = _cmd(env)
    labels = {0: SKILL_ID["walk"], 1: SKILL_ID["run"]}
    assert cmd.skill_id.tolist() == [labels[int(c)] for c in cmd.clip]


def test_reset_samples_clips_in_proportion_to_their_length(env):
    cmd = _cmd(env)
    ids = torch.arange(2)
    clips, starts = [], []
    for _ in range(300):
        cmd._resample_command(ids)
        clips.append(cmd.clip.clone())
        starts.append(cmd.frame.clone())
    clips, starts = torch.cat(clips), torch.cat(starts)
    lengths = cmd.library.clip_length
    share = float(lengths[0]) / float(lengths.sum())  # 200 vs 150 frames
    assert abs(float((clips == 0).float().mean()) - share) < 0.06
    assert bool((starts <= lengths[clips] - 2).all()) and int(starts.min()) == 0


def test_reset_state_tracks_its_reference_exactly(env):
    """Reset to a reference frame, point the command at that frame: zero error, rewards 1."""
    from uniexo.envs import motion_command as mc
    from uniexo.envs.layout import term_slices
    from uniexo.envs.state import TrackingState

    ids = torch.arange(2)
    cmd = _cmd(env)
    env.sim.reset(ids)
    cmd.frame[:] = torch.tensor([10, 20])
    cmd.write_reference_state(ids)
    env.sim.forward()
    obs = _obs(env)
    err = TrackingState.of(env).errors()
    assert err.pos.abs().max() < 2e-4 and err.pelvis_pos.abs().max() < 2e-4
    assert err.q.abs().max() < 1e-6
    te = obs[:, term_slices()["tracking_error"]]
    assert te[:, :21].abs().max() < 2e-4  # position errors
    eye6 = torch.tensor([1.0, 0, 0, 0, 1, 0]).repeat(2, 7)
    assert (te[:, 21:63] - eye6).abs().max() < 1e-4  # R^T R_ref = I
    f = cmd.flat_frame
    q = env.sim.data.qpos[:, cmd.qpos_adr]
    assert torch.allclose(q, cmd.library.table[f, mc.Q], atol=1e-6)
    r = env.reward_manager
    cmd.version += 1
    r.compute(dt=env.step_dt)
    step = {n: float(v) for n, v in zip(r.active_terms, r._step_reward[0])}
    assert step["body_position"] == pytest.approx(0.5, abs=1e-4)
    assert step["joint_angle"] == pytest.approx(0.4, abs=1e-6)


def test_clip_end_is_a_time_out_not_a_failure(env):
    cmd = _cmd(env)
    ids = torch.arange(2)
    env.sim.reset(ids)
    cmd.frame[:] = torch.tensor([5, 5])
    cmd.write_reference_state(ids)
    env.sim.forward()
    cmd.frame[0] = cmd.clip_length[0] - 1
    cmd.version += 1
    done = env.termination_manager.compute()
    assert done.tolist() == [True, False]
    assert env.termination_manager.time_outs.tolist() == [True, False]
    assert env.termination_manager.terminated.tolist() == [False, False]


def test_tracking_failure_terminates(env):
    cmd = _cmd(env)
    ids = torch.arange(2)
    env.sim.reset(ids)
    cmd.frame[:] = torch.tensor([5, 5])
    cmd.write_reference_state(ids)
    adr = cmd.qpos_adr[[0, 14]]  # both hip flexions: legs swung far off the reference
    env.sim.data.qpos[1, adr] = env.sim.data.qpos[1, adr] + 1.5
    env.sim.forward()
    cmd.version += 1
    env.termination_manager.compute()
    assert env.termination_manager.terminated.tolist() == [False, True]


def test_push_applies_its_impulse_inside_its_window(env):
    from mjlab.managers.event_manager import EventTermCfg

    from uniexo.envs.events import PelvisPush

    cfg = EventTermCfg(func=PelvisPush, mode="step", params={"impulse": 60.0})
    push = PelvisPush(cfg, env)
    pelvis = push.body
    forces = []
    for k in range(push.period):
        env.episode_length_buf[:] = k
        push(env, None)
        forces.append(env.sim.data.xfrc_applied[:, pelvis, 0:3].clone())
    start = push.start  # sampled at k = 0, the period's start
    forces = torch.stack(forces, 1)  # (2, period, 3)
    on = forces.norm(dim=-1) > 0
    assert on.sum(1).tolist() == [push.duration] * 2
    assert on.float().argmax(1).tolist() == start.tolist()
    impulse = forces.norm(dim=-1).sum(1) * env.step_dt
    assert torch.allclose(impulse, torch.tensor([60.0, 60.0]), rtol=1e-5)
    assert forces[..., 2].abs().max() == 0.0  # horizontal
    env.sim.data.xfrc_applied[:] = 0.0


def test_one_policy_step_matches_three_c_engine_steps(env):
    """Same state and excitations: env.step (3 MuJoCo Warp substeps, float32) vs mj_step x3 (C, float64).

    Tolerances (float32 vs float64, Euler, Newton solver with 10 iterations; measured here 5e-7,
    6e-5 and 5e-8): qpos 1e-5 (m, rad), qvel 1e-3 (m/s, rad/s), act 1e-6.
    """
    import mujoco

    cmd = _cmd(env)
    ids = torch.arange(2)
    env.sim.reset(ids)
    cmd.frame[:] = torch.tensor([30, 40])
    cmd.write_reference_state(ids)
    env.sim.forward()
    d = env.sim.data
    act0 = torch.rand(2, d.act.shape[1], generator=torch.Generator().manual_seed(0)) * 0.3
    d.act[:] = act0
    env.sim.forward()
    mjm = env.sim.mj_model
    mjd = mujoco.MjData(mjm)
    mjd.qpos[:] = d.qpos[0].double().numpy()
    mjd.qvel[:] = d.qvel[0].double().numpy()
    mjd.act[:] = d.act[0].double().numpy()
    mjd.qacc_warmstart[:] = d.qacc_warmstart[0].double().numpy()
    excitation = torch.rand(2, 80, generator=torch.Generator().manual_seed(1))
    mjd.ctrl[:80] = excitation[0].double().numpy()
    env.episode_length_buf[:] = 0
    env.step(excitation)
    assert not env.termination_manager.dones.any()
    for _ in range(3):
        mujoco.mj_step(mjm, mjd)
    np.testing.assert_allclose(d.qpos[0].numpy(), mjd.qpos, atol=1e-5)
    np.testing.assert_allclose(d.qvel[0].numpy(), mjd.qvel, atol=1e-3)
    np.testing.assert_allclose(d.act[0].numpy(), mjd.act, atol=1e-6)
    # the comparison discriminates: env 1 (another state) is far outside these tolerances
    assert np.abs(d.qpos[1, 7:].numpy() - mjd.qpos[7:]).max() > 1e-2


def test_rsl_rl_wrapper_sees_the_actor_group(env):
    from mjlab.rl import RslRlVecEnvWrapper

    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, motion_command, rsl_rl_obs_groups

    wrapped = RslRlVecEnvWrapper(env)
    obs = wrapped.get_observations()
    assert obs["actor"].shape == (2, 1474)
    assert rsl_rl_obs_groups(ImitationTaskConfig()) == {"actor": ("actor",), "critic": ("actor",)}
    assert motion_command(env).skill_id.shape == (2,)
