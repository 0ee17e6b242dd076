"""Is the imitation task physically learnable? Five measurements on retargeted clips (standing and walking).

1. Reset consistency: at every frame of every clip (the poses reference state initialisation may start on) the
   signed distance of the foot collision geoms to the floor (negative: penetration) and how the clip's velocities
   agree with its poses' finite differences; then the env's own resets (`build_env`, random frames), the state they
   write, and the first 0.1 s under zero excitation and under a constant 0.1 (pelvis height, joint speeds, feet).
2. Root-held replay: the root body made a mocap body following the reference (a private copy of the model without
   the free joint), the 14 independent joints driven to it by a PD law on joint torques (`qfrc_applied`, gains
   scaled by each dof's effective inertia), muscles unexcited: the 7 tracked bodies' errors, foot penetration and
   the vertical contact force along the clip. A kinematically consistent reference tracks to millimetres with the
   feet touching, not pressing into, the floor.
3. Muscle capacity: `mj_inverse` on the reference (qpos and qvel of the clip, qacc by central differences, contacts
   off) gives the generalized forces the motion needs; the floor force is fitted at the foot points near the floor
   (non-negative, in the friction pyramid, `physics_checks.fit_contact_forces`) and what it cannot supply is the
   root's residual (dofs 0-5); the joints' share is then compared, at hip flexion, hip adduction, knee (with its
   7 coupled coordinates) and ankle, with the muscles' range at the pose (activation 0 to 1, at zero and at the
   reference velocity). MyoLeg's own soft contacts push only where a foot penetrates, so `mj_inverse` with them
   leaves about the body weight on the root wherever the reference's feet hover a millimetre above the floor.
4. Reward scales at the start: per-term rewards of an untrained policy (zero excitation; Gaussian around 0, std
   0.3, clamped) over the first steps of episodes, their length, and the termination that ends them.
5. Termination threshold and RSI: first-episode lengths at 0.3 / 0.5 / 1.0 m with random-frame and frame-0 starts.

  python -m benchmarks.learning_diagnosis --motion walk_cmu=/work/main/artifacts/gpu/cmu/train.parquet \
      --motion walk_syn=/work/main/artifacts/gpu/syn/train.parquet --motion stand:stand=<stand clips parquet> \
      --out benchmarks/results/learning_diagnosis.json

Pure helpers are in `uniexo.eval.physics_checks` (tests/eval/test_physics_checks.py). Plain MuJoCo (one thread)
for checks 1-3, the project's env on the CPU with the C engine for 1 (resets), 4 and 5.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.machine import code_commit, device_name
from uniexo.eval import physics_checks as pc
from uniexo.model.myoleg import (
    INDEPENDENT_JOINTS,
    JOINT_NAMES,
    TRACKED_BODIES,
    joint_dof_indices,
    joint_qpos_indices,
    knee_coupling_polynomials,
)
from uniexo.motion.schema import FPS, MotionClip, read_motion

log = logging.getLogger("learning_diagnosis")
DT = 1.0 / FPS
FOOT_BODY_PREFIXES = ("calcn_", "toes_")
MAIN_JOINTS = (
    "hip_flexion_r",
    "hip_flexion_l",
    "hip_adduction_r",
    "hip_adduction_l",
    "knee_angle_r",
    "knee_angle_l",
    "ankle_angle_r",
    "ankle_angle_l",
)
GRAVITY = 9.81
RIDGE = 0.1  # check 3's floor-force fit: ridge per point (fit_contact_forces), growing by 1 per RIDGE_GAP_M of gap
RIDGE_GAP_M = 0.005


# -- model helpers (plain MuJoCo) -------------------------------------------------------------------------


@dataclass
class ModelInfo:
    model: object
    foot_geoms: np.ndarray  # collision geoms of calcn_* / toes_*
    other_geoms: np.ndarray  # every other body collision geom
    floor: int
    tracked: np.ndarray  # body ids of TRACKED_BODIES
    qpos_adr: np.ndarray  # the 28 joints
    dof_adr: np.ndarray
    mass: float
    prefix: str


def model_info(model, prefix: str = "") -> ModelInfo:
    floor = model.geom(prefix + "floor").id
    foot, other = [], []
    for g in range(model.ngeom):
        if g == floor or not (model.geom_contype[g] or model.geom_conaffinity[g]):
            continue
        body = model.body(model.geom_bodyid[g]).name[len(prefix) :]
        (foot if body.startswith(FOOT_BODY_PREFIXES) else other).append(g)
    names = tuple(prefix + n for n in JOINT_NAMES)
    return ModelInfo(
        model=model,
        foot_geoms=np.array(foot),
        other_geoms=np.array(other),
        floor=floor,
        tracked=np.array([model.body(prefix + b).id for b in TRACKED_BODIES]),
        qpos_adr=np.array([model.jnt_qposadr[model.joint(n).id] for n in names]),
        dof_adr=np.array([model.jnt_dofadr[model.joint(n).id] for n in names]),
        mass=float(model.body_subtreemass[0]),
        prefix=prefix,
    )


def clearances(info: ModelInfo, data, geoms: np.ndarray) -> np.ndarray:
    """Signed distance (m) of each geom to the floor at the current kinematics (negative: penetration)."""
    import mujoco

    return np.array([mujoco.mj_geomDistance(info.model, data, int(g), info.floor, 1.0, None) for g in geoms])


def floor_normal_force(info: ModelInfo, data) -> float:
    """Sum of the vertical contact forces between the floor and the body (N), from the current efc_force."""
    import mujoco

    total, f = 0.0, np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if info.floor not in (c.geom1, c.geom2) or c.efc_address < 0:
            continue
        mujoco.mj_contactForce(info.model, data, i, f)
        total += abs(f[0] * c.frame[2])  # normal force times the normal's vertical component
    return total


def quat_rotate_inverse(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """R(q)^T v, (T, 4) wxyz and (T, 3)."""
    w, xyz = quat[:, :1], quat[:, 1:]
    t = 2.0 * np.cross(xyz, vec)
    return vec - w * t + np.cross(xyz, t)


def clip_states(clip: MotionClip, info: ModelInfo) -> tuple[np.ndarray, np.ndarray]:
    """(T, nq) qpos and (T, nv) qvel of the clip as the env's reset writes them (free-joint angular velocity in the
    body frame)."""
    m = info.model
    T = clip.num_frames
    qpos = np.tile(m.qpos0, (T, 1))
    qpos[:, 0:3], qpos[:, 3:7] = clip.root_pos, clip.root_quat
    qpos[:, info.qpos_adr] = clip.q
    qvel = np.zeros((T, m.nv))
    qvel[:, 0:3] = clip.root_linvel
    qvel[:, 3:6] = quat_rotate_inverse(clip.root_quat.astype(float), clip.root_angvel.astype(float))
    qvel[:, info.dof_adr] = clip.qd
    return qpos, qvel


# -- check 1a: every frame's foot-floor distance and velocity consistency ------------------------------


def kinematic_sweep(clips: list[MotionClip], info: ModelInfo, stride: int) -> dict:
    import mujoco

    m = info.model
    d = mujoco.MjData(m)
    foot_min, other_min, per_clip = [], [], {}
    vel_err, root_vel_err = [], []
    for c in clips:
        qpos, _ = clip_states(c, info)
        mins = []
        for k in range(0, c.num_frames, stride):
            d.qpos[:] = qpos[k]
            mujoco.mj_kinematics(m, d)
            foot = clearances(info, d, info.foot_geoms)
            mins.append(foot.min())
            other_min.append(clearances(info, d, info.other_geoms).min())
        mins = np.array(mins)
        foot_min.append(mins)
        per_clip[c.clip_id] = {
            "frames": c.num_frames,
            "min_foot_clearance_mm": 1000 * float(mins.min()),
            "median_lowest_foot_mm": 1000 * float(np.median(mins)),
            "share_penetrating_over_5mm": float((mins < -0.005).mean()),
            "share_no_foot_within_10mm": float((mins > 0.010).mean()),
        }
        vel_err.append(np.abs(c.qd - np.gradient(c.q, DT, axis=0))[1:-1])
        root_vel_err.append(np.linalg.norm(c.root_linvel - np.gradient(c.root_pos, DT, axis=0), axis=1)[1:-1])
    allmin = np.concatenate(foot_min)
    return {
        "frames_checked": int(allmin.size),
        "lowest_foot_clearance_mm": {k: 1000 * v for k, v in pc.stats(allmin, (1, 5, 50, 95)).items() if k != "n"},
        "penetration_mm_max": -1000 * float(min(allmin.min(), 0.0)),
        "share_frames_penetrating_over_1mm": float((allmin < -0.001).mean()),
        "share_frames_penetrating_over_5mm": float((allmin < -0.005).mean()),
        "share_frames_no_foot_within_10mm": float((allmin > 0.010).mean()),
        "other_geoms_min_clearance_mm": 1000 * float(np.min(other_min)),
        "joint_velocity_vs_finite_difference_rad_s": pc.stats(np.concatenate(vel_err), (95, 99)),
        "root_velocity_vs_finite_difference_m_s": pc.stats(np.concatenate(root_vel_err), (95, 99)),
        "per_clip": per_clip,
    }


# -- check 2: root-held replay -------------------------------------------------------------------------


def held_root_model():
    """MyoLeg with its free joint removed and the root body made a mocap body: the pelvis follows
    `mocap_pos`/`mocap_quat` exactly, with infinite strength (nq = nv = 28). Writing a free joint's qpos/qvel every
    substep does not hold it: the joint torques still accelerate the free root within the substep, so a PD law
    fights a body that falls with it (tried: errors of 0.1-1 rad, unstable above 20 rad/s)."""
    from uniexo.model.assembly import ModelConfig, build_model_spec
    from uniexo.model.myoleg import ROOT_BODY

    spec = build_model_spec(ModelConfig(exo_enabled=False, integrator="euler"))
    body = spec.body(ROOT_BODY)
    for joint in list(body.joints):
        spec.delete(joint)
    body.mocap = True
    return spec.compile()


def root_held_replay(clip: MotionClip, info: ModelInfo, omega: float, max_frames: int, settle: int) -> dict:
    """The clip replayed with the root on the reference (mocap) and the independent joints on a PD law (no
    feedforward: gravity/passive feedforward computed with the stale muscle forces tracked worse), muscles
    unexcited. Statistics skip the first `settle` frames (the PD's start transient)."""
    import mujoco

    m = info.model
    d = mujoco.MjData(m)
    T = min(clip.num_frames, max_frames)
    ind = joint_dof_indices(m, INDEPENDENT_JOINTS)
    ind_q = joint_qpos_indices(m, INDEPENDENT_JOINTS)
    cols = [JOINT_NAMES.index(n) for n in INDEPENDENT_JOINTS]
    substeps = round(DT / m.opt.timestep)
    d.qpos[info.qpos_adr], d.qvel[info.dof_adr] = clip.q[0], clip.qd[0]
    d.mocap_pos[0], d.mocap_quat[0] = clip.root_pos[0], clip.root_quat[0]
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    inertia = 1.0 / np.diag(np.linalg.inv(full))[ind]  # effective inertia of each dof, the others free
    world_err, dev, q_err, foot_min, grf = [], [], [], [], []
    for k in range(T - 1):
        for s in range(substeps):
            a = s / substeps
            quat = (1 - a) * clip.root_quat[k] + a * clip.root_quat[k + 1]
            d.mocap_pos[0] = (1 - a) * clip.root_pos[k] + a * clip.root_pos[k + 1]
            d.mocap_quat[0] = quat / np.linalg.norm(quat)
            q_target = (1 - a) * clip.q[k, cols] + a * clip.q[k + 1, cols]
            qd_target = (1 - a) * clip.qd[k, cols] + a * clip.qd[k + 1, cols]
            mujoco.mj_step1(m, d)
            d.qfrc_applied[:] = 0.0
            d.qfrc_applied[ind] = pc.pd_torque(q_target - d.qpos[ind_q], qd_target - d.qvel[ind], inertia, omega)
            mujoco.mj_step2(m, d)
        d.mocap_pos[0], d.mocap_quat[0] = clip.root_pos[k + 1], clip.root_quat[k + 1]
        mujoco.mj_forward(m, d)  # the frame's kinematics and contacts with the root on the reference
        if k + 1 < settle:
            continue
        pos = d.xpos[info.tracked]
        ref = clip.body_pos[k + 1]
        world_err.append(np.linalg.norm(pos - ref, axis=1))
        dev.append(pc.body_deviation(pos, ref))
        q_err.append(np.abs(d.qpos[ind_q] - clip.q[k + 1, cols]))
        foot_min.append(clearances(info, d, info.foot_geoms).min())
        grf.append(floor_normal_force(info, d))
    world_err, q_err, foot_min, grf = map(np.array, (world_err, q_err, foot_min, grf))
    return {
        "frames": T,
        "body_world_error_mm": {
            b: {k: 1000 * v for k, v in pc.stats(world_err[:, i], (95,)).items() if k in ("mean", "p95", "max")}
            for i, b in enumerate(TRACKED_BODIES)
        },
        "termination_deviation_m": pc.stats(dev, (95,)),
        "joint_error_rad": {k: v for k, v in pc.stats(q_err, (95,)).items() if k in ("mean", "p95", "max")},
        "foot_clearance_mm": {k: 1000 * v for k, v in pc.stats(foot_min, (5, 50)).items() if k != "n"},
        "vertical_contact_force_over_weight": pc.stats(grf / (info.mass * GRAVITY), (50, 95)),
        "nan": bool(not np.all(np.isfinite(d.qpos))),
    }


# -- check 3: muscle capacity with mj_inverse ------------------------------------------------------------


def main_joint_projections(info: ModelInfo) -> dict[str, tuple[int, list]]:
    """Per main joint: (driver dof, [(coupled dof, coefficients)])."""
    m = info.model
    couplings = knee_coupling_polynomials(m)
    out = {}
    for name in MAIN_JOINTS:
        dof = int(m.jnt_dofadr[m.joint(name).id])
        coupled = [(int(m.jnt_dofadr[m.joint(c).id]), coeffs) for c, (drv, coeffs) in couplings.items() if drv == name]
        out[name] = (dof, coupled)
    return out


def contact_candidates(info: ModelInfo, data, tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on the foot geoms within `tol` of the floor (their nearest points to it): the (P, 6, 3) maps of a
    world force there to the root's 6 dofs, the (P, 3, nv) full translational Jacobians, the (P,) clearances."""
    import mujoco

    m = info.model
    fromto = np.zeros(6)
    jacp = np.zeros((3, m.nv))
    jacs, gaps = [], []
    for g in info.foot_geoms:
        gap = mujoco.mj_geomDistance(m, data, int(g), info.floor, 1.0, fromto)
        if gap < tol:
            mujoco.mj_jac(m, data, jacp, None, fromto[:3].copy(), int(m.geom_bodyid[g]))
            jacs.append(jacp.copy())
            gaps.append(gap)
    full = np.array(jacs).reshape(-1, 3, m.nv)
    return full[:, :, 0:6].transpose(0, 2, 1), full, np.array(gaps)


def muscle_capacity(clips: list[MotionClip], info: ModelInfo, stride: int, contact_tol: float) -> dict:
    """mj_inverse on every `stride`-th frame. The model's own contacts give the floor force only where a foot
    penetrates (soft contacts), so the needed forces are computed without contacts and the floor force fitted
    (`physics_checks.fit_contact_forces`) at foot points within `contact_tol` of the floor, friction pyramid of
    the floor's friction, a ridge that spreads the load and prefers the nearest points; what the fit cannot supply
    is the root residual. Joint moments: the contact-free inverse
    less the fitted floor forces' share, compared with the muscles' range at the pose."""
    import mujoco

    m = info.model
    d = mujoco.MjData(m)
    muscles = np.array([i for i in range(m.nu) if m.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_MUSCLE])
    act_adr = m.actuator_actadr[muscles]
    mu = float(m.geom_friction[info.floor, 0])
    proj = main_joint_projections(info)
    moment = np.zeros((m.nu, m.nv))
    keys = ("needed", "iso", "vel", "hi", "lo")
    acc = {k: {j: [] for j in MAIN_JOINTS} for k in keys}
    soft_res, need_force, need_vertical, fit_res_f, fit_res_t, contact_free_frames = [], [], [], [], [], []
    per_clip = {}
    weight = info.mass * GRAVITY
    flags = m.opt.disableflags
    for c in clips:
        qpos, qvel = clip_states(c, info)
        qacc = np.gradient(qvel, DT, axis=0)
        clip_res = []
        for k in range(1, c.num_frames - 1, stride):
            d.qpos[:], d.qvel[:], d.qacc[:] = qpos[k], qvel[k], qacc[k]
            d.act[:], d.ctrl[:] = 0.0, 0.0
            mujoco.mj_inverse(m, d)
            soft_res.append(np.linalg.norm(d.qfrc_inverse[0:3]) / weight)
            m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_CONTACT
            try:
                mujoco.mj_inverse(m, d)
            finally:
                m.opt.disableflags = flags
            tau = d.qfrc_inverse.copy()
            need_force.append(np.linalg.norm(tau[0:3]) / weight)
            need_vertical.append(tau[2] / weight)
            root_jac, full_jac, gaps = contact_candidates(info, d, contact_tol)
            ridge = RIDGE * (1.0 + np.maximum(gaps, 0.0) / RIDGE_GAP_M)  # spread the load, nearest points first
            forces, rest = pc.fit_contact_forces(root_jac, tau[0:6], mu, ridge=ridge)
            contact_free_frames.append(len(forces) == 0)
            fit_res_f.append(np.linalg.norm(rest[0:3]) / weight)
            fit_res_t.append(np.linalg.norm(rest[3:6]))
            clip_res.append(fit_res_f[-1])
            tau = tau - np.einsum("pjv,pj->v", full_jac, forces)  # the joints' share once the floor pushes
            forces_at = {}
            for key, vel in (("iso", np.zeros(m.nv)), ("vel", qvel[k])):
                for a in (0.0, 1.0):
                    d.qvel[:] = vel
                    d.act[act_adr], d.ctrl[muscles] = a, a
                    mujoco.mj_forward(m, d)
                    forces_at[key, a] = d.actuator_force[muscles].copy()
            mujoco.mju_sparse2dense(moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
            for j, (dof, coupled) in proj.items():
                p = pc.coupling_projection(m.nv, dof, coupled, qpos[k, m.jnt_qposadr[m.joint(j).id]])
                arm = (moment[muscles] @ p)[:, None]
                need = float(p @ tau)
                acc["needed"][j].append(need)
                lo, hi = pc.muscle_moment_range(arm, forces_at["iso", 0.0], forces_at["iso", 1.0])
                acc["lo"][j].append(lo[0])
                acc["hi"][j].append(hi[0])
                acc["iso"][j].append(float(pc.capacity_ratio(need, lo[0], hi[0])))
                lo_v, hi_v = pc.muscle_moment_range(arm, forces_at["vel", 0.0], forces_at["vel", 1.0])
                acc["vel"][j].append(float(pc.capacity_ratio(need, lo_v[0], hi_v[0])))
        per_clip[c.clip_id] = {"root_residual_after_fit_over_weight": pc.stats(clip_res, (50, 95))}
    joints = {}
    for j in MAIN_JOINTS:
        r, rv = np.abs(acc["iso"][j]), np.abs(acc["vel"][j])
        joints[j] = {
            "needed_moment_nm": pc.stats(acc["needed"][j], (5, 95)),
            "available_nm_positive_p50": float(np.median(acc["hi"][j])),
            "available_nm_negative_p50": float(np.median(acc["lo"][j])),
            "ratio_isometric": _pick(pc.stats(r, (50, 95)), ("max", "p95", "p50")),
            "ratio_at_reference_velocity": _pick(pc.stats(rv, (50, 95)), ("max", "p95", "p50")),
            "share_frames_over_1_isometric": float((r > 1).mean()),
        }
    return {
        "frames": len(need_force),
        "body_weight_n": weight,
        "contact_tolerance_m": contact_tol,
        "friction": mu,
        "joints": joints,
        "needed_root_force_over_weight": pc.stats(need_force, (5, 50, 95)),
        "needed_root_vertical_force_over_weight": pc.stats(need_vertical, (5, 50, 95)),
        "share_frames_needing_downward_pull": float((np.array(need_vertical) < 0).mean()),
        "root_residual_after_contact_fit_force_over_weight": pc.stats(fit_res_f, (50, 95)),
        "root_residual_after_contact_fit_torque_nm": pc.stats(fit_res_t, (50, 95)),
        "share_frames_residual_over_0.1_weight": float((np.array(fit_res_f) > 0.1).mean()),
        "share_frames_no_foot_within_tolerance": float(np.mean(contact_free_frames)),
        "root_residual_with_model_soft_contacts_force_over_weight": pc.stats(soft_res, (50, 95)),
        "per_clip": per_clip,
    }


# -- checks 1b, 4, 5: the env ----------------------------------------------------------------------------


def make_env(clips: list[MotionClip], num_envs: int, seed: int):
    from uniexo.sections.env import EnvConfig
    from uniexo.training.task import build_env

    return build_env(EnvConfig(device="cpu", num_envs=num_envs, cpu_engine="mujoco", cpu_threads=1), clips, seed)


def start(env, mode: str):
    """Reset every env: `random` (the env's RSI: a length-weighted random frame) or `frame0` (clips round robin)."""
    import torch

    from uniexo.eval.rollout import start_on_clips

    n = env.num_envs
    if mode == "frame0":
        lib = env.command_manager.get_term("motion").library
        return start_on_clips(env, torch.arange(n) % lib.num_clips)
    obs, _ = env.reset(env_ids=torch.arange(n, device=env.device))
    return obs


def env_numpy(env, name: str) -> np.ndarray:
    import torch

    return torch.as_tensor(getattr(env.sim.data, name)[:]).detach().cpu().numpy().astype(float)  # astype copies


def copy(x) -> np.ndarray:
    """A numpy copy of a tensor (on the CPU device `.numpy()` alone is a view of a buffer the env reuses)."""
    return np.array(x.detach().cpu().numpy(), copy=True)


def reset_probe(env, info: ModelInfo, steps: int, excitations: tuple[float, ...], seed: int) -> dict:
    """The env's reset states and their first `steps` policy steps under constant excitations."""
    import mujoco
    import torch

    from uniexo.envs.state import TrackingState
    from uniexo.envs.terminations import mean_body_deviation

    m = info.model
    d = mujoco.MjData(m)
    n = env.num_envs
    pelvis = info.tracked[0]
    out: dict = {}
    for exc in excitations:
        torch.manual_seed(seed)
        start(env, "random")
        qpos, qvel = env_numpy(env, "qpos"), env_numpy(env, "qvel")
        cmd = env.command_manager.get_term("motion")
        frames = copy(cmd.frame) - 1  # the reset advanced the reference one frame past the written state
        foot0 = []
        for i in range(n):
            d.qpos[:] = qpos[i]
            mujoco.mj_kinematics(m, d)
            foot0.append(clearances(info, d, info.foot_geoms).min())
        z0 = env_numpy(env, "xpos")[:, pelvis, 2]
        heights, vz, jspeed, foot, devs, dones = [], [], [], [], [], []
        action = torch.full((n, 80), exc)
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action)
            dones.append(copy(term | trunc))
            qp, qv = env_numpy(env, "qpos"), env_numpy(env, "qvel")
            heights.append(env_numpy(env, "xpos")[:, pelvis, 2])
            vz.append(qv[:, 2])
            jspeed.append(np.abs(qv[:, info.dof_adr]).max(axis=1))
            devs.append(copy(mean_body_deviation(TrackingState.of(env).errors().pos)))
            fm = []
            for i in range(n):
                d.qpos[:] = np.nan_to_num(qp[i])
                mujoco.mj_kinematics(m, d)
                fm.append(clearances(info, d, info.foot_geoms).min())
            foot.append(fm)
        mask = pc.first_episode_mask(np.array(dones)) & ~np.array(dones)  # states of the first episode only
        h, vz, js, ft, dv = (np.where(mask, np.array(x), np.nan) for x in (heights, vz, jspeed, foot, devs))
        key = f"excitation_{exc:g}"
        out[key] = {
            "pelvis_height_change_m": {"min": float(np.nanmin(h - z0)), "max": float(np.nanmax(h - z0))},
            "pelvis_height_change_at_end_m": pc.stats(h[-1] - z0, (50,)),
            "pelvis_vertical_velocity_m_s": {"min": float(np.nanmin(vz)), "max": float(np.nanmax(vz))},
            "max_joint_speed_rad_s": pc.stats(np.nanmax(js, axis=0), (50,)),
            "lowest_foot_clearance_mm": 1000 * float(np.nanmin(ft)),
            "termination_deviation_m_at_end": pc.stats(dv[-1], (50,)),
            "termination_deviation_m_max": float(np.nanmax(dv)),
            "episodes_ended_within": int(np.array(dones).any(axis=0).sum()),
            "diverged_worlds_total": int(getattr(env.sim.cpu_engine, "diverged", -1)),
        }
        if exc == excitations[0]:
            out["reset_state"] = {
                "frames": frames.tolist(),
                "lowest_foot_clearance_mm": {k: 1000 * v for k, v in pc.stats(foot0, (50,)).items() if k != "n"},
                "root_linear_speed_m_s": pc.stats(np.linalg.norm(qvel[:, 0:3], axis=1), (50,)),
                "root_angular_speed_rad_s": pc.stats(np.linalg.norm(qvel[:, 3:6], axis=1), (50,)),
                "max_joint_speed_rad_s": pc.stats(np.abs(qvel[:, info.dof_adr]).max(axis=1), (50,)),
                "activation_max": float(np.abs(env_numpy(env, "act")).max()),
                "pelvis_height_m": pc.stats(z0, (50,)),
            }
    out["steps"] = steps
    out["seconds"] = steps * DT
    return out


def rollout(env, policy: str, mode: str, threshold: float, horizon: int, seed: int) -> dict:
    """First episodes of every env under `policy` ("zero" or "random": N(0, 0.3) clamped by the env) from `mode`
    starts, with the tracking termination at `threshold`; at most `horizon` steps."""
    import torch

    env.termination_manager.get_term_cfg("tracking_failure").params["threshold"] = threshold
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    start(env, mode)
    n = env.num_envs
    rm = env.reward_manager
    pelvis = env.sim.mj_model.body("robot/pelvis").id
    rewards, dones, terms, heights = [], [], [], []
    for t in range(horizon):
        a = torch.zeros(n, 80) if policy == "zero" else 0.3 * torch.randn(n, 80, generator=gen)
        _, _, term, trunc, _ = env.step(a)
        # copies: on the CPU device .cpu().numpy() is a view of a buffer the next step overwrites
        rewards.append(copy(rm._step_reward))
        dones.append(copy(term | trunc))
        terms.append(copy(term))
        heights.append(env_numpy(env, "xpos")[:, pelvis, 2])
        if pc.first_episodes(np.array(dones), np.array(terms))["ended"].all():
            break
    dones, terms, rewards = np.array(dones), np.array(terms), np.array(rewards)
    ep = pc.first_episodes(dones, terms)
    mask = pc.first_episode_mask(dones)
    alive = mask & ~dones  # states of the first episode (a done step's state is the next episode's reset)
    lowest = np.where(alive, np.array(heights), np.inf).min(axis=0)
    names = list(rm._term_names)
    weights = {k: rm.get_term_cfg(k).weight for k in names}
    first10 = mask & (np.arange(len(dones))[:, None] < 10)
    per_term = {}
    for i, k in enumerate(names):
        r = rewards[:, :, i]
        per_term[k] = {
            "weight": weights[k],
            "weighted_mean_first_10_steps": float(r[first10].mean()),
            "weighted_mean_episode": float(r[mask].mean()),
            "raw_mean_first_10_steps": float(r[first10].mean() / weights[k]),
            "weighted_by_step": [
                float(r[t][mask[t]].mean()) if mask[t].any() else None for t in range(min(10, len(r)))
            ],
        }
    total = rewards.sum(axis=2)
    steps = ep["steps"]
    return {
        "policy": policy,
        "start": mode,
        "threshold_m": threshold,
        "horizon_steps": horizon,
        "steps_run": int(len(dones)),
        "episode_steps": pc.stats(steps, (50,)),
        "episode_steps_each": steps.tolist(),
        "ended_by_tracking_failure": int(ep["terminated"].sum()),
        "ended_by_time_out": int((ep["ended"] & ~ep["terminated"]).sum()),
        "still_running_at_horizon": int((~ep["ended"]).sum()),
        "min_pelvis_height_m": pc.stats(np.where(np.isfinite(lowest), lowest, np.nan), (50,)),
        "reward_per_step_first_10": float(total[first10].mean()),
        "reward_per_step_max": float(sum(weights.values())),
        "return_first_episode_mean": float(np.where(mask, total, 0.0).sum(axis=0).mean()),
        "terms": per_term,
    }


# -- driver ------------------------------------------------------------------------------------------------


def parse_motion_spec(spec: str) -> tuple[str, str | None, str]:
    """`[name[:skill]=]path` -> (name, skill or None, path); the name defaults to the file's folder name."""
    head, sep, path = spec.partition("=")
    if not sep:
        head, path = "", spec
    name, _, skill = head.partition(":")
    return name or Path(path).parent.name, skill or None, path


def load_sets(specs: list[str], max_clips: int) -> dict[str, list[MotionClip]]:
    """Each `--motion` set's clips: with a skill, only clips whose every frame carries it; at most `max_clips`."""
    sets = {}
    for spec in specs:
        name, skill, path = parse_motion_spec(spec)
        clips = [c for c in read_motion(path) if skill is None or set(c.skill.tolist()) == {skill}][:max_clips]
        if not clips:
            raise SystemExit(f"{path}: no clips{f' of skill {skill}' if skill else ''}")
        sets[name] = clips
        log.info("%s: %d clips, %.1f s from %s", name, len(clips), sum(c.num_frames for c in clips) * DT, path)
    return sets


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--motion", action="append", required=True, help="[name[:skill]=]retargeted parquet; repeat per set")
    p.add_argument("--out", default="benchmarks/results/learning_diagnosis.json")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--max-clips", type=int, default=6, help="clips per set for checks 1-3 (the env takes them too)")
    p.add_argument("--max-replay-s", type=float, default=6.0, help="root-held replay length per clip")
    p.add_argument("--stride-stand", type=int, default=5, help="frame stride for clips labelled stand (long, static)")
    p.add_argument("--pd-omega", type=float, default=150.0, help="replay PD natural frequency (rad/s)")
    p.add_argument("--contact-tol", type=float, default=0.02, help="check 3: foot points this near the floor push")
    p.add_argument("--horizon-s", type=float, default=1.5, help="longest first episode followed (checks 4-5)")
    p.add_argument("--thresholds", type=float, nargs="+", default=[0.3, 0.5, 1.0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--skip-env", action="store_true", help="checks 1a, 2, 3 only (no env)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s", datefmt="%H:%M:%S")

    from uniexo.model.assembly import ModelConfig, build_model

    t0, cpu0 = time.perf_counter(), time.process_time()
    sets = load_sets(args.motion, args.max_clips)
    info = model_info(build_model(ModelConfig(exo_enabled=False, integrator="euler")))
    held = model_info(held_root_model())
    result: dict = {
        "benchmark": "learning_diagnosis",
        "device": device_name("cpu"),
        "code_commit": code_commit(),
        "motion": {k: [c.clip_id for c in v] for k, v in sets.items()},
        "model": {"mass_kg": info.mass, "foot_geoms": len(info.foot_geoms), "timestep_s": info.model.opt.timestep},
        "settings": vars(args),
        "sets": {},
    }
    for name, clips in sets.items():
        standing = all(set(c.skill.tolist()) == {"stand"} for c in clips)
        stride = args.stride_stand if standing else 1
        r: dict = {"clips": len(clips), "seconds": sum(c.num_frames for c in clips) * DT}
        ts = time.perf_counter()
        r["1_kinematic_sweep"] = kinematic_sweep(clips, info, stride)
        log.info("%s: sweep %.1f s", name, time.perf_counter() - ts)
        ts = time.perf_counter()
        frames = round(args.max_replay_s * FPS)
        r["2_root_held_replay"] = {
            c.clip_id: root_held_replay(c, held, args.pd_omega, frames, settle=10) for c in clips
        }
        log.info("%s: replay %.1f s", name, time.perf_counter() - ts)
        ts = time.perf_counter()
        r["3_muscle_capacity"] = muscle_capacity(clips, info, stride, args.contact_tol)
        log.info("%s: capacity %.1f s", name, time.perf_counter() - ts)
        result["sets"][name] = r
    if not args.skip_env:
        horizon = round(args.horizon_s * FPS)
        for name, clips in sets.items():
            r = result["sets"][name]
            ts = time.perf_counter()
            env = make_env(clips, args.num_envs, args.seed)
            env_info = model_info(env.sim.mj_model, prefix="robot/")
            r["1_env_resets"] = reset_probe(env, env_info, round(0.1 * FPS), (0.0, 0.1), args.seed)
            runs = []
            for policy in ("zero", "random"):
                for mode in ("random", "frame0"):
                    for thr in args.thresholds if policy == "zero" else args.thresholds[:1]:
                        runs.append(rollout(env, policy, mode, thr, horizon, args.seed))
                        log.info(
                            "%s: %s policy, %s starts, %.1f m: %.1f steps mean",
                            name,
                            policy,
                            mode,
                            thr,
                            runs[-1]["episode_steps"]["mean"],
                        )
            r["4_5_rollouts"] = runs
            env.close()
            log.info("%s: env checks %.1f s", name, time.perf_counter() - ts)
    result["wall_s"] = time.perf_counter() - t0
    result["cpu_s"] = time.process_time() - cpu0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(_finite(result), indent=1) + "\n")
    log.info("wrote %s (%.0f s wall, %.0f s CPU)", out, result["wall_s"], result["cpu_s"])


def _pick(d: dict, keys: tuple[str, ...]) -> dict:
    return {k: d[k] for k in keys}


def _finite(x):
    """JSON without NaN/inf (null and strings instead)."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, np.generic):
        return _finite(x.item())
    return x


if __name__ == "__main__":
    main()
