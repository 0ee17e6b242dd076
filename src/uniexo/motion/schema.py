"""The retarget Parquet schema: one row per frame, MyoLeg reference quantities in SI units.

Columns (all float32 unless noted; world frame, z up, MuJoCo quaternions w-first):

| column                         | meaning                                                         |
|--------------------------------|-----------------------------------------------------------------|
| clip_id (string)               | clip or transition-sequence id                                  |
| skill (string)                 | skill of this frame: walk, turn, backward, run or stand         |
| frame (int32), time (float64)  | frame index from 0, time in s (100 Hz)                          |
| root_pos_{x,y,z}               | free-joint position of MyoLeg's root (m)                        |
| root_quat_{w,x,y,z}            | free-joint orientation                                          |
| root_linvel_{x,y,z}            | root linear velocity, world frame (m/s)                         |
| root_angvel_{x,y,z}            | root angular velocity, world frame (rad/s)                      |
| q_<joint> (28)                 | MyoLeg joint angles/translations in `JOINT_NAMES` order (rad, m) |
| qd_<joint> (28)                | their time derivatives                                          |
| pos_<body>_{x,y,z} (7)         | world positions of `TRACKED_BODIES` (m)                         |
| vel_<body>_{x,y,z} (7)         | their world linear velocities (m/s)                             |
| rot6d_<body>_{0..5} (7)        | their world 6D orientations: the first two columns of the body's |
|                                | rotation matrix (R00, R10, R20, R01, R11, R21), as `envs/layout` |

Orientations are computed once, by forward kinematics where the clip is made (retarget, stitch),
so every environment build only loads them. Tables of schema 1 (no `rot6d_` columns) are refused
with the command that rewrites them.

Arrays go in and out through `MotionClip`, so no stage indexes columns by hand.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from uniexo.errors import InputError
from uniexo.model.myoleg import JOINT_NAMES, NUM_JOINTS, TRACKED_BODIES

FPS = 100.0
XYZ = ("x", "y", "z")
WXYZ = ("w", "x", "y", "z")

ROOT_POS_COLS = [f"root_pos_{a}" for a in XYZ]
ROOT_QUAT_COLS = [f"root_quat_{a}" for a in WXYZ]
ROOT_LINVEL_COLS = [f"root_linvel_{a}" for a in XYZ]
ROOT_ANGVEL_COLS = [f"root_angvel_{a}" for a in XYZ]
Q_COLS = [f"q_{j}" for j in JOINT_NAMES]
QD_COLS = [f"qd_{j}" for j in JOINT_NAMES]
BODY_POS_COLS = [f"pos_{b}_{a}" for b in TRACKED_BODIES for a in XYZ]
BODY_VEL_COLS = [f"vel_{b}_{a}" for b in TRACKED_BODIES for a in XYZ]
BODY_ROT6D_COLS = [f"rot6d_{b}_{k}" for b in TRACKED_BODIES for k in range(6)]
FLOAT_COLS = (
    ROOT_POS_COLS
    + ROOT_QUAT_COLS
    + ROOT_LINVEL_COLS
    + ROOT_ANGVEL_COLS
    + Q_COLS
    + QD_COLS
    + BODY_POS_COLS
    + BODY_VEL_COLS
    + BODY_ROT6D_COLS
)
SCHEMA_VERSION = "2"


def arrow_schema():
    import pyarrow as pa  # lazy: pyarrow is slow; stages and env configs import this module

    cols = [
        pa.field("clip_id", pa.string()),
        pa.field("skill", pa.string()),
        pa.field("frame", pa.int32()),
        pa.field("time", pa.float64()),
    ] + [pa.field(c, pa.float32()) for c in FLOAT_COLS]
    return pa.schema(cols, metadata={b"uniexo_motion_schema": SCHEMA_VERSION.encode(), b"fps": str(FPS).encode()})


@dataclass
class MotionClip:
    """A retargeted clip as arrays; T frames at 100 Hz."""

    clip_id: str
    skill: np.ndarray  # (T,) str: per-frame skill label
    time: np.ndarray  # (T,)
    root_pos: np.ndarray  # (T, 3)
    root_quat: np.ndarray  # (T, 4) wxyz
    root_linvel: np.ndarray  # (T, 3)
    root_angvel: np.ndarray  # (T, 3)
    q: np.ndarray  # (T, 28)
    qd: np.ndarray  # (T, 28)
    body_pos: np.ndarray  # (T, 7, 3)
    body_vel: np.ndarray  # (T, 7, 3)
    body_rot6d: np.ndarray  # (T, 7, 6) world 6D orientations (first two rotation-matrix columns)

    @property
    def num_frames(self) -> int:
        return int(self.time.shape[0])

    def slice(self, start: int, stop: int) -> "MotionClip":
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        return MotionClip(**{k: (v if k == "clip_id" else v[start:stop]) for k, v in kw.items()})

    def check(self, where: str = "motion") -> "MotionClip":
        T = self.num_frames
        shapes = {
            "skill": (T,),
            "root_pos": (T, 3),
            "root_quat": (T, 4),
            "root_linvel": (T, 3),
            "root_angvel": (T, 3),
            "q": (T, NUM_JOINTS),
            "qd": (T, NUM_JOINTS),
            "body_pos": (T, len(TRACKED_BODIES), 3),
            "body_vel": (T, len(TRACKED_BODIES), 3),
            "body_rot6d": (T, len(TRACKED_BODIES), 6),
        }
        for name, shape in shapes.items():
            value = getattr(self, name)
            if value.shape != shape:
                raise InputError(where, f"clip {self.clip_id}: shape {value.shape}, expected {shape}", field=name)
            if name != "skill" and not np.all(np.isfinite(value)):
                frame, *rest = np.argwhere(~np.isfinite(value))[0]
                raise InputError(
                    where,
                    f"clip {self.clip_id}: non-finite value {value[(frame, *rest)]} at frame {frame}",
                    field=_column_of(name, rest, value.shape[1:]),
                )
        if not np.all(np.isfinite(self.time)):
            frame = int(np.argwhere(~np.isfinite(self.time))[0][0])
            raise InputError(
                where, f"clip {self.clip_id}: non-finite value {self.time[frame]} at frame {frame}", field="time"
            )
        return self


def to_table(clips: list[MotionClip], where: str = "motion table"):
    """Concatenate clips into one Arrow table in the retarget schema; a NaN or inf in any clip is refused, naming
    `where` (the file it is for), the clip and the column (Parquet would keep it, and every reader after)."""
    import pyarrow as pa  # lazy: pyarrow is slow; stages and env configs import this module

    schema = arrow_schema()
    if not clips:
        return schema.empty_table()
    for c in clips:
        c.check(where)
    columns: dict[str, np.ndarray] = {
        "clip_id": np.concatenate([np.full(c.num_frames, c.clip_id, dtype=object) for c in clips]),
        "skill": np.concatenate([np.asarray(c.skill, dtype=object) for c in clips]),
        "frame": np.concatenate([np.arange(c.num_frames, dtype=np.int32) for c in clips]),
        "time": np.concatenate([c.time for c in clips]).astype(np.float64),
    }
    flat = np.concatenate([_flat(c) for c in clips], axis=0)
    for i, name in enumerate(FLOAT_COLS):
        columns[name] = flat[:, i]
    return pa.table({f.name: pa.array(columns[f.name], type=f.type) for f in schema}, schema=schema)


def _flat(c: MotionClip) -> np.ndarray:
    T = c.num_frames
    return np.concatenate(
        [
            c.root_pos,
            c.root_quat,
            c.root_linvel,
            c.root_angvel,
            c.q,
            c.qd,
            c.body_pos.reshape(T, -1),
            c.body_vel.reshape(T, -1),
            c.body_rot6d.reshape(T, -1),
        ],
        axis=1,
    ).astype(np.float32)


def from_table(table, where: str = "motion table") -> list[MotionClip]:
    """Split an Arrow table in the retarget schema back into clips (in order of appearance)."""
    missing = [f.name for f in arrow_schema() if f.name not in table.column_names]
    if missing and set(missing) <= set(BODY_ROT6D_COLS):
        raise InputError(
            where,
            f"motion table of an older schema (version {_version(table)}, no tracked-body orientations, "
            f"schema {SCHEMA_VERSION} stores them): re-run `dvc repro retarget` (and `dvc repro stitch`), "
            "or `uniexo retarget` for a CLI output",
            field=missing[0],
        )
    if missing:
        raise InputError(
            where, f"not a uniexo motion table: missing columns {missing[:5]}{'...' if len(missing) > 5 else ''}"
        )
    clip_ids = np.asarray(table.column("clip_id").to_pylist(), dtype=object)
    _check_columns(table, clip_ids, where)
    skills = np.asarray(table.column("skill").to_pylist(), dtype=object)
    time = table.column("time").to_numpy()
    flat = (
        np.stack([table.column(c).to_numpy().astype(np.float64) for c in FLOAT_COLS], axis=1)
        if len(time)
        else np.zeros((0, len(FLOAT_COLS)))
    )
    bad = ~np.isfinite(flat)
    if bad.any() or not np.all(np.isfinite(time)):
        row, j = np.argwhere(bad)[0] if bad.any() else (int(np.argwhere(~np.isfinite(time))[0][0]), None)
        column = FLOAT_COLS[j] if j is not None else "time"
        value = flat[row, j] if j is not None else time[row]
        raise InputError(where, f"clip {clip_ids[row]}: non-finite value {value} in row {row}", field=column)
    out: list[MotionClip] = []
    if len(time) == 0:
        return out
    change = np.flatnonzero(clip_ids[1:] != clip_ids[:-1]) + 1
    bounds = np.concatenate([[0], change, [len(time)]])
    nb = len(TRACKED_BODIES)
    for s, e in zip(bounds[:-1], bounds[1:]):
        f = flat[s:e]
        i = 0

        def take(n: int) -> np.ndarray:
            nonlocal i
            v = f[:, i : i + n]
            i += n
            return v

        root_pos, root_quat, root_linvel, root_angvel = take(3), take(4), take(3), take(3)
        q, qd = take(NUM_JOINTS), take(NUM_JOINTS)
        body_pos, body_vel = take(3 * nb).reshape(-1, nb, 3), take(3 * nb).reshape(-1, nb, 3)
        body_rot6d = take(6 * nb).reshape(-1, nb, 6)
        out.append(
            MotionClip(
                str(clip_ids[s]),
                skills[s:e],
                time[s:e],
                root_pos,
                root_quat,
                root_linvel,
                root_angvel,
                q,
                qd,
                body_pos,
                body_vel,
                body_rot6d,
            )
        )
    return out


def _check_columns(table, clip_ids: np.ndarray, where: str) -> None:
    """Every column of the schema holds its type and no nulls (a string in a float column, a missing clip id)."""
    import pyarrow as pa  # lazy: as in arrow_schema

    for f in arrow_schema():
        col = table.column(f.name)
        numeric = pa.types.is_floating(col.type) or pa.types.is_integer(col.type)
        text = pa.types.is_string(col.type) or pa.types.is_large_string(col.type)
        if not (text if pa.types.is_string(f.type) else numeric):
            raise InputError(
                where,
                f"type {col.type}; expected {'strings' if pa.types.is_string(f.type) else 'numbers'}",
                field=f.name,
            )
        if col.null_count:
            row = int(np.flatnonzero(col.is_null().to_numpy(zero_copy_only=False))[0])
            raise InputError(where, f"clip {clip_ids[row]}: null in row {row}; expected a value", field=f.name)


def _column_of(name: str, index: list, shape: tuple[int, ...]) -> str:
    """The table column of element `index` (after the frame axis, of `shape`) of MotionClip array `name`."""
    cols = {
        "root_pos": ROOT_POS_COLS,
        "root_quat": ROOT_QUAT_COLS,
        "root_linvel": ROOT_LINVEL_COLS,
        "root_angvel": ROOT_ANGVEL_COLS,
        "q": Q_COLS,
        "qd": QD_COLS,
        "body_pos": BODY_POS_COLS,
        "body_vel": BODY_VEL_COLS,
        "body_rot6d": BODY_ROT6D_COLS,
    }.get(name)
    if cols is None or not index:
        return name
    flat = int(np.ravel_multi_index(tuple(int(i) for i in index), shape))
    return cols[flat] if flat < len(cols) else name


def _version(table) -> str:
    meta = table.schema.metadata or {}
    return meta.get(b"uniexo_motion_schema", b"unknown").decode()


def read_motion(path: str | Path) -> list[MotionClip]:
    from uniexo.io import read_table  # lazy: io (socket, tempfile: ~10 ms) would add 10 % to the env config

    return from_table(read_table(path, "motion table"), where=str(path))


def write_motion(path: str | Path, clips: list[MotionClip], metadata: dict[str, str] | None = None) -> None:
    from uniexo.io import write_parquet  # lazy: as read_table

    write_parquet(path, to_table(clips, where=str(path)), metadata)
