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
ROOT_COLS = [*(f"root_pos_{a}" for a in "xyz"), *(f"root_quat_{a}" for a in "wxyz")]
MANIFEST_COLUMNS = ("clip_id", "skill", "fps", "source", "path", "split")  # what clips are rebuilt and split by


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


def read_source_clips(directory: str | Path, manifest, manifest_path: str | Path) -> list[SourceClip]:
    """Rebuild SourceClips from the data stage's tables and its manifest (a pandas DataFrame read from
    `manifest_path`). Each table clip must be in the manifest and each manifest clip in a table: the data stage
    writes them together, so a mismatch is an edited or mixed-up artifact, named in one line."""
    directory, manifest_path = Path(directory), Path(manifest_path)
    meta = _manifest_rows(manifest, manifest_path)
    out: dict[str, SourceClip] = {}
    pos_path, ang_path = directory / "positions.parquet", directory / "angles.parquet"
    for path in (pos_path, ang_path):
        if not path.exists():
            raise InputError(path, "source clip table missing (run `dvc repro data`)")
    pos = read_table(pos_path).to_pandas()
    _require_columns(pos, ["clip_id", *POSITION_COLS], pos_path)
    for clip_id, g in pos.groupby("clip_id", sort=False):
        r = _listed(meta, clip_id, pos_path, manifest_path)
        joints = g[POSITION_COLS].to_numpy().reshape(len(g), len(SMPL_JOINT_NAMES), 3)
        out[clip_id] = SourceClip(clip_id, r.skill, float(r.fps), r.source, r.path, joints=joints)
    ang = read_table(ang_path).to_pandas()
    _require_columns(ang, ["clip_id", *ROOT_COLS], ang_path)
    for clip_id, g in ang.groupby("clip_id", sort=False):
        r = _listed(meta, clip_id, ang_path, manifest_path)
        q = {c[2:]: g[c].to_numpy() for c in g.columns if c.startswith("q_") and not np.all(np.isnan(g[c].to_numpy()))}
        out[clip_id] = SourceClip(
            clip_id,
            r.skill,
            float(r.fps),
            r.source,
            r.path,
            joint_angles=q,
            root_pos=g[ROOT_COLS[:3]].to_numpy(),
            root_quat=g[ROOT_COLS[3:]].to_numpy(),
        )
    missing = [c for c in manifest.clip_id if c not in out]
    if missing:
        raise InputError(
            manifest_path,
            f"clip(s) {missing[:5]} listed but in neither {pos_path.name} nor {ang_path.name} (run `dvc repro data`)",
            field="clip_id",
        )
    return [out[c] for c in manifest.clip_id]


def _manifest_rows(manifest, path: Path) -> dict:
    """clip_id -> the manifest row of each clip, once the columns the clips are rebuilt from are there."""
    from pandas.api.types import is_numeric_dtype  # lazy: as pandas, which the caller has loaded

    _require_columns(manifest, list(MANIFEST_COLUMNS), path)
    if not is_numeric_dtype(manifest["fps"]):
        raise InputError(path, f"frame rates must be numbers, got {manifest['fps'].dtype}", field="fps")
    twice = manifest.clip_id[manifest.clip_id.duplicated()].tolist()
    if twice:
        raise InputError(path, f"clip {twice[0]!r} is listed twice", field="clip_id")
    return {r.clip_id: r for r in manifest.itertuples()}


def _listed(meta: dict, clip_id: str, table: Path, manifest_path: Path):
    if clip_id not in meta:
        raise InputError(
            table,
            f"clip {clip_id!r} is not in the manifest {manifest_path} (the data stage writes both: `dvc repro data`)",
            field="clip_id",
        )
    return meta[clip_id]


def _require_columns(frame, columns: list[str], path: Path) -> None:
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise InputError(path, f"column missing{more}: the data stage writes it (`dvc repro data`)", field=missing[0])
