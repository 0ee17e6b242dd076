"""The imitation env on the CPU (Warp CPU device, 2 envs): shapes, reset, terms on known states,
time-outs, the push, and one policy step against MuJoCo's C engine."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.conftest import REPO
from uniexo.config import load_config

pytestmark = pytest.mark.filterwarnings("ignore")


@pytest.fixture(scope="module")
def env():
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.motion.synthetic.reference import synthetic_clip

    clips = [
        synthetic_clip("walk_a", 2.0, speed=1.0, skill="walk"),
        synthetic_clip("run_b", 1.5, speed=2.0, skill="run"),
    ]
    e = make_imitation_env(ImitationTaskConfig(num_envs=2, device="cpu", seed=3), clips)
    e.reset()
    yield e
    e.close()


def _cmd(env):
    return env.command_manager.get_term("motion")


def _reset_to_frames(env, frames):
    """Reset both envs' sim and put them on these reference frames (reference state init)."""
    cmd = _cmd(env)
    ids = torch.arange(2)
    env.sim.reset(ids)
    cmd.frame[:] = torch.tensor(frames)
    cmd.write_reference_state(ids)
    return cmd


def _obs(env):
    _cmd(env).version += 1  # recompute from the current sim state
    from uniexo.envs.layout import concat_groups

    return concat_groups(env.observation_manager.compute(update_history=True))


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

    cmd = _reset_to_frames(env, [10, 20])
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
    weights = load_config(REPO / "params.yaml", sections=("env",)).env.rewards  # (weight, alpha); the env's too
    assert step["body_position"] == pytest.approx(weights["body_position"][0], abs=1e-4)  # exp(0) times the weight
    assert step["joint_angle"] == pytest.approx(weights["joint_angle"][0], abs=1e-6)


def test_clip_end_is_a_time_out_not_a_failure(env):
    cmd = _reset_to_frames(env, [5, 5])
    env.sim.forward()
    cmd.frame[0] = cmd.clip_length[0] - 1
    cmd.version += 1
    done = env.termination_manager.compute()
    assert done.tolist() == [True, False]
    assert env.termination_manager.time_outs.tolist() == [True, False]
    assert env.termination_manager.terminated.tolist() == [False, False]


def test_tracking_failure_terminates(env):
    cmd = _reset_to_frames(env, [5, 5])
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

    _reset_to_frames(env, [30, 40])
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


def test_rsl_rl_wrapper_sees_the_three_groups(env):
    from mjlab.rl import RslRlVecEnvWrapper
    from rsl_rl.utils import resolve_obs_groups

    from uniexo.envs.imitation_env_cfg import motion_command, rsl_rl_obs_groups
    from uniexo.envs.layout import PAPER_SIZES
    from uniexo.errors import InputError

    wrapped = RslRlVecEnvWrapper(env)
    obs = wrapped.get_observations()
    assert {k: obs[k].shape for k in obs.keys()} == {g: (2, n) for g, n in PAPER_SIZES.items()}
    groups = rsl_rl_obs_groups()
    assert groups == {"actor": ("proprio", "reference", "scan"), "critic": ("proprio", "reference", "scan")}
    assert resolve_obs_groups(obs, {k: list(v) for k, v in groups.items()}, ["actor", "critic"])["actor"] == list(
        groups["actor"]
    )
    with pytest.raises(InputError, match="privileged"):
        rsl_rl_obs_groups(critic=("proprio", "privileged"))
    assert motion_command(env).skill_id.shape == (2,)


def test_step_observations_see_the_current_state(env):
    """The deferred refresh runs once per step, before the observations: recomputing them after a
    full MuJoCo Warp forward of the returned state gives the same values (foot contacts aside,
    which are the last substep's by design)."""
    import mujoco_warp as mjwarp
    import warp as wp

    from uniexo.envs.layout import term_slices

    refresh = env.sim.deferred_refresh
    env.episode_length_buf[:] = 0
    pre = _obs(env)
    before = refresh.launches
    obs, *_ = env.step(torch.full((2, 80), 0.2))
    assert refresh.launches == before + 1 and not refresh.stale
    from uniexo.envs.layout import concat_groups

    stepped = concat_groups(obs).clone()
    with wp.ScopedDevice("cpu"):
        mjwarp.forward(env.sim.wp_model, env.sim.wp_data)
    fresh = _obs(env)
    keep = torch.ones(stepped.shape[1], dtype=torch.bool)
    keep[term_slices()["foot_contacts"]] = False
    torch.testing.assert_close(stepped[:, keep], fresh[:, keep], rtol=1e-5, atol=1e-5)
    assert (stepped[:, keep] - pre[:, keep]).abs().max() > 1e-3  # the step moved the state


def test_forward_is_deferred_until_something_reads_the_state(env):
    cmd = _reset_to_frames(env, [12, 12])
    refresh = env.sim.deferred_refresh
    env.sim.forward()
    assert refresh.stale
    pelvis = env.sim.mj_model.body("robot/pelvis").id
    from uniexo.envs.state import TrackingState

    TrackingState.of(env)  # any term's first read runs the refresh
    assert not refresh.stale
    f = cmd.flat_frame
    ref = cmd.library.root_pos[f] + cmd.env_origins
    assert torch.allclose(env.sim.data.xpos[:, pelvis, :2], ref[:, :2], atol=0.05)
    env.sim.forward()
    env.sim.step()  # mj_step recomputes derived quantities itself: nothing left to refresh
    assert not refresh.stale


def _tensor_attrs(manager) -> dict:
    """All tensor attributes of a manager, and tensors inside its dict attributes, by name."""
    out = {}
    for k, v in vars(manager).items():
        if isinstance(v, torch.Tensor):
            out[k] = v
        elif isinstance(v, dict):
            out.update({f"{k}[{kk}]": vv for kk, vv in v.items() if isinstance(vv, torch.Tensor)})
    return out


def test_sync_free_managers_match_mjlabs(env):
    """Same buffers and same logged values as mjlab's managers, from the same state."""
    from mjlab.managers.action_manager import ActionManager
    from mjlab.managers.reward_manager import RewardManager
    from mjlab.managers.termination_manager import TerminationManager

    from uniexo.envs.imitation_env import SyncFreeActionManager, SyncFreeRewardManager, SyncFreeTerminationManager

    rm, tm, am = env.reward_manager, env.termination_manager, env.action_manager
    assert (type(rm), type(tm), type(am)) == (SyncFreeRewardManager, SyncFreeTerminationManager, SyncFreeActionManager)
    gen = torch.Generator().manual_seed(5)
    for ids in (torch.tensor([1]), torch.arange(2), None):
        sums = {k: torch.rand(2, generator=gen) + 0.5 for k in rm._episode_sums}
        dones = {k: torch.tensor([True, False]) for k in tm._term_dones}
        acts = [torch.rand(2, 80, generator=gen) for _ in range(3)]
        results = []
        for reset in (
            lambda: (RewardManager.reset(rm, ids), TerminationManager.reset(tm, ids), ActionManager.reset(am, ids)),
            lambda: (rm.reset(ids), tm.reset(ids), am.reset(ids)),
        ):
            for k, v in sums.items():
                rm._episode_sums[k][:] = v
            for k, v in dones.items():
                tm._term_dones[k][:] = v
            for buf, v in zip((am._action, am._prev_action, am._prev_prev_action), acts):
                buf[:] = v
            logs = {k: float(v) for part in reset() for k, v in part.items()}
            bufs = [t.clone() for t in (*rm._episode_sums.values(), am._action, am._prev_action, am._prev_prev_action)]
            # every tensor the three managers hold, so a buffer added upstream cannot be skipped silently
            every = {
                f"{n}.{k}": v.clone()
                for n, m in (("rm", rm), ("tm", tm), ("am", am))
                for k, v in _tensor_attrs(m).items()
            }
            results.append((logs, bufs, every))
        (ref_logs, ref_bufs, ref_every), (logs, bufs, every) = results
        assert logs.keys() == ref_logs.keys() and logs == pytest.approx(ref_logs, rel=1e-6)
        for a, b in zip(bufs, ref_bufs):
            assert torch.equal(a, b)
        assert every.keys() == ref_every.keys() and len(every) >= len(bufs)
        for k in every:
            assert torch.equal(every[k], ref_every[k]), k
        if ids is not None and len(ids) == 1:
            assert all(float(b[0].abs().sum()) > 0 and float(b[1].abs().sum()) == 0 for b in bufs)


def test_motion_command_reset_zeroes_its_counter_and_resamples(env):
    cmd = _cmd(env)
    cmd.command_counter[:] = 7
    cmd.reset(torch.tensor([0]))
    assert cmd.command_counter.tolist() == [1, 7]  # zeroed, then counted by the resample
