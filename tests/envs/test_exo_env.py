"""The exo-on task on the CPU (Warp CPU device): groups and actions, the exo pose at every reset, the
in-loop torque, the hip window against the controller's, the Eq. 9 terms as wired, and a zero-torque
exo against the human-only env on the same reference."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.conftest import REPO
from uniexo.config import load_config
from uniexo.envs.exo import rewards as rw
from uniexo.envs.exo.actions import exo_action
from uniexo.policies.exo_controller import ExoControllerConfig

pytestmark = pytest.mark.filterwarnings("ignore")
EXO = load_config(REPO / "params.yaml", sections=("coadapt",)).coadapt.exo  # the exo task the stage builds


def _clips():
    from uniexo.motion.synthetic.reference import synthetic_clip

    return [
        synthetic_clip("walk_a", 2.0, speed=1.0, skill="walk"),
        synthetic_clip("run_b", 1.5, speed=2.0, skill="run"),
    ]


@pytest.fixture(scope="module")
def env():
    from uniexo.envs.exo.env_cfg import make_exo_env
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig
    from uniexo.policies.exo_controller import ExoControllerConfig

    e = make_exo_env(ImitationTaskConfig(num_envs=2, device="cpu", seed=3), EXO, ExoControllerConfig(), _clips())
    e.reset()
    yield e
    e.close()


def _cuff_residual(env) -> torch.Tensor:
    """(N, 2) distance (m) between each cuff's strap centre and the femur point it is tied to."""
    from uniexo.envs.physics import ensure_fresh
    from uniexo.model.exoskeleton import SIDES, exo_kinematics

    ensure_fresh(env.sim)
    mj, d = env.sim.mj_model, env.sim.data
    kin = exo_kinematics(env.exo_pose_model)
    out = []
    for s in SIDES:
        f, c = mj.body(f"robot/femur_{s}").id, mj.body(f"robot/exo_cuff_{s}").id
        anchor = torch.tensor(kin[s].femur_anchor, dtype=torch.float32)
        target = d.xpos[:, f] + (d.xmat[:, f] @ anchor[:, None])[..., 0]
        out.append(torch.linalg.vector_norm(d.xpos[:, c] - target, dim=-1))
    return torch.stack(out, dim=-1)


@pytest.fixture(scope="module", autouse=True)
def _model_for_residuals(env):
    from uniexo.model.assembly import ModelConfig, build_model

    env.exo_pose_model = build_model(ModelConfig(integrator="euler"))


def test_groups_and_the_joint_action(env):
    obs = env.observation_manager.compute()
    assert obs["exo"].shape == (2, 244) and obs["exo_state"].shape == (2, 8)
    assert {"proprio", "reference", "scan"} <= set(obs)
    assert env.action_manager.total_action_dim == 82 and list(env.action_manager.active_terms) == ["muscles", "exo"]
    assert [k for k in env.reward_manager.active_terms if k.startswith("exo_")] == list(rw.TERMS)


def test_every_reset_solves_the_exo_pose(env):
    env.reset()
    assert _cuff_residual(env).max() < 1e-5
    for _ in range(3):  # stepping moves the cuffs only within the soft connect's compliance ...
        env.step(torch.full((2, 82), 0.1))
    cmd = env.command_manager.get_term("motion")
    cmd.frame[:] = cmd.clip_length - 1  # ... and a clip end resets both envs mid-step onto new poses
    env.step(torch.full((2, 82), 0.1))
    assert env.episode_length_buf.tolist() == [0, 0]
    assert _cuff_residual(env).max() < 1e-5


def test_torque_is_clipped_then_filtered_in_the_loop_with_per_env_state(env):
    from scipy.signal import sosfilt

    from uniexo.policies.exo_controller import ExoControllerConfig, butter_lowpass_sos

    env.reset()
    term = exo_action(env)
    m = torch.tensor([[2.0, -0.5], [0.3, -3.0]])
    ctrl = []
    for _ in range(4):
        env.step(torch.cat([torch.full((2, 80), 0.1), m], dim=1))
        ctrl.append(env.sim.data.ctrl[:, term._ctrl_cols].clone())
    expected = sosfilt(
        butter_lowpass_sos(ExoControllerConfig()), np.repeat(15 * np.clip(m.numpy(), -1, 1)[None], 4, 0), axis=0
    )
    np.testing.assert_allclose(torch.stack(ctrl).numpy(), expected, rtol=1e-5, atol=1e-5)
    state = term.filter_state.clone()
    term.reset(torch.tensor([1]))  # a reset of env 1 clears its filter, not env 0's
    assert torch.equal(term.filter_state[0], state[0]) and term.filter_state[1].abs().sum() == 0
    assert term.delivered[1].abs().sum() == 0 and term.prev_delivered[1].abs().sum() == 0


def test_window_is_the_controllers_window_with_edge_padding(env):
    from uniexo.policies.exo_controller import ExoControllerConfig

    n = ExoControllerConfig().window_samples
    env.reset()
    term = exo_action(env)
    start = env.episode_length_buf.clone()
    samples = [torch.cat(term.hip.angle_velocity(), dim=-1).clone()]
    for _ in range(n + 5):  # past the ring's wrap
        obs, *_ = env.step(torch.cat([torch.full((2, 80), 0.12), torch.zeros(2, 2)], dim=1))
        samples.append(torch.cat(term.hip.angle_velocity(), dim=-1).clone())
        hist = torch.stack(samples, dim=1)  # (N, t + 1, 4)
        for i in range(2):
            age = int(env.episode_length_buf[i])
            if age != len(samples) - 1 - int(start[i]):
                continue  # this env was reset on the way; its window restarted (checked at t = 0 below)
            own = hist[i, -1 - min(age, n - 1) :]
            padded = torch.cat([own[:1].expand(n - len(own), -1), own])  # samples before the episode: its first
            want = torch.cat(rw_windows(padded), dim=-1)
            torch.testing.assert_close(obs["exo"][i], want, rtol=1e-6, atol=1e-6)
    env.reset()
    fresh = env.observation_manager.compute()["exo"].reshape(2, 2, -1)
    now = torch.cat(term.hip.angle_velocity(), dim=-1)
    assert torch.allclose(fresh[:, 0, :n], now[:, 0:1].expand(-1, n))  # at a reset: n copies of the reset pose


def rw_windows(hist: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """(W, 4) history of one env -> (leg l window, leg r window) via the controller's numpy definition."""
    from uniexo.policies.exo_controller import build_windows

    w = build_windows(hist[:, :2].double().numpy(), hist[:, 2:].double().numpy())[-1]  # (2, 122)
    return tuple(torch.tensor(w, dtype=torch.float32))


def test_eq9_terms_as_wired_are_the_pure_functions(env):
    """Each term as its weight and parameters in params.yaml times its Eq. 9 expression, by hand."""
    env.reset()
    cfg, w = EXO, EXO.rewards
    tau_max = ExoControllerConfig().tau_max  # the env was built with this controller: its limit is the env's
    term = exo_action(env)
    moments = [[[0.5, -0.4], [1.5, 0.2]], [[0.5, -0.4], [1.5, 0.2]], [[0.2, 0.1], [-2.0, 0.2]]]  # a known sequence
    for m in moments:
        env.step(torch.cat([torch.full((2, 80), 0.1), torch.tensor(m)], dim=1))
    assert env.episode_length_buf.tolist() == [3, 3]  # no reset: the terms below saw this state
    names = list(env.reward_manager.active_terms)
    got = {k: env.reward_manager._step_reward[:, names.index(k)] for k in rw.TERMS}
    # Eq. 9's tau_bar is the normalised command clip(M, -1, 1), before the filter: by hand from the sequence
    command, prev = torch.tensor(moments[2]).clamp(-1, 1), torch.tensor(moments[1]).clamp(-1, 1)
    torch.testing.assert_close(term.command / tau_max, command)
    smooth = ((command - prev) ** 2).sum(-1)  # env 0: 0.3^2 + 0.5^2; env 1: 2^2 (1 -> -1)
    torch.testing.assert_close(smooth, torch.tensor([0.34, 4.0]))
    torch.testing.assert_close(got["exo_smoothness"], w["exo_smoothness"]["weight"] * smooth)
    delivered = term.delivered / tau_max  # the power that reaches the joint, regularised on the command
    omega = rw.scaled_velocity(term.step_omega, cfg.omega_scale)
    power = w["exo_power"]
    expected = (power["gain"] * delivered * omega - power["regularizer"] * command**2).sum(-1)
    torch.testing.assert_close(got["exo_power"], power["weight"] * expected)
    offload = w["exo_offload"]
    expected = torch.exp(-offload["alpha"] * term.step_tau_muscle.abs().mean(-1))  # mean of the legs' |tau_muscle|
    torch.testing.assert_close(got["exo_offload"], offload["weight"] * expected)
    assert (term.delivered.abs() > 0.5).all() and not torch.allclose(delivered, command)
    from uniexo.envs.state import TrackingState

    act = TrackingState.of(env).activations()
    hip = [env.sim.mj_model.actuator(f"robot/{m}").id for m in cfg.hip_muscles]
    saving = w["exo_muscle_saving"]
    torch.testing.assert_close(
        got["exo_muscle_saving"], saving["weight"] * torch.exp(-saving["alpha"] * act[:, hip].mean(-1))
    )


def _single(exo_on: bool):
    from uniexo.envs.exo.config import ExoTaskConfig
    from uniexo.envs.exo.env_cfg import make_exo_env
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.motion.synthetic.reference import synthetic_clip
    from uniexo.policies.exo_controller import ExoControllerConfig

    task = ImitationTaskConfig(num_envs=1, device="cpu", seed=3)
    clips = [synthetic_clip("walk_a", 3.0, speed=1.2, skill="walk")]
    e = make_exo_env(task, ExoTaskConfig(), ExoControllerConfig(), clips) if exo_on else make_imitation_env(task, clips)
    e.reset()
    ids = torch.arange(1)
    cmd = e.command_manager.get_term("motion")
    e.sim.reset(ids)
    e.action_manager.reset(ids)
    cmd.frame[:] = 50
    cmd.write_reference_state(ids)  # the same reference frame in both
    if exo_on:
        e.exo_pose.apply(e.sim.data, ids)
    e.sim.forward()
    e.episode_length_buf[:] = 0
    return e


def test_zero_torque_exo_tracks_like_the_human_only_env():
    """Same reference frame, same open-loop excitations for 0.25 s (the human falls: its tracking error grows
    to about 0.27 m): with a zero-torque exo the mean tracked-body deviation stays within 3 mm of the
    human-only env's, the 28 joint angles within 2.5 deg and the tracked bodies within 1 cm (measured: 2.2 mm,
    2.0 deg, 8 mm). What is left is
    the device's 4.23 kg on pelvis and thighs and the cuffs' compliance."""
    from uniexo.envs.state import TrackingState
    from uniexo.envs.terminations import mean_body_deviation

    with_exo, human = _single(True), _single(False)
    phase = torch.rand(80, generator=torch.Generator().manual_seed(0)) * 2 * np.pi
    devs = []
    for k in range(25):
        a = (0.15 + 0.1 * torch.sin(2 * np.pi * 0.01 * k + phase))[None]
        with_exo.step(torch.cat([a, torch.zeros(1, 2)], dim=1))
        human.step(a)
        assert with_exo.sim.data.ctrl[0, 80:].abs().max() == 0
        se, sh = TrackingState.of(with_exo), TrackingState.of(human)
        dq = (with_exo.sim.data.qpos[0, se.qpos_adr] - human.sim.data.qpos[0, sh.qpos_adr]).abs().max()
        dp = torch.linalg.vector_norm(se.kinematics().pos[0, :7] - sh.kinematics().pos[0, :7], dim=-1).max()
        devs.append((mean_body_deviation(se.errors().pos)[0], mean_body_deviation(sh.errors().pos)[0]))
        assert dq < np.radians(2.5) and dp < 0.01, (k, float(dq), float(dp))
        assert abs(devs[-1][0] - devs[-1][1]) < 0.003, (k, devs[-1])
    assert with_exo.episode_length_buf.item() == 25 and devs[-1][1] > 0.1  # no reset, and the motion was not trivial
    with_exo.close()
    human.close()


def test_snapshot_carries_the_exo_state(env):
    """An env snapshot (exact resume) holds the filter state, the previous torque and the hip history."""
    from uniexo.envs.snapshot import env_state_dict, load_env_state_dict

    env.reset()
    gen = torch.Generator().manual_seed(0)
    actions = [
        torch.cat([0.2 * torch.rand(2, 80, generator=gen), torch.randn(2, 2, generator=gen)], 1) for _ in range(6)
    ]
    for a in actions[:3]:
        env.step(a)
    saved = env_state_dict(env)
    assert {"action_manager._terms[exo].filter_state", "action_manager._terms[exo].history"} <= set(saved["tensors"])
    first = [{k: v.clone() for k, v in env.step(a)[0].items()} for a in actions[3:]]
    load_env_state_dict(env, saved)
    again = [env.step(a)[0] for a in actions[3:]]
    for x, y in zip(first, again):
        for k in ("exo", "exo_state", "proprio"):
            torch.testing.assert_close(x[k], y[k], rtol=0, atol=0)
