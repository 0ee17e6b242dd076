"""MyoLeg geometry the retargeter needs, computed once per process from the model: segment
lengths, the flat-foot pose, the geometric-to-coordinate knee table and the foot collision geoms."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from uniexo.model.myoleg import JOINT_NAMES, coupled_knee_values, knee_coupling_polynomials, myoleg_model
from uniexo.motion.kinematics import SIDES, fk_trajectory, lowest_geom_z, segment_angle


@dataclass(frozen=True)
class MyoLegGeometry:
    hip_offset: dict  # side -> hip centre (femur origin) in the root frame at qpos0
    hip_mid: np.ndarray
    thigh: float  # femur origin -> tibia origin
    shank: float  # tibia origin -> talus origin
    foot: float  # talus origin -> toes origin
    foot_pitch_flat: float  # downward pitch (rad) of talus->toes with the sole flat
    toes_flat_z: float  # toes origin height above the floor with the sole flat
    pelvis_in_root: np.ndarray  # pelvis body rotation in the root frame
    knee_geo_table: np.ndarray  # geometric thigh/shank angle (rad) ...
    knee_q_table: np.ndarray  # ... for these knee_angle values
    foot_geoms: dict  # side -> collision geom ids of calcn/toes


def set_knee_coordinates(qpos: np.ndarray, qadr: dict, knee: dict, polys: dict) -> None:
    """Write knee flexion per side and the coupled coordinates from MyoLeg's polynomials."""
    for s in SIDES:
        qpos[..., qadr[f"knee_angle_{s}"]] = knee[s]
    for name, (driver, coeffs) in polys.items():
        qpos[..., qadr[name]] = coupled_knee_values(qpos[..., qadr[driver]], coeffs)


@lru_cache(maxsize=1)
def myoleg_geometry() -> MyoLegGeometry:
    import mujoco  # lazy: mujoco is slow; the retarget section config imports this package

    model = myoleg_model()
    data = mujoco.MjData(model)
    qadr = {n: int(model.jnt_qposadr[model.joint(n).id]) for n in JOINT_NAMES}
    polys = knee_coupling_polynomials(model)
    mujoco.mj_kinematics(model, data)
    x = lambda b: data.xpos[model.body(b).id].copy()  # noqa: E731
    root = data.xpos[model.body("Full Body").id].copy()
    hip = {s: x(f"femur_{s}") - root for s in SIDES}
    geoms = {
        s: [
            g
            for g in range(model.ngeom)
            if model.body(model.geom_bodyid[g]).name in (f"calcn_{s}", f"toes_{s}")
            and (model.geom_contype[g] or model.geom_conaffinity[g])
            and model.geom_type[g] in (2, 3, 4)
        ]
        for s in SIDES
    }
    floor = min(lowest_geom_z(model, data, geoms[s]) for s in SIDES)
    talus, toes = x("talus_r"), x("toes_r")
    foot_vec = toes - talus
    pitch_flat = float(np.arctan2(-foot_vec[2], np.linalg.norm(foot_vec[:2])))
    pelvis_in_root = data.xmat[model.body("pelvis").id].reshape(3, 3).copy()
    knee_q = np.linspace(0.0, model.jnt_range[model.joint("knee_angle_r").id][1], 211)
    qpos = np.tile(model.qpos0, (len(knee_q), 1))
    set_knee_coordinates(qpos, qadr, {"l": knee_q, "r": knee_q}, polys)
    leg, _ = fk_trajectory(model, qpos, [model.body(b).id for b in ("femur_r", "tibia_r", "talus_r")])
    geo = segment_angle(leg[:, 1] - leg[:, 0], leg[:, 2] - leg[:, 1])
    if np.any(np.diff(geo) <= 0):
        raise RuntimeError("MyoLeg's geometric knee angle is not monotonic in knee_angle_r")
    return MyoLegGeometry(
        hip_offset=hip,
        hip_mid=0.5 * (hip["l"] + hip["r"]),
        thigh=float(np.linalg.norm(x("tibia_r") - x("femur_r"))),
        shank=float(np.linalg.norm(talus - x("tibia_r"))),
        foot=float(np.linalg.norm(foot_vec)),
        foot_pitch_flat=pitch_flat,
        toes_flat_z=float(toes[2] - floor),
        pelvis_in_root=pelvis_in_root,
        knee_geo_table=geo,
        knee_q_table=knee_q,
        foot_geoms=geoms,
    )


def knee_coordinate_from_geometric(angle: np.ndarray, geom: MyoLegGeometry) -> np.ndarray:
    """MyoLeg knee_angle whose thigh/shank angle equals `angle` (clipped into the joint range)."""
    return np.interp(angle, geom.knee_geo_table, geom.knee_q_table)
