"""SMPL joint-position `.npz` files (AMASS-derived): (T, 24, 3) joint positions plus a frame rate.

Accepted keys: positions under "joints", "positions", "joint_positions" or "Jtr"; frame rate under
"fps", "mocap_framerate", "framerate" or "frequency". An optional "up_axis" ("z" or "y") says
which axis points up; the default is z (AMASS's own convention). An optional "units" ("m", "cm",
"mm") scales lengths; the default is metres. y-up data is rotated by +90 deg about x.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uniexo.errors import InputError
from uniexo.motion.skeleton import NUM_SMPL_JOINTS
from uniexo.motion.transforms import Y_UP_TO_Z_UP

POSITION_KEYS = ("joints", "positions", "joint_positions", "Jtr")
FPS_KEYS = ("fps", "mocap_framerate", "framerate", "frequency")
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def _first_key(path: Path, data, keys: tuple[str, ...], what: str) -> str:
    for k in keys:
        if k in data.files:
            return k
    raise InputError(path, f"no {what} array: expected one of {keys}, file has {data.files}", field=what)


def _scalar_str(data, key: str, default: str) -> str:
    if key not in data.files:
        return default
    return str(np.asarray(data[key]).reshape(-1)[0]).strip().lower()


def is_smpl_npz(files: list[str]) -> bool:
    return any(k in files for k in POSITION_KEYS)


def load_smpl_npz(path: str | Path) -> tuple[np.ndarray, float, dict]:
    """Read an SMPL joint-position npz -> (joints (T, 24, 3) metres z-up, fps, meta)."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InputError(path, f"cannot read npz file: {exc}") from exc
    with data:
        pkey = _first_key(path, data, POSITION_KEYS, "joints")
        fkey = _first_key(path, data, FPS_KEYS, "fps")
        joints = np.asarray(data[pkey], dtype=np.float64)
        fps_arr = np.asarray(data[fkey], dtype=np.float64).reshape(-1)
        up = _scalar_str(data, "up_axis", "z")
        units = _scalar_str(data, "units", "m")
    if fps_arr.size != 1:
        raise InputError(path, f"frame rate must be a scalar, got shape {fps_arr.shape}", field=fkey)
    fps = float(fps_arr[0])
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(path, f"frame rate must be positive, got {fps!r}", field=fkey)
    if joints.ndim != 3 or joints.shape[1] < NUM_SMPL_JOINTS or joints.shape[2] != 3:
        raise InputError(path, f"joint positions must have shape (T, 24, 3), got {joints.shape}", field=pkey)
    joints = joints[:, :NUM_SMPL_JOINTS]  # SMPL-H/X exports carry hand joints after the 24 body joints
    if joints.shape[0] < 2:
        raise InputError(path, f"a clip needs at least 2 frames, got {joints.shape[0]}", field=pkey)
    if not np.all(np.isfinite(joints)):
        f, j = np.argwhere(~np.isfinite(joints))[0][:2]
        raise InputError(path, f"non-finite joint position at frame {f}, joint {j}", field=pkey)
    if up not in ("y", "z"):
        raise InputError(path, f"up_axis must be 'y' or 'z', got {up!r}", field="up_axis")
    if units not in _UNITS:
        raise InputError(path, f"units must be one of {sorted(_UNITS)}, got {units!r}", field="units")
    joints = joints * _UNITS[units]
    if up == "y":
        joints = np.einsum("ij,tkj->tki", Y_UP_TO_Z_UP, joints)
    return joints, fps, {"positions_key": pkey, "fps_key": fkey, "up_axis": up, "units": units}
