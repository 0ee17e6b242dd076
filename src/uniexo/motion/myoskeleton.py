"""MyoSkeleton joint-angle files as LocoMuJoCo releases them -> MyoLeg joint angles and root pose.

Two layouts are read (both `.npz`):
- LocoMuJoCo >= 1.0 `Trajectory.save`: `qpos` (T, nq), `joint_names` (njnt names), `jnt_type`
  (MuJoCo joint types, free = 0 with 7 qpos, hinge/slide 1 qpos), `frequency` (Hz), optional
  `split_points` (start indices of several trajectories in one file, last = T).
- older per-joint files: `q_<joint>` arrays, root as `q_root` (T, 7) or the OpenSim pelvis
  coordinates `q_pelvis_t{x,y,z}` + `q_pelvis_{tilt,list,rotation}`; frequency under
  `frequency`/`fps`.
MyoSkeleton shares MyoLeg's leg joint names (hip_flexion_r, knee_angle_r, ankle_angle_r, ...);
the knee's coupled coordinates are recomputed from MyoLeg's polynomials by the retargeter, so only
the independent joints are taken. Files are read pickle-free (`uniexo.motion.npz`): joint names
must be a string array. The root free joint is taken in MyoLeg's root convention
(faces -y at the identity quaternion); `yaw_offset` rotates it about the root's z axis where a
release differs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from uniexo.errors import InputError
from uniexo.model.myoleg import INDEPENDENT_JOINTS
from uniexo.motion.npz import frame_rate, read_npz
from uniexo.motion.transforms import matrix_to_quat, quat_to_matrix, rotz, xyzw_to_wxyz

FREE, BALL = 0, 1
# Joints a clip must have; subtalar and mtp default to 0 (several LocoMuJoCo skeletons lack them).
REQUIRED = tuple(
    f"{j}_{s}"
    for s in ("r", "l")
    for j in ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle")
)
_ALIASES = {"knee_r": "knee_angle_r", "knee_l": "knee_angle_l", "ankle_r": "ankle_angle_r", "ankle_l": "ankle_angle_l"}
FPS_KEYS = ("frequency", "fps", "mocap_framerate")


def is_myoskeleton_npz(files: list[str]) -> bool:
    return ("qpos" in files and "joint_names" in files) or any(f.startswith("q_") for f in files)


def load_myoskeleton(path: str | Path, *, yaw_offset: float = 0.0) -> list[dict]:
    """Read a LocoMuJoCo MyoSkeleton file -> one dict per trajectory with keys
    joint_angles (name -> (T,)), root_pos (T, 3), root_quat (T, 4 wxyz), fps, meta."""
    path = Path(path)
    data = read_npz(path)  # pickle-free: a crafted object array is refused, never run
    fkey = next((k for k in FPS_KEYS if k in data), None)
    if fkey is None:
        raise InputError(path, f"no frame rate: expected one of {FPS_KEYS}", field="frequency")
    fps = frame_rate(path, data[fkey], fkey)
    if "qpos" in data:
        angles, root_pos, root_quat = _from_qpos(path, data)
        splits = np.asarray(data["split_points"]).astype(int).reshape(-1) if "split_points" in data else None
    else:
        angles, root_pos, root_quat = _from_per_joint(path, data)
        splits = None
    T = root_pos.shape[0]
    if yaw_offset:
        root_quat = matrix_to_quat(quat_to_matrix(root_quat) @ rotz(yaw_offset))
    for name, v in {"root_pos": root_pos, "root_quat": root_quat, **angles}.items():
        if v.shape[0] != T:
            raise InputError(path, f"{v.shape[0]} frames, expected {T}", field=name)
        if not np.all(np.isfinite(v)):
            raise InputError(path, f"non-finite value at frame {int(np.argwhere(~np.isfinite(v))[0][0])}", field=name)
    bounds = [0, T] if splits is None or len(splits) < 2 else sorted(set([0, *splits.tolist(), T]))
    out = []
    for s, e in zip(bounds[:-1], bounds[1:]):
        if e - s < 2:
            raise InputError(path, f"trajectory [{s}:{e}] has fewer than 2 frames", field="split_points")
        out.append(
            {
                "joint_angles": {k: v[s:e] for k, v in angles.items()},
                "root_pos": root_pos[s:e],
                "root_quat": root_quat[s:e],
                "fps": fps,
                "meta": {"frames": [s, e]},
            }
        )
    return out


def _take_joints(path: Path, named: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    named = {_ALIASES.get(k, k): v for k, v in named.items()}
    missing = [j for j in REQUIRED if j not in named]
    if missing:
        raise InputError(path, f"unknown joint layout: missing MyoLeg joints {missing}", field="joint_names")
    T = len(named[REQUIRED[0]])
    return {j: np.asarray(named.get(j, np.zeros(T)), dtype=np.float64) for j in INDEPENDENT_JOINTS}


def _from_qpos(path: Path, data: dict) -> tuple[dict, np.ndarray, np.ndarray]:
    qpos = np.asarray(data["qpos"], dtype=np.float64)
    raw_names = np.asarray(data["joint_names"])
    if raw_names.dtype.kind not in "US":
        raise InputError(path, f"joint names must be a string array, got {raw_names.dtype}", field="joint_names")
    names = [n.decode() if isinstance(n, bytes) else str(n) for n in raw_names.reshape(-1).tolist()]
    types = np.asarray(data["jnt_type"]).astype(int).reshape(-1) if "jnt_type" in data else None
    if qpos.ndim != 2:
        raise InputError(path, f"qpos must be (T, nq), got {qpos.shape}", field="qpos")
    if types is None:
        types = np.array([FREE if i == 0 else 3 for i in range(len(names))])  # root free, others hinge
    if len(types) != len(names):
        raise InputError(path, f"{len(names)} joint names but {len(types)} joint types", field="jnt_type")
    widths = np.where(types == FREE, 7, np.where(types == BALL, 4, 1))
    if widths.sum() != qpos.shape[1]:
        raise InputError(path, f"joints need {widths.sum()} qpos columns, qpos has {qpos.shape[1]}", field="qpos")
    adr = np.concatenate([[0], np.cumsum(widths)[:-1]])
    free = [i for i, t in enumerate(types) if t == FREE]
    if not free:
        raise InputError(path, "no free root joint", field="jnt_type")
    r = adr[free[0]]
    named = {n: qpos[:, a] for n, a, w in zip(names, adr, widths) if w == 1}
    return _take_joints(path, named), qpos[:, r : r + 3].copy(), qpos[:, r + 3 : r + 7].copy()


def _from_per_joint(path: Path, data: dict) -> tuple[dict, np.ndarray, np.ndarray]:
    named = {
        k[2:]: np.asarray(data[k], dtype=np.float64).reshape(-1) for k in data if k.startswith("q_") and k != "q_root"
    }
    if "q_root" in data:
        root = np.asarray(data["q_root"], dtype=np.float64)
        if root.ndim != 2 or root.shape[1] != 7:
            raise InputError(path, f"q_root must be (T, 7), got {root.shape}", field="q_root")
        return _take_joints(path, named), root[:, :3].copy(), root[:, 3:].copy()
    keys = ["pelvis_tx", "pelvis_ty", "pelvis_tz", "pelvis_tilt", "pelvis_list", "pelvis_rotation"]
    missing = [k for k in keys if k not in named]
    if missing:
        raise InputError(
            path, f"no root: expected q_root or q_{missing[0]} (and the other pelvis coordinates)", field="q_root"
        )
    pos = np.stack([named[k] for k in keys[:3]], axis=1)
    # OpenSim pelvis: rotation (about z) then list (x) then tilt (y), intrinsic, in the model's frame.
    eul = np.stack([named["pelvis_rotation"], named["pelvis_list"], named["pelvis_tilt"]], axis=1)
    quat = xyzw_to_wxyz(Rotation.from_euler("ZXY", eul).as_quat())
    return _take_joints(path, named), pos, quat
