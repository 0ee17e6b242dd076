"""The batched reset solve of the exo's passive joints (plain MuJoCo on the CPU): the femur chain is MuJoCo's,
the joints are `set_exo_pose`'s, and the cuffs start with neither a position nor a velocity violation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from uniexo.envs.exo.pose import ExoPoseSolver, femur_chain, femur_in_pelvis
from uniexo.model import exoskeleton as exo
from uniexo.model.assembly import ModelConfig, build_model

RANGES = {"hip_flexion": (-0.5, 1.6), "hip_adduction": (-0.5, 0.5), "hip_rotation": (-0.7, 0.7)}


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model(ModelConfig())


def _random_pose(model, d, rng):
    mujoco.mj_resetData(model, d)
    quat = rng.normal(size=4)
    d.qpos[3:7] = quat / np.linalg.norm(quat)
    for name, (lo, hi) in RANGES.items():
        for s in exo.SIDES:
            j = model.joint(f"{name}_{s}")
            d.qpos[model.jnt_qposadr[j.id]] = rng.uniform(lo, hi)
            d.qvel[model.jnt_dofadr[j.id]] = rng.uniform(-4, 4)
    d.qvel[:6] = rng.normal(size=6)


def test_femur_chain_is_mujocos_kinematics(model):
    d = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(10):
        _random_pose(model, d, rng)
        mujoco.mj_kinematics(model, d)
        p = model.body("pelvis").id
        rp = d.xmat[p].reshape(3, 3)
        for s in exo.SIDES:
            f = model.body(f"femur_{s}").id
            q = [d.qpos[model.jnt_qposadr[model.joint(f"{j}_{s}").id]] for j in RANGES]
            pos, rot = femur_in_pelvis(femur_chain(model, s), torch.tensor(q, dtype=torch.float64))
            np.testing.assert_allclose(pos.numpy(), rp.T @ (d.xpos[f] - d.xpos[p]), atol=1e-12)
            np.testing.assert_allclose(rot.numpy(), rp.T @ d.xmat[f].reshape(3, 3), atol=1e-12)


def test_reset_solve_equals_set_exo_pose_and_leaves_the_cuffs_unstrained(model):
    solver = ExoPoseSolver(model, model, "", "cpu")
    rng = np.random.default_rng(1)
    d, ref = mujoco.MjData(model), mujoco.MjData(model)
    cuff_rows = [i for i in range(model.neq) if model.equality(i).name in exo.EXO_CUFF_EQUALITIES]
    assert len(cuff_rows) == 2
    for _ in range(10):
        _random_pose(model, d, rng)
        ref.qpos[:], ref.qvel[:] = d.qpos, d.qvel
        exo.set_exo_pose(model, ref)  # the per-env C reference
        qpos, qvel = solver.solve(torch.tensor(d.qpos)[None], torch.tensor(d.qvel)[None])
        d.qpos[solver.exo_q.numpy()] = qpos[0].numpy()
        d.qvel[solver.exo_v.numpy()] = qvel[0].numpy()
        np.testing.assert_allclose(d.qpos, ref.qpos, atol=1e-9)
        mujoco.mj_forward(model, d)
        rows = np.isin(d.efc_id, cuff_rows) & (d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        assert rows.sum() == 6  # two connects, 3 rows each
        assert np.abs(d.efc_pos[rows]).max() < 1e-9  # the strap centre is on the femur's anchor ...
        assert np.abs(d.efc_vel[rows]).max() < 1e-6  # ... and moves with it (m/s), so nothing snaps at step one
        d.qvel[solver.exo_v.numpy()] = 0.0  # without the velocities the cuff would start straining
        mujoco.mj_forward(model, d)
        assert np.abs(d.efc_vel[rows]).max() > 1e-2
