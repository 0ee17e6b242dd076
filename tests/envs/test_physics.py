"""The cheap post-step refresh reproduces what observations read from a full mjwarp.forward."""

import numpy as np
import pytest

pytestmark = pytest.mark.filterwarnings("ignore")


def test_kinematic_refresh_matches_full_forward():
    import mujoco
    import mujoco_warp as mjwarp
    import warp as wp

    from uniexo.envs.physics import kinematic_refresh
    from uniexo.model.assembly import ModelConfig, build_model

    mjm = build_model(ModelConfig(exo_enabled=False))
    mjd = mujoco.MjData(mjm)
    rng = np.random.default_rng(1)
    mjd.qpos[:] = mjm.qpos0
    mjd.qpos[7:] += rng.uniform(-0.1, 0.1, mjm.nq - 7)
    mjd.qvel[:] = rng.uniform(-0.5, 0.5, mjm.nv)
    mjd.act[:] = rng.uniform(0, 1, mjm.na)
    mjd.ctrl[:] = rng.uniform(0, 1, mjm.nu)
    with wp.ScopedDevice("cpu"):
        m = mjwarp.put_model(mjm)
        d = mjwarp.put_data(mjm, mjd, nworld=1, nconmax=32, njmax=192)
        kinematic_refresh(m, d)
        fields = (
            "xpos",
            "xquat",
            "cvel",
            "subtree_com",
            "ten_length",
            "ten_velocity",
            "actuator_length",
            "actuator_velocity",
            "actuator_force",
        )
        light = {f: getattr(d, f).numpy().copy() for f in fields}
        mjwarp.forward(m, d)
        for f in fields:
            np.testing.assert_allclose(light[f], getattr(d, f).numpy(), rtol=1e-5, atol=1e-5, err_msg=f)
    mujoco.mj_forward(mjm, mjd)
    np.testing.assert_allclose(light["actuator_force"][0], mjd.actuator_force, rtol=1e-3, atol=1e-2)
