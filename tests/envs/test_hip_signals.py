"""Hip signals: the net moment against gravity-only statics on a held pose (plain MuJoCo and MuJoCo-Warp),
against mj_inverse with exact accelerations, and gait events on hand-made contact sequences."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytestmark = pytest.mark.filterwarnings("ignore")


def _set_joint(model, q, name, value):
    q[model.jnt_qposadr[model.joint(name).id]] = value


def _legal_pose(model, q, hips=(0.4, -0.2), knees=(0.5, 0.8)):
    from uniexo.model.myoleg import coupled_knee_values, knee_coupling_polynomials

    for leg, hf, kn in zip("lr", hips, knees):
        _set_joint(model, q, f"hip_flexion_{leg}", hf)
        _set_joint(model, q, f"knee_angle_{leg}", kn)
    for q1, (q2, c) in knee_coupling_polynomials(model).items():
        _set_joint(model, q, q1, coupled_knee_values(q[model.jnt_qposadr[model.joint(q2).id]], c))
    return q


def _subtree(model, body):
    def ancestors(i):
        out = [i]
        while i:
            i = int(model.body_parentid[i])
            out.append(i)
        return out

    return [i for i in range(model.nbody) if body in ancestors(i)]


def _gravity_statics(model, data, joint):
    """What the hip must produce to hold its distal segments still: -axis . sum_b (c_b - anchor) x m_b g."""
    j = model.joint(joint).id
    tau = sum(
        np.cross(data.xipos[b] - data.xanchor[j], model.body_mass[b] * model.opt.gravity)
        for b in _subtree(model, int(model.jnt_bodyid[j]))
    )
    return -float(data.xaxis[j] @ tau)


@pytest.fixture(scope="module")
def held_pose():
    """MyoLeg with the pelvis fixed in the air (no free joint, no contacts), legs held still by muscle
    activations from a bounded least-squares fit of mj_inverse's statics; what the muscles cannot supply at
    the knees and feet comes from an applied force there (never at the hips). Forward dynamics is then static."""
    import mujoco
    from scipy.optimize import lsq_linear

    from uniexo.model.myoleg import load_myoleg_spec

    spec = load_myoleg_spec()
    spec.delete(spec.joint("root"))
    model = spec.compile()
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(model)
    q = _legal_pose(model, model.qpos0.copy())

    def qfrc_actuator(act):
        data.qpos[:], data.qvel[:], data.act[:] = q, 0.0, act
        mujoco.mj_forward(model, data)
        return data.qfrc_actuator.copy()

    base = qfrc_actuator(np.zeros(model.na))
    gains = np.stack([qfrc_actuator(np.eye(model.na)[i]) - base for i in range(model.na)], axis=1)
    data.qpos[:], data.qvel[:], data.qacc[:] = q, 0.0, 0.0
    mujoco.mj_inverse(model, data)
    needed = data.qfrc_inverse.copy()
    act = lsq_linear(gains, needed - base, bounds=(0.0, 1.0)).x
    hips = [int(model.jnt_dofadr[model.joint(f"hip_flexion_{leg}").id]) for leg in "lr"]
    rest = needed - (gains @ act + base)
    assert np.abs(rest[hips]).max() < 1e-6, "muscles alone hold the hips"
    rest[hips] = 0.0
    data.qpos[:], data.qvel[:], data.act[:], data.ctrl[:] = q, 0.0, act, act
    data.qfrc_applied[:] = rest
    mujoco.mj_forward(model, data)
    assert np.abs(data.qacc).max() < 1e-6, "the pose is static"
    return model, data


def test_net_moment_of_a_held_pose_is_the_gravity_statics(held_pose):
    from uniexo.envs.hip_signals import HipIndex, hip_net_moment

    model, data = held_pose
    index = HipIndex.from_model(model)
    moment = hip_net_moment(torch.from_numpy(data.qfrc_actuator), torch.from_numpy(data.qfrc_passive), index)
    statics = [_gravity_statics(model, data, f"hip_flexion_{leg}") for leg in "lr"]
    np.testing.assert_allclose(moment.numpy(), statics, rtol=1e-6)
    assert statics[0] > 1.0 and statics[1] < -1.0  # l flexed 0.4 rad: leg forward, needs flexion; r extended


def test_net_moment_reads_the_same_from_mujoco_warp_after_the_refresh(held_pose):
    import mujoco_warp as mjwarp
    import warp as wp

    from uniexo.envs.hip_signals import HipIndex, hip_net_moment
    from uniexo.envs.physics import kinematic_refresh

    model, data = held_pose
    with wp.ScopedDevice("cpu"):
        m = mjwarp.put_model(model)
        d = mjwarp.put_data(model, data, nworld=2, nconmax=8, njmax=64)
        d.qfrc_passive.zero_()
        d.qfrc_actuator.zero_()
        kinematic_refresh(m, d)
        mjwarp.passive(m, d)
        moment = hip_net_moment(wp.to_torch(d.qfrc_actuator), wp.to_torch(d.qfrc_passive), HipIndex.from_model(model))
    assert moment.shape == (2, 2)
    statics = [_gravity_statics(model, data, f"hip_flexion_{leg}") for leg in "lr"]
    np.testing.assert_allclose(moment.numpy(), [statics, statics], rtol=1e-4)


def test_net_moment_equals_inverse_dynamics_with_exact_accelerations():
    """A moving, loaded state (free root, feet on the floor): mj_inverse with the forward accelerations gives
    back what the muscles and passive forces produce, so the definitions agree where qacc is known."""
    import mujoco

    from uniexo.envs.hip_signals import HipIndex, hip_net_moment, inverse_dynamics_hip_moment
    from uniexo.model.assembly import ModelConfig, build_model

    model = build_model(ModelConfig(exo_enabled=False))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    q = _legal_pose(model, model.qpos0.copy(), hips=(0.2, -0.1), knees=(0.2, 0.1))
    q[2] = 0.93  # feet on the floor
    data.qpos[:] = q
    data.qvel[:] = rng.normal(0, 0.5, model.nv)
    data.act[:] = rng.uniform(0, 0.5, model.na)
    mujoco.mj_forward(model, data)
    assert data.ncon > 0
    index = HipIndex.from_model(model)
    ours = hip_net_moment(torch.from_numpy(data.qfrc_actuator), torch.from_numpy(data.qfrc_passive), index).numpy()
    inv = inverse_dynamics_hip_moment(model, data.qpos[None], data.qvel[None], data.qacc[None], index)[0]
    np.testing.assert_allclose(inv, ours, atol=1e-5 * max(1.0, np.abs(ours).max()))
    assert np.abs(data.qfrc_passive[index.dof_adr.numpy()]).max() > 0  # the damping part is exercised


def test_index_finds_the_entity_prefixed_model_and_rejects_a_hip_motor():
    import mujoco

    from uniexo.envs.hip_signals import HipIndex
    from uniexo.model.myoleg import load_myoleg_spec

    model = load_myoleg_spec().compile()
    index = HipIndex.from_model(model)
    assert [model.joint(int(j)).name for j in model.dof_jntid[index.dof_adr.numpy()]] == [
        "hip_flexion_l",
        "hip_flexion_r",
    ]
    assert index.touch_adr.shape == (2, 2)
    spec = load_myoleg_spec()
    spec.add_actuator(name="hip_motor", target="hip_flexion_l", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    with pytest.raises(ValueError, match="hip_motor"):
        HipIndex.from_model(spec.compile())


def test_foot_contact_is_foot_or_toes_above_threshold():
    from uniexo.envs.hip_signals import HipIndex, foot_contact

    index = HipIndex(torch.tensor([0, 1]), torch.tensor([0, 1]), torch.tensor([[2, 3], [0, 1]]))  # l: 2,3  r: 0,1
    sensors = torch.tensor([[0.0, 5.0, 0.0, 0.5], [2.0, 0.0, 1.5, 0.0]])
    assert foot_contact(sensors, index).tolist() == [[False, True], [True, True]]


def test_touchdowns_skip_chatter_and_gait_phase_spans_complete_strides():
    from uniexo.envs.hip_signals import gait_phase, touchdowns

    c = torch.tensor([0, 0, 1, 1, 1, 0, 1, 0, 0, 1, 1, 0, 0, 0, 1, 1], dtype=torch.bool)
    assert touchdowns(c, 1).nonzero().flatten().tolist() == [2, 6, 9, 14]
    assert touchdowns(c, 2).nonzero().flatten().tolist() == [2, 9, 14]  # a 1-step lift is chatter
    phase = gait_phase(c, 2)
    assert torch.isnan(phase[:2]).all() and torch.isnan(phase[14:]).all()
    torch.testing.assert_close(phase[2:9], torch.arange(7, dtype=torch.float64) / 7)
    torch.testing.assert_close(phase[9:14], torch.arange(5, dtype=torch.float64) / 5)
    both = gait_phase(torch.stack([c, torch.roll(c, 3)], dim=1), 2)  # trailing batch dims
    torch.testing.assert_close(both[:, 0], phase, equal_nan=True)


def test_inverse_dynamics_on_states_recorded_at_the_physics_rate_matches_with_discrete_accelerations():
    """Recorded every 300 Hz Euler step, (v_next - v) / h with mjENBL_INVDISCRETE is the step's exact acceleration:
    mj_inverse then gives the forward moment back on a falling, kicking body (contacts made and broken)."""
    import mujoco

    from uniexo.envs.hip_signals import HipIndex, hip_net_moment, inverse_dynamics_hip_moment
    from uniexo.model.assembly import ModelConfig, build_model

    model = build_model(ModelConfig(exo_enabled=False, integrator="euler"))
    data = mujoco.MjData(model)
    data.qpos[:] = _legal_pose(model, model.qpos0.copy(), hips=(0.2, -0.1), knees=(0.2, 0.1))
    data.qpos[2] = 0.93
    rng = np.random.default_rng(1)
    index = HipIndex.from_model(model)
    qpos, qvel, ours = [], [], []
    for k in range(40):
        data.ctrl[:] = rng.uniform(0, 0.4, model.nu) if k % 10 == 0 else data.ctrl
        mujoco.mj_forward(model, data)
        qpos.append(data.qpos.copy())
        qvel.append(data.qvel.copy())
        ours.append(hip_net_moment(torch.from_numpy(data.qfrc_actuator), torch.from_numpy(data.qfrc_passive), index))
        mujoco.mj_step(model, data)
    qpos, qvel, ours = np.array(qpos), np.array(qvel), torch.stack(ours).numpy()
    qacc = np.diff(qvel, axis=0) / model.opt.timestep
    inv = inverse_dynamics_hip_moment(model, qpos[:-1], qvel[:-1], qacc, index, discrete=True)
    # to the forward constraint solver's tolerance (10 Newton iterations; mj_inverse's contact forces are exact)
    np.testing.assert_allclose(inv, ours[:-1], atol=1e-3 * np.abs(ours).max())
    continuous = inverse_dynamics_hip_moment(model, qpos[:-1], qvel[:-1], qacc, index)
    worst = np.abs(inv - ours[:-1]).max()
    assert np.abs(continuous - ours[:-1]).max() > 10 * worst  # the Euler step's implicit damping is what differs
    assert not model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_INVDISCRETE  # the caller's model is untouched


DEVICES = ["cpu"] + (["cuda:0"] if torch.cuda.is_available() else [])


@pytest.mark.parametrize("device", DEVICES)
def test_read_hip_signals_on_the_env_equals_a_full_forward_at_the_same_state(device):
    """After env.step (the task's cheap refresh, deferred; CUDA graphs on the GPU) the signals equal those of a
    full mjwarp.forward at the same state, so the stale passive forces of the last substep are not what is read."""
    import mujoco_warp as mjwarp
    import warp as wp

    from uniexo.envs.hip_signals import read_hip_signals
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.motion.synthetic.reference import synthetic_clip

    clips = [
        synthetic_clip("walk_a", 1.0, speed=1.0, skill="walk"),
        synthetic_clip("run_b", 1.0, speed=2.5, skill="run"),
    ]
    env = make_imitation_env(ImitationTaskConfig(num_envs=3, device=device, seed=2, episode_length_s=5.0), clips)
    try:
        with torch.inference_mode():
            env.reset()
            gen = torch.Generator().manual_seed(0)
            for _ in range(4):
                env.step(torch.rand(3, 80, generator=gen).to(device))
            s = read_hip_signals(env)
            angle, vel, moment = s.angle.clone(), s.velocity.clone(), s.moment.clone()
            assert s.contact.shape == (3, 2) and s.contact.dtype == torch.bool
            with wp.ScopedDevice(env.sim.wp_device):
                mjwarp.forward(env.sim.wp_model, env.sim.wp_data)
            d, index = env.sim.data, env._hip_index
            full = d.qfrc_actuator[:, index.dof_adr] + d.qfrc_passive[:, index.dof_adr]
            torch.testing.assert_close(moment, full, rtol=1e-4, atol=1e-4)
            torch.testing.assert_close(angle, d.qpos[:, index.qpos_adr])
            torch.testing.assert_close(vel, d.qvel[:, index.dof_adr])
            assert moment.abs().max() > 0.1  # excited muscles: a real moment
    finally:
        env.close()
