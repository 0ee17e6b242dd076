"""Source clips as the `data` stage stores them: two Parquet tables, one per clip kind.

`positions.parquet`: clip_id, frame, then j_<smpl joint>_{x,y,z} (SMPL layout, metres, z-up).
`angles.parquet`: clip_id, frame, root_pos_*, root_quat_*, then q_<myoleg joint> for the joints
a MyoSkeleton clip provides. Clip-level fields (skill, fps, source, path) are in the manifest.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from uniexo.errors import InputError
from uniexo.io import read_table
from uniexo.motion.clip import SourceClip
from uniexo.motion.skeleton import SMPL_JOINT_NAMES

POSITION_COLS = [f"j_{j}_{a}" for j in SMPL_JOINT_NAMES for a in "xyz"]


def positions_table(clips: list[SourceClip]):
    clips = [c for c in clips if c.joints is not None]
    cols: dict[str, pa.Array] = {
        "clip_id": pa.array([c.clip_id for c in clips for _ in range(c.num_frames)], pa.string()),
        "frame": pa.array(np.concatenate([np.arange(c.num_frames) for c in clips]) if clips else [], pa.int32()),
    }
    flat = (
        np.concatenate([c.joints.reshape(c.num_frames, -1) for c in clips])
        if clips
        else np.zeros((0, len(POSITION_COLS)))
    )
    for i, name in enumerate(POSITION_COLS):
        cols[name] = pa.array(flat[:, i], pa.float32())  # 1e-5 m resolution within 100 m of the origin
    return pa.table(cols)


def angles_table(clips: list[SourceClip]):
    clips = [c for c in clips if c.joint_angles is not None]
    names = sorted({n for c in clips for n in c.joint_angles})
    cols: dict[str, pa.Array] = {
        "clip_id": pa.array([c.clip_id for c in clips for _ in range(c.num_frames)], pa.string()),
        "frame": pa.array(np.concatenate([np.arange(c.num_frames) for c in clips]) if clips else [], pa.int32()),
    }
    for k, a in enumerate("xyz"):
        cols[f"root_pos_{a}"] = pa.array(
            np.concatenate([c.root_pos[:, k] for c in clips]) if clips else [], pa.float64()
        )
    for k, a in enumerate("wxyz"):
        cols[f"root_quat_{a}"] = pa.array(
            np.concatenate([c.root_quat[:, k] for c in clips]) if clips else [], pa.float64()
        )
    for n in names:
        cols[f"q_{n}"] = pa.array(
            np.concatenate([c.joint_angles.get(n, np.full(c.num_frames, np.nan)) for c in clips]), pa.float64()
        )
    return pa.table(cols)


def read_source_clips(directory: str | Path, manifest) -> list[SourceClip]:
    """Rebuild SourceClips from the data stage's tables and its manifest (a pandas DataFrame)."""
    directory = Path(directory)
    out: dict[str, SourceClip] = {}
    meta = {r.clip_id: r for r in manifest.itertuples()}
    pos_path, ang_path = directory / "positions.parquet", directory / "angles.parquet"
    for path in (pos_path, ang_path):
        if not path.exists():
            raise InputError(path, "source clip table missing (run `dvc repro data`)")
    pos = read_table(pos_path).to_pandas()
    for clip_id, g in pos.groupby("clip_id", sort=False):
        r = meta[clip_id]
        joints = g[POSITION_COLS].to_numpy().reshape(len(g), len(SMPL_JOINT_NAMES), 3)
        out[clip_id] = SourceClip(clip_id, r.skill, float(r.fps), r.source, r.path, joints=joints)
    ang = read_table(ang_path).to_pandas()
    for clip_id, g in ang.groupby("clip_id", sort=False):
        r = meta[clip_id]
        q = {c[2:]: g[c].to_numpy() for c in g.columns if c.startswith("q_") and not np.all(np.isnan(g[c].to_numpy()))}
        out[clip_id] = SourceClip(
            clip_id,
            r.skill,
            float(r.fps),
            r.source,
            r.path,
            joint_angles=q,
            root_pos=g[[f"root_pos_{a}" for a in "xyz"]].to_numpy(),
            root_quat=g[[f"root_quat_{a}" for a in "wxyz"]].to_numpy(),
        )
    missing = [c for c in manifest.clip_id if c not in out]
    if missing:
        raise InputError(directory, f"clips in the manifest but not in the tables: {missing[:5]}")
    return [out[c] for c in manifest.clip_id]
