"""The assembled simulation model: options, floor, the exo switch and the config's validation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from uniexo.errors import InputError
from uniexo.model import assembly
from uniexo.model.assembly import ModelConfig, build_model, build_model_spec
from uniexo.model.myoleg import JOINT_NAMES, myoleg_model
from uniexo.typed_config import build


@pytest.fixture(scope="module")
def exo_model() -> mujoco.MjModel:
    return build_model(ModelConfig())


@pytest.fixture(scope="module")
def human_model() -> mujoco.MjModel:
    return build_model(ModelConfig(exo_enabled=False))


@pytest.mark.parametrize("exo", [True, False])
def test_physics_options_are_300_hz_sparse_newton(exo):
    m = build_model(ModelConfig(exo_enabled=exo))
    assert m.opt.timestep == pytest.approx(1 / 300)
    assert m.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert (m.opt.iterations, m.opt.ls_iterations) == (10, 20)


def test_floor_is_the_only_world_geom_at_zero_height_with_friction(human_model):
    m = human_model
    world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
    assert [m.geom(g).name for g in world] == [assembly.FLOOR_GEOM]
    floor = m.geom(assembly.FLOOR_GEOM)
    assert floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE and floor.pos[2] == 0.0
    np.testing.assert_allclose(floor.friction, ModelConfig().floor_friction)
    assert floor.contype[0] == 1 and floor.conaffinity[0] == 1


@pytest.mark.parametrize("exo", [False, True])
def test_feet_land_on_the_floor_at_z0(exo):
    cfg = ModelConfig(exo_enabled=exo, floor_friction=(0.8, 0.005, 0.0001))
    m = build_model(cfg)
    d = mujoco.MjData(m)
    d.qpos[2] = 0.95
    for _ in range(60):  # 0.2 s of falling: the feet must hit the floor at z = 0, not z = -0.4
        mujoco.mj_step(m, d)
    floor = m.geom(assembly.FLOOR_GEOM).id
    assert any(floor in (c.geom1, c.geom2) for c in d.contact[: d.ncon])
    assert d.qpos[2] > 0.7 and np.all(np.isfinite(d.qpos))
    assert m.geom(assembly.FLOOR_GEOM).friction[0] == pytest.approx(0.8)


def test_human_only_model_is_stock_myoleg_but_for_world_and_options(human_model):
    stock, m = myoleg_model(), human_model
    assert (m.nq, m.nv, m.nu, m.nbody, m.ntendon, m.neq, m.njnt) == (
        stock.nq,
        stock.nv,
        stock.nu,
        stock.nbody,
        stock.ntendon,
        stock.neq,
        stock.njnt,
    )
    np.testing.assert_allclose(m.body_mass, stock.body_mass)
    np.testing.assert_allclose(m.actuator_gainprm, stock.actuator_gainprm)
    np.testing.assert_allclose(m.jnt_range, stock.jnt_range)
    assert tuple(m.joint(i).name for i in range(1, m.njnt)) == JOINT_NAMES
    assert m.npair == stock.npair  # the legs' own contact pairs are kept


def test_exo_model_adds_4_23_kg_and_two_motors(exo_model, human_model):
    m = exo_model
    assert m.body_subtreemass[0] - human_model.body_subtreemass[0] == pytest.approx(assembly.EXO_TOTAL_MASS, abs=1e-9)
    assert ModelConfig().geometry.total_mass == pytest.approx(assembly.EXO_TOTAL_MASS)
    assert m.nu == 82
    assert [m.actuator(i).name for i in range(m.nu)][:80] == [human_model.actuator(i).name for i in range(80)]
    assert [m.actuator(80).name, m.actuator(81).name] == list(assembly.exo_actuator_names())
    for name, joint in zip(assembly.exo_actuator_names(), assembly.exo_joint_names()):
        a = m.actuator(name)
        assert a.trntype[0] == mujoco.mjtTrn.mjTRN_JOINT and m.joint(int(a.trnid[0])).name == joint
        np.testing.assert_allclose(a.gear[0], 1.0)
        np.testing.assert_allclose(a.ctrlrange, [-15.0, 15.0])
        np.testing.assert_allclose(a.forcerange, [-25.0, 25.0])
    assert len(assembly.hip_flexion_joint_names()) == len(assembly.exo_joint_names()) == 2


@pytest.mark.parametrize(("tau_max", "ctrl", "expected"), [(15.0, 40.0, 15.0), (25.0, -40.0, -25.0), (15.0, 7.5, 7.5)])
def test_motor_torque_is_clamped_to_tau_max(tau_max, ctrl, expected):
    m = build_model(ModelConfig(tau_max=tau_max))
    d = mujoco.MjData(m)
    d.ctrl[m.actuator("exo_motor_r").id] = ctrl
    mujoco.mj_forward(m, d)
    assert d.actuator_force[m.actuator("exo_motor_r").id] == pytest.approx(expected)
    assert d.qfrc_actuator[m.jnt_dofadr[m.joint("exo_flexion_r").id]] == pytest.approx(expected)


def test_mjlab_options_leave_the_model_unchanged(exo_model):
    from mjlab.sim import MujocoCfg

    m = build_model(ModelConfig())
    MujocoCfg(**assembly.mjlab_mujoco_kwargs(ModelConfig())).apply(m)
    for key in ("timestep", "integrator", "solver", "jacobian", "cone", "iterations", "ls_iterations", "tolerance"):
        assert getattr(m.opt, key) == getattr(exo_model.opt, key), key


def test_spec_is_fresh_and_editable():
    a, b = build_model_spec(ModelConfig()), build_model_spec(ModelConfig())
    a.body("exo_belt").add_geom().size = [0.01, 0, 0]
    assert a.compile().ngeom == b.compile().ngeom + 1


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"tau_max": 30.0}, "tau_max"),
        ({"tau_max": 0.0}, "tau_max"),
        ({"timestep": 0.05}, "timestep"),
        ({"cuff_solref": (0.002, 1.0)}, "cuff_solref"),
        ({"floor_friction": (-1.0, 0.0, 0.0)}, "floor_friction"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(InputError) as err:
        ModelConfig(**kwargs)
    assert err.value.field == field


def test_from_dict_round_trip_and_unknown_keys():
    cfg = build(
        ModelConfig,
        {"exo_enabled": False, "tau_max": 12.0, "cuff_solref": [0.02, 1.0], "geometry": {"belt_pad_mass": 0.55}},
        where="params.yaml:model",
    )
    assert cfg.tau_max == 12.0 and cfg.cuff_solref == (0.02, 1.0) and not cfg.exo_enabled
    with pytest.raises(InputError, match="params.yaml:model") as err:
        build(ModelConfig, {"tau_maxx": 1.0}, where="params.yaml:model")
    assert err.value.field == "tau_maxx"


def test_the_spec_mjlab_gets_leaves_its_options_to_mujococfg():
    """Options left on the entity spec made mjlab warn at attach and compile, and MuJoCo print a conflict."""
    from mjlab.sim import MujocoCfg
    from mjlab.utils.spec import non_default_option_fields

    cfg = ModelConfig(timestep=1.0 / 250.0, iterations=7)
    spec = build_model_spec(cfg)
    assert set(non_default_option_fields(spec.option)) >= {"timestep", "iterations", "jacobian"}
    assert non_default_option_fields(assembly.without_options(spec).option) == []
    model = spec.compile()
    MujocoCfg(**assembly.mjlab_mujoco_kwargs(cfg)).apply(model)  # what mjlab's Simulation does with them
    assert model.opt.timestep == pytest.approx(1.0 / 250.0) and model.opt.iterations == 7
    assert model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
