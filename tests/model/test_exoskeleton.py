"""The hip exoskeleton's placement and its coupling to the thigh (plain MuJoCo on the CPU).

Dynamic checks use the model suspended: the root free joint removed and the body raised so the
feet clear the floor, so each check isolates the hip and the device from balance and contacts.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from uniexo.model import exoskeleton as exo
from uniexo.model.assembly import ModelConfig, build_model, build_model_spec


def suspended(cfg: ModelConfig) -> mujoco.MjModel:
    spec = build_model_spec(cfg)
    spec.delete(spec.joint("root"))
    spec.body("Full Body").pos = [0.0, 0.0, 1.5]
    return spec.compile()


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model(ModelConfig())


@pytest.fixture(scope="module")
def hung() -> tuple[mujoco.MjModel, mujoco.MjModel]:
    """(exo, human-only) suspended models."""
    return suspended(ModelConfig()), suspended(ModelConfig(exo_enabled=False))


def qpos(m, d, name):
    return float(d.qpos[m.jnt_qposadr[m.joint(name).id]])


def assert_coaxial(m, d, side):
    jf, jh = m.joint(f"exo_flexion_{side}").id, m.joint(f"hip_flexion_{side}").id
    a_exo, a_hip = d.xaxis[jf], d.xaxis[jh]
    angle = np.degrees(np.arccos(np.clip(abs(a_exo @ a_hip), -1, 1)))
    offset = d.xanchor[jh] - d.xanchor[jf]
    distance = np.linalg.norm(offset - (offset @ a_exo) * a_exo)  # hip centre to the exo axis line
    assert angle < 1.0 and distance < 1e-3, (side, angle, distance)


def test_device_parts_masses_and_attachment(model):
    geo = ModelConfig().geometry
    belt = model.body(exo.BELT_BODY)
    assert model.body(int(belt.parentid[0])).name == "pelvis" and belt.jntnum[0] == 0
    assert model.body_mass[belt.id] == pytest.approx(geo.belt_mass) == pytest.approx(1.23)
    for s in exo.SIDES:
        assert model.body(f"exo_motor_{s}").mass[0] == pytest.approx(0.90)
        assert model.body(f"exo_link_{s}").mass[0] + model.body(f"exo_cuff_{s}").mass[0] == pytest.approx(0.60)
        eq = model.equality(f"exo_cuff_{s}")
        assert eq.type[0] == mujoco.mjtEq.mjEQ_CONNECT
        assert model.body(int(eq.obj2id[0])).name == f"femur_{s}"
        assert model.joint(f"exo_slide_{s}").type[0] == mujoco.mjtJoint.mjJNT_SLIDE
    exo_geoms = [g for g in range(model.ngeom) if model.body(int(model.geom_bodyid[g])).name in exo.EXO_BODIES]
    assert len(exo_geoms) >= 11
    assert all(model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0 for g in exo_geoms)


@pytest.mark.parametrize("side", exo.SIDES)
def test_exo_flexion_axis_is_coaxial_with_the_hip_at_rest(model, side):
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    assert_coaxial(model, d, side)
    # and lies lateral of the hip, outside the thigh
    jf, jh = model.joint(f"exo_flexion_{side}").id, model.joint(f"hip_flexion_{side}").id
    assert 0.10 < np.linalg.norm(d.xanchor[jf] - d.xanchor[jh]) < 0.2


def test_pose_solve_satisfies_the_cuff_for_random_hip_poses(model):
    d = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    # locomotion's hip range; the chain follows hip abduction up to about 0.6 rad (docs/model.md)
    ranges = {"hip_flexion": (-0.5, 1.6), "hip_adduction": (-0.5, 0.5), "hip_rotation": (-0.7, 0.7)}
    for _ in range(20):
        mujoco.mj_resetData(model, d)
        for name, (lo, hi) in ranges.items():
            for s in exo.SIDES:
                d.qpos[model.jnt_qposadr[model.joint(f"{name}_{s}").id]] = rng.uniform(lo, hi)
        quat = rng.normal(size=4)
        d.qpos[3:7] = quat / np.linalg.norm(quat)
        exo.set_exo_pose(model, d)
        kin = exo.exo_kinematics(model)
        for s in exo.SIDES:
            femur = model.body(f"femur_{s}").id
            target = d.xpos[femur] + d.xmat[femur].reshape(3, 3) @ kin[s].femur_anchor
            assert np.linalg.norm(d.xpos[model.body(f"exo_cuff_{s}").id] - target) < 1e-9
            # the strap centre sits on the femur axis, so exo flexion equals hip flexion exactly
            assert qpos(model, d, f"exo_flexion_{s}") == pytest.approx(qpos(model, d, f"hip_flexion_{s}"), abs=1e-9)
            assert_coaxial(model, d, s)


def test_pose_solve_runs_batched_in_torch(model):
    torch = pytest.importorskip("torch")
    kin = exo.exo_kinematics(model)["r"]
    points = np.array([[-0.06, -0.25, 0.09], [-0.1, -0.26, 0.05], [0.05, -0.24, 0.08]])
    ref = exo.solve_exo_joints(kin, points)
    out = exo.solve_exo_joints(kin, torch.tensor(points, dtype=torch.float64))
    for a, b in zip(ref, out):
        assert isinstance(b, torch.Tensor)
        np.testing.assert_allclose(b.numpy(), a, atol=1e-12)


def _hold(m, steps, ctrl=None, qfrc=None, excitation=None):
    """Simulate `steps` physics steps from qpos0; return the trajectory of named coordinates."""
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    names = [
        "hip_flexion_r",
        "hip_adduction_r",
        "hip_rotation_r",
        "knee_angle_r",
        "ankle_angle_r",
        "hip_flexion_l",
        "hip_adduction_l",
        "hip_rotation_l",
        "knee_angle_l",
        "ankle_angle_l",
    ]
    out = []
    for i in range(steps):
        if ctrl:
            for name, value in ctrl.items():
                d.ctrl[m.actuator(name).id] = value
        if qfrc:
            for name, value in qfrc.items():
                d.qfrc_applied[m.jnt_dofadr[m.joint(name).id]] = value
        if excitation is not None:
            d.ctrl[:80] = excitation(i * m.opt.timestep)
        mujoco.mj_step(m, d)
        assert np.all(np.isfinite(d.qpos))
        out.append([qpos(m, d, n) for n in names])
    return np.array(out), d


@pytest.mark.parametrize("side", exo.SIDES)
def test_hip_ab_adduction_is_not_locked(hung, side):
    m_exo, m_human = hung
    moment = {f"hip_adduction_{side}": 20.0}
    with_exo, _ = _hold(m_exo, 150, qfrc=moment)
    without, _ = _hold(m_human, 150, qfrc=moment)
    col = 1 if side == "r" else 6
    moved_exo, moved_human = with_exo[-1, col] - with_exo[0, col], without[-1, col] - without[0, col]
    assert abs(moved_human) > 0.2  # the moment moves the hip a lot in 0.5 s ...
    assert moved_exo == pytest.approx(moved_human, rel=0.1)  # ... and the exo hardly resists it


@pytest.mark.parametrize("side", exo.SIDES)
def test_motor_torque_flexes_the_hip_and_the_exo_follows(hung, side):
    m = hung[0]
    steps = 90  # 0.3 s
    base, _ = _hold(m, steps)
    flexed, d = _hold(m, steps, ctrl={f"exo_motor_{side}": 10.0})
    extended, _ = _hold(m, steps, ctrl={f"exo_motor_{side}": -10.0})
    col = 0 if side == "r" else 5
    assert flexed[-1, col] - base[-1, col] > 0.1
    assert extended[-1, col] - base[-1, col] < -0.1
    # the torque reaches the thigh through the cuff: the two flexion angles move together
    assert qpos(m, d, f"exo_flexion_{side}") == pytest.approx(qpos(m, d, f"hip_flexion_{side}"), abs=np.radians(0.5))
    assert_coaxial(m, d, side)


def test_zero_torque_exo_does_not_change_the_motion(hung):
    """A fixed open-loop excitation for 1 s, suspended: the hip/knee/ankle trajectories with a
    zero-torque exo stay within 1.5 deg (0.3 deg on average) of the human-only model's. The pelvis
    is fixed, so the belt and motor masses cannot act; what remains is the links and cuffs that
    the thighs carry and the cuff's compliance."""
    m_exo, m_human = hung
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, 80)

    def excitation(t):
        return 0.3 + 0.3 * np.sin(2 * np.pi * t + phase)

    with_exo, _ = _hold(m_exo, 300, ctrl={"exo_motor_l": 0.0, "exo_motor_r": 0.0}, excitation=excitation)
    without, _ = _hold(m_human, 300, excitation=excitation)
    assert np.ptp(without, axis=0).min() > 0.3  # the excitation really moves every joint
    diff = np.abs(with_exo - without)
    assert diff.max() < np.radians(1.5) and diff.mean() < np.radians(0.3), np.degrees(diff.max(axis=0))


def test_batched_strap_points_match_the_per_env_helper(model):
    d = mujoco.MjData(model)
    d.qpos[3:7] = [0.8, 0.2, -0.1, 0.5]
    d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
    d.qpos[model.jnt_qposadr[model.joint("hip_flexion_l").id]] = 0.6
    d.qpos[model.jnt_qposadr[model.joint("hip_adduction_l").id]] = -0.2
    mujoco.mj_kinematics(model, d)
    kin = exo.exo_kinematics(model)
    expected = exo.strap_points_in_pelvis(model, d, kin)["l"]
    p, f = model.body("pelvis").id, model.body("femur_l").id
    batch = exo.strap_in_pelvis_batched(
        np.stack([d.xpos[p]] * 2),
        np.stack([d.xmat[p].reshape(3, 3)] * 2),
        np.stack([d.xpos[f]] * 2),
        np.stack([d.xmat[f].reshape(3, 3)] * 2),
        kin["l"].femur_anchor,
    )
    np.testing.assert_allclose(batch, np.stack([expected] * 2), atol=1e-12)
    flexion, _, _ = exo.solve_exo_joints(kin["l"], batch)
    np.testing.assert_allclose(flexion, 0.6, atol=1e-9)
