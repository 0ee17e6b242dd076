"""MyoLeg as myo-sim ships it: the names the project indexes it by must exist and mean what they say."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from uniexo.model import myoleg


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return myoleg.myoleg_model()


def test_layout_matches_the_documented_counts(model):
    assert (model.nq, model.nv, model.nu, model.ntendon) == (35, 34, 80, 80)
    assert model.joint(0).name == myoleg.ROOT_JOINT and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert tuple(model.joint(i).name for i in range(1, model.njnt)) == myoleg.JOINT_NAMES
    assert len(myoleg.muscle_names(model)) == myoleg.NUM_MUSCLES == 80
    for name in myoleg.TRACKED_BODIES + myoleg.FOOT_BODIES:
        model.body(name)  # raises KeyError if missing


def test_knee_couplings_are_polynomials_of_the_knee_flexion(model):
    polys = myoleg.knee_coupling_polynomials(model)
    assert set(polys) == set(myoleg.COUPLED_KNEE_JOINTS)
    assert {driver for driver, _ in polys.values()} == set(myoleg.KNEE_FLEXION_JOINTS)
    # the patella coordinate moves a lot over the knee's range, the others little
    driver, coeffs = polys["knee_angle_beta_rotation1_r"]
    values = myoleg.coupled_knee_values(np.array([0.0, 1.5]), coeffs)
    assert driver == "knee_angle_r" and abs(values[1] - values[0]) > 0.5


def _hip_moment_arms(model, side):
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    moment = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    flex = model.jnt_dofadr[model.joint(f"hip_flexion_{side}").id]
    add = model.jnt_dofadr[model.joint(f"hip_adduction_{side}").id]
    return moment[:, flex], moment[:, add]


@pytest.mark.parametrize("side", ["l", "r"])
def test_sagittal_hip_muscles_flex_or_extend_the_hip(model, side):
    names = [n for n in myoleg.SAGITTAL_HIP_MUSCLES if n.endswith(f"_{side}")]
    assert len(names) == 11 and len(myoleg.SAGITTAL_HIP_MUSCLES) == 22
    flex_arm, _ = _hip_moment_arms(model, side)
    ids = myoleg.actuator_indices(model, tuple(names))
    # every one has at least 1.5 cm of hip flexion moment arm at qpos0 ...
    assert np.all(np.abs(flex_arm[ids]) > 0.015), dict(zip(names, flex_arm[ids]))
    # ... flexors shorten with flexion (negative dL/dq), extensors lengthen
    flexors = myoleg.actuator_indices(model, tuple(n for n in myoleg.HIP_FLEXOR_MUSCLES if n.endswith(side)))
    extensors = myoleg.actuator_indices(model, tuple(n for n in myoleg.HIP_EXTENSOR_MUSCLES if n.endswith(side)))
    assert np.all(flex_arm[flexors] < 0) and np.all(flex_arm[extensors] > 0)


def test_left_out_hip_muscles_act_mainly_in_the_frontal_plane(model):
    flex_arm, add_arm = _hip_moment_arms(model, "r")
    for name in ("glmed1_r", "glmed2_r", "glmin1_r", "glmin2_r", "addmagMid_r", "grac_r"):
        i = model.actuator(name).id
        assert abs(add_arm[i]) > 1.5 * abs(flex_arm[i]), name
