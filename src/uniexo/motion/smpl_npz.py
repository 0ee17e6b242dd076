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
from uniexo.motion.npz import frame_rate, read_npz
from uniexo.motion.skeleton import NUM_SMPL_JOINTS
from uniexo.motion.transforms import Y_UP_TO_Z_UP

POSITION_KEYS = ("joints", "positions", "joint_positions", "Jtr")
FPS_KEYS = ("fps", "mocap_framerate", "framerate", "frequency")
_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def _first_key(path: Path, data, keys: tuple[str, ...], what: str) -> str:
    for k in keys:
        if k in data:
            return k
    raise InputError(path, f"no {what} array: expected one of {keys}, file has {sorted(data)}", field=what)


def _scalar_str(data, key: str, default: str) -> str:
    if key not in data:
        return default
    return str(np.asarray(data[key]).reshape(-1)[0]).strip().lower()


def is_smpl_npz(files: list[str]) -> bool:
    return any(k in files for k in POSITION_KEYS)


def load_smpl_npz(path: str | Path) -> tuple[np.ndarray, float, dict]:
    """Read an SMPL joint-position npz -> (joints (T, 24, 3) metres z-up, fps, meta)."""
    path = Path(path)
    data = read_npz(path)  # pickle-free: an object array is an InputError naming it
    pkey = _first_key(path, data, POSITION_KEYS, "joints")
    fkey = _first_key(path, data, FPS_KEYS, "fps")
    joints = data[pkey]
    if joints.dtype.kind not in "iuf":
        raise InputError(path, f"joint positions must be numeric, got {joints.dtype}", field=pkey)
    joints = joints.astype(np.float64)
    up = _scalar_str(data, "up_axis", "z")
    units = _scalar_str(data, "units", "m")
    fps = frame_rate(path, data[fkey], fkey)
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
