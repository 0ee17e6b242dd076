"""The rollout dataset of stage `record_rollouts`: Parquet partitioned by skill, read back per rollout.

Layout under `artifacts.rollouts()`:
    steps/skill=<label>/part-0.parquet   one row per recorded 100 Hz step (hive partition `skill`)
    episodes.parquet                     one row per rollout

`steps` columns (legs `l`, `r`; SI units, angles in rad):

| column                 | type    | meaning                                                              |
|------------------------|---------|----------------------------------------------------------------------|
| rollout                | int32   | rollout id (joins `episodes`)                                        |
| step                   | int32   | frame from the rollout start (100 Hz); 0 = the start state (RSI)     |
| time_s                 | float64 | step / 100                                                           |
| skill (partition key)  | string  | label of the reference frame: walk, turn, backward, run or stand     |
| hip_angle_{l,r}        | float32 | hip flexion angle (flexion positive)                                 |
| hip_vel_{l,r}          | float32 | hip flexion angular velocity (rad/s)                                 |
| hip_moment_{l,r}       | float32 | sagittal hip net moment, muscles + passive (N*m, `envs.hip_signals`) |
| contact_{l,r}          | bool    | foot or toes touch sensor above 1 N                                  |
| gait_phase_{l,r}       | float32 | touchdown-to-touchdown phase in [0, 1), NaN outside complete strides |

`episodes` columns: rollout (int32), item (string: clip or sequence id), source ("clip" or
"sequence"), split ("train" or "validation": the clip's split; sequences are built from training clips),
steps (int32), terminated (bool: ended by the tracking-failure termination, not the clip's end or the
recording limit).

A transition sequence's rows spread over several partitions; `read_rollouts` puts every rollout back
together in step order.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uniexo.errors import InputError
from uniexo.io import read_table

LEGS = ("l", "r")
SIGNALS = ("hip_angle", "hip_vel", "hip_moment", "contact", "gait_phase")
STEP_COLUMNS = ("rollout", "step", "time_s", *(f"{s}_{leg}" for s in SIGNALS for leg in LEGS))
EPISODE_COLUMNS = ("rollout", "item", "source", "split", "steps", "terminated")
SPLITS = ("train", "validation")
SOURCES = ("clip", "sequence")
RATE_HZ = 100.0


@dataclass
class Rollout:
    """One recorded episode; per-step arrays (T,) or (T, 2) with legs in `LEGS` order."""

    rollout: int
    item: str
    source: str
    split: str
    terminated: bool
    skill: np.ndarray  # (T,) str
    angle: np.ndarray  # (T, 2) rad
    velocity: np.ndarray  # (T, 2) rad/s
    moment: np.ndarray  # (T, 2) N*m
    contact: np.ndarray  # (T, 2) bool
    phase: np.ndarray  # (T, 2) float, NaN outside complete strides

    @property
    def steps(self) -> int:
        return len(self.skill)


def steps_dir(root: Path) -> Path:
    return Path(root) / "steps"


def episodes_file(root: Path) -> Path:
    return Path(root) / "episodes.parquet"


def write_rollouts(root: Path, rollouts: list[Rollout]) -> dict[str, int]:
    """Write `rollouts` under `root` (a fresh folder); returns the row count per skill partition."""
    import pyarrow as pa  # lazy: pyarrow is slow; record_rollouts/train_predictor import this module
    import pyarrow.parquet as pq  # lazy: as pyarrow

    root = Path(root)
    empty = [r.rollout for r in rollouts if r.steps == 0]
    if empty:
        raise ValueError(f"rollouts {empty} have no steps")
    episodes = pa.table(
        {
            "rollout": pa.array([r.rollout for r in rollouts], pa.int32()),
            "item": pa.array([r.item for r in rollouts], pa.string()),
            "source": pa.array([r.source for r in rollouts], pa.string()),
            "split": pa.array([r.split for r in rollouts], pa.string()),
            "steps": pa.array([r.steps for r in rollouts], pa.int32()),
            "terminated": pa.array([r.terminated for r in rollouts], pa.bool_()),
        }
    )
    root.mkdir(parents=True, exist_ok=True)
    pq.write_table(episodes, episodes_file(root), compression="zstd")
    cat = lambda f: np.concatenate([f(r) for r in rollouts]) if rollouts else np.zeros(0)  # noqa: E731
    skill = cat(lambda r: np.asarray(r.skill, dtype=str))
    cols = {
        "rollout": pa.array(cat(lambda r: np.full(r.steps, r.rollout)).astype(np.int32)),
        "step": pa.array(cat(lambda r: np.arange(r.steps)).astype(np.int32)),
        "time_s": pa.array(cat(lambda r: np.arange(r.steps) / RATE_HZ).astype(np.float64)),
    }
    fields = {
        "hip_angle": "angle",
        "hip_vel": "velocity",
        "hip_moment": "moment",
        "contact": "contact",
        "gait_phase": "phase",
    }
    for name, attr in fields.items():
        values = cat(lambda r: np.asarray(getattr(r, attr)).reshape(r.steps, 2)).reshape(-1, 2)
        values = values.astype(bool if name == "contact" else np.float32)
        for j, leg in enumerate(LEGS):
            cols[f"{name}_{leg}"] = pa.array(values[:, j])
    table = pa.table(cols)
    counts = {}
    for label in sorted(set(skill.tolist())):
        part = steps_dir(root) / f"skill={label}"
        part.mkdir(parents=True)
        rows = table.filter(pa.array(skill == label))
        pq.write_table(rows, part / "part-0.parquet", compression="zstd")
        counts[label] = rows.num_rows
    return counts


def read_rollouts(root: Path) -> list[Rollout]:
    """Every rollout under `root`, its steps in order; InputError naming the file on a foreign layout."""
    root = Path(root)
    ep_path, steps = episodes_file(root), steps_dir(root)
    if not ep_path.exists() or not steps.is_dir():
        raise InputError(root, "not a rollout set: expected episodes.parquet and steps/ (stage record_rollouts)")
    episodes = read_table(ep_path).to_pydict()
    missing = [c for c in EPISODE_COLUMNS if c not in episodes]
    if missing:
        raise InputError(ep_path, f"missing columns {missing}", field=missing[0])
    parts = sorted(p for p in steps.iterdir() if p.is_dir() and p.name.startswith("skill="))
    tables, labels = [], []
    for part in parts:
        t = read_table(part / "part-0.parquet")
        missing = [c for c in STEP_COLUMNS if c not in t.column_names]
        if missing:
            raise InputError(part / "part-0.parquet", f"missing columns {missing}", field=missing[0])
        tables.append({c: t.column(c).to_numpy() for c in STEP_COLUMNS})
        labels.append(np.full(t.num_rows, part.name.removeprefix("skill="), dtype=object))
    if not tables:
        raise InputError(steps, "no skill partitions")
    rows = {c: np.concatenate([t[c] for t in tables]) for c in STEP_COLUMNS}
    skill = np.concatenate(labels)
    order = np.lexsort((rows["step"], rows["rollout"]))
    rows = {c: v[order] for c, v in rows.items()}
    skill = skill[order]
    bounds = np.searchsorted(rows["rollout"], np.asarray(episodes["rollout"]), side="left")
    out = []
    for k, rid in enumerate(episodes["rollout"]):
        n = int(episodes["steps"][k])
        sl = slice(int(bounds[k]), int(bounds[k]) + n)
        if (
            n == 0
            or not np.array_equal(rows["rollout"][sl], np.full(n, rid))
            or not np.array_equal(rows["step"][sl], np.arange(n))
        ):
            raise InputError(steps, f"rollout {rid}: steps do not match episodes.parquet ({n} expected)", field="step")
        pair = lambda name, dtype=np.float64: np.stack(  # noqa: E731
            [rows[f"{name}_{leg}"][sl] for leg in LEGS], axis=1
        ).astype(dtype)
        out.append(
            Rollout(
                rollout=int(rid),
                item=str(episodes["item"][k]),
                source=str(episodes["source"][k]),
                split=str(episodes["split"][k]),
                terminated=bool(episodes["terminated"][k]),
                skill=skill[sl].astype(str),
                angle=pair("hip_angle"),
                velocity=pair("hip_vel"),
                moment=pair("hip_moment"),
                contact=pair("contact", bool),
                phase=pair("gait_phase"),
            )
        )
    return out
