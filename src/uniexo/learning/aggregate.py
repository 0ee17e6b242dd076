"""The DAgger aggregate set D_r, out of core: sharded `.pt` files of labelled 30-step sequences plus a manifest.

One round of the paper adds 4 x 8192 envs x 30 steps (983,040 pairs, about 3 GB of float16 observations),
so the set lives on disk and is streamed: `AggregateSet.iter_batches` holds one shard at a time (plus fewer
than `batch_size` carried-over sequences), whatever the number of rounds.

Layout of a set directory:
- `manifest.json`: format, sequence length, the fields (dtype and per-sequence shape), the shards (file,
  round, number of sequences) in order, the sequences per round and in total. Written last, atomically:
  a set without a manifest is not a set.
- `r<round>-<index>.pt`: `torch.save` of {field: tensor [n, T, ...]}, read with `weights_only=True`.
  Fields: `obs/<group>` (observation groups, float16 by default), `teacher_actions` (float32),
  `skill_id` (int64, per step: an env may change skill at a reset), `dones` (bool, per step: the
  episode ended after that step, rsl_rl's convention).

DVC needs each round's output self-contained, so `append_round(dir, r, ..., previous=prev_dir)` first
HARD-LINKS the previous round's shards into `dir` (a copy where links fail, e.g. across file systems):
no extra disk, and the shards are never written in place (atomic replace), so neither copy can change
the other. A round's sequences are shuffled before sharding, so every shard mixes skills and envs
(`iter_batches` shuffles the shard order and the sequences within a shard, not across shards).
"""

from __future__ import annotations

import json
import os
import shutil
import weakref
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import torch

from uniexo.errors import InputError
from uniexo.io import atomic_path

FORMAT = "uniexo-aggregate-1"
MANIFEST = "manifest.json"
OBS_PREFIX = "obs/"
LABELS = ("teacher_actions", "skill_id", "dones")
DTYPES = {
    "float16": torch.float16,
    "bfloat16": torch.bfloat16,
    "float32": torch.float32,
    "int64": torch.int64,
    "bool": torch.bool,
}
_LABEL_DTYPES = {"teacher_actions": torch.float32, "skill_id": torch.int64, "dones": torch.bool}


def _dtype_name(dtype: torch.dtype) -> str:
    return next(k for k, v in DTYPES.items() if v == dtype)


def flatten_sequences(sequences: Mapping[str, Any]) -> dict[str, torch.Tensor]:
    """{"obs": {group: [S, T, D]}, "teacher_actions": [S, T, A], "skill_id": [S, T], "dones": [S, T]} ->
    the stored field names (`obs/<group>`, ...)."""
    obs = sequences.get("obs")
    if not isinstance(obs, Mapping) or not obs:
        raise ValueError("sequences need an 'obs' mapping of observation groups")
    missing = [k for k in LABELS if k not in sequences]
    if missing:
        raise ValueError(f"sequences lack {missing} (need 'obs' and {list(LABELS)})")
    unknown = sorted(set(sequences) - {"obs", *LABELS})
    if unknown:
        raise ValueError(f"unknown sequence fields {unknown}")
    flat = {OBS_PREFIX + g: torch.as_tensor(v) for g, v in obs.items()}
    flat.update({k: torch.as_tensor(sequences[k]) for k in LABELS})
    return flat


def _nest(flat: Mapping[str, torch.Tensor]) -> dict[str, Any]:
    out: dict[str, Any] = {"obs": {}}
    for k, v in flat.items():
        if k.startswith(OBS_PREFIX):
            out["obs"][k[len(OBS_PREFIX) :]] = v
        else:
            out[k] = v
    return out


def _prepare(flat: dict[str, torch.Tensor], obs_dtype: torch.dtype) -> dict[str, torch.Tensor]:
    lead = {k: tuple(v.shape[:2]) for k, v in flat.items()}
    if len(set(lead.values())) != 1 or any(v.dim() < 2 for v in flat.values()):
        raise ValueError(f"every field must be [sequences, steps, ...] with the same two leading sizes, got {lead}")
    out = {}
    for k, v in flat.items():
        if k.startswith(OBS_PREFIX):
            if not v.is_floating_point():
                raise ValueError(f"observation field {k} must be floating point, got {v.dtype}")
            out[k] = v.detach().to("cpu", obs_dtype).contiguous()
        else:
            want_dims = 3 if k == "teacher_actions" else 2
            if v.dim() != want_dims:
                raise ValueError(
                    f"{k} must have {want_dims} dims [sequences, steps{', A' if want_dims == 3 else ''}], "
                    f"got shape {tuple(v.shape)}"
                )
            out[k] = v.detach().to("cpu", _LABEL_DTYPES[k]).contiguous()
    return out


def _fields_of(data: Mapping[str, torch.Tensor]) -> dict[str, dict[str, Any]]:
    return {k: {"dtype": _dtype_name(v.dtype), "shape": list(v.shape[1:])} for k, v in sorted(data.items())}


def _link_or_copy(src: Path, dst: Path) -> None:
    if dst.exists() or dst.is_symlink():
        if dst.exists() and os.path.samefile(src, dst):
            return
        dst.unlink()
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _write_manifest(directory: Path, manifest: dict[str, Any]) -> None:
    with atomic_path(directory / MANIFEST) as tmp:
        tmp.write_text(json.dumps(manifest, indent=1) + "\n")


def append_round(
    directory: str | Path,
    round_index: int,
    sequences: Mapping[str, Any],
    *,
    previous: str | Path | None = None,
    shard_sequences: int = 1024,
    obs_dtype: torch.dtype | str = torch.float16,
    seed: int = 0,
) -> dict[str, Any]:
    """Add round `round_index`'s labelled sequences to the set in `directory`; return the new manifest.

    `previous`: a set to start from (its shards hard-linked into `directory`, which must hold no set yet);
    without it `directory` grows in place (or starts empty). Rounds must increase. Shards are written
    atomically, the manifest last.
    """
    directory = Path(directory)
    obs_dtype = DTYPES[obs_dtype] if isinstance(obs_dtype, str) else obs_dtype
    if round_index < 0:
        raise ValueError(f"round must be >= 0, got {round_index}")
    if shard_sequences < 1:
        raise ValueError(f"shard_sequences must be >= 1, got {shard_sequences}")
    directory.mkdir(parents=True, exist_ok=True)
    if previous is not None:
        previous = Path(previous)
        if previous.resolve() == directory.resolve():
            raise ValueError(f"previous set {previous} is the output directory itself")
        if (directory / MANIFEST).exists():
            raise ValueError(f"{directory} already holds a set; start from {previous} into an empty directory")
        base = AggregateSet(previous)
        for shard in base.manifest["shards"]:
            _link_or_copy(previous / shard["file"], directory / shard["file"])
        manifest = json.loads(json.dumps(base.manifest))
    elif (directory / MANIFEST).exists():
        manifest = json.loads(json.dumps(AggregateSet(directory).manifest))
    else:
        manifest = None

    data = _prepare(flatten_sequences(sequences), obs_dtype)
    n, steps = next(iter(data.values())).shape[:2]
    fields = _fields_of(data)
    if manifest is not None:
        if fields != manifest["fields"]:
            raise ValueError(f"round {round_index}'s fields {fields} differ from the set's {manifest['fields']}")
        last = max((s["round"] for s in manifest["shards"]), default=-1)
        if round_index <= last:
            raise ValueError(f"round {round_index} must come after the set's last round {last}")
    else:
        manifest = {"format": FORMAT, "sequence_length": int(steps), "fields": fields, "shards": []}

    order = torch.randperm(n, generator=torch.Generator().manual_seed(seed + 7919 * round_index))
    for i, start in enumerate(range(0, n, shard_sequences)):
        idx = order[start : start + shard_sequences]
        name = f"r{round_index:02d}-{i:05d}.pt"
        with atomic_path(directory / name) as tmp:
            torch.save({k: v[idx].clone() for k, v in data.items()}, tmp)
        manifest["shards"].append({"file": name, "round": int(round_index), "sequences": int(idx.numel())})
    rounds: dict[str, int] = {}
    for s in manifest["shards"]:
        rounds[str(s["round"])] = rounds.get(str(s["round"]), 0) + s["sequences"]
    manifest["rounds"] = rounds
    manifest["total_sequences"] = sum(rounds.values())
    _write_manifest(directory, manifest)
    return manifest


class _Shard:
    """One loaded shard (a class so the set can count live shards through weak references)."""

    def __init__(self, data: dict[str, torch.Tensor]) -> None:
        self.data = data


class AggregateSet:
    """A set written by `append_round`, validated on opening; data is read one shard at a time."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.manifest_path = self.directory / MANIFEST
        self.manifest = _read_manifest(self.manifest_path)
        self.sequence_length: int = self.manifest["sequence_length"]
        self.fields: dict[str, dict[str, Any]] = self.manifest["fields"]
        self.shard_loads = 0  # shards read so far
        self.peak_live_shards = 0  # the most shards alive at once (memory bound: 1 while iterating)
        self._live: weakref.WeakSet[_Shard] = weakref.WeakSet()

    @property
    def shards(self) -> list[dict[str, Any]]:
        return self.manifest["shards"]

    @property
    def num_sequences(self) -> int:
        return int(self.manifest["total_sequences"])

    @property
    def num_pairs(self) -> int:
        """State-action pairs (sequences x steps), the paper's unit (983,040 per round)."""
        return self.num_sequences * self.sequence_length

    @property
    def rounds(self) -> dict[int, int]:
        """Sequences per round."""
        return {int(r): int(n) for r, n in self.manifest["rounds"].items()}

    @property
    def obs_groups(self) -> list[str]:
        return [k[len(OBS_PREFIX) :] for k in self.fields if k.startswith(OBS_PREFIX)]

    def load_shard(self, i: int) -> dict[str, Any]:
        """Shard `i` as {"obs": {group: ...}, "teacher_actions", "skill_id", "dones"}, checked against the manifest."""
        return _nest(self._load(i).data)

    def _load(self, i: int) -> _Shard:
        entry = self.shards[i]
        path = self.directory / entry["file"]
        try:
            data = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # noqa: BLE001 - any unreadable file is the same input error
            raise InputError(path, f"unreadable shard: {exc}") from exc
        if not isinstance(data, dict) or set(data) != set(self.fields):
            got = sorted(data) if isinstance(data, dict) else type(data).__name__
            raise InputError(
                path, f"fields {got}, manifest {self.manifest_path} lists {sorted(self.fields)}", field="fields"
            )
        for k, spec in self.fields.items():
            v = data[k]
            want = (entry["sequences"], *spec["shape"])
            if not isinstance(v, torch.Tensor) or tuple(v.shape) != want or _dtype_name(v.dtype) != spec["dtype"]:
                got = f"{v.dtype} {tuple(v.shape)}" if isinstance(v, torch.Tensor) else type(v).__name__
                raise InputError(path, f"expected {spec['dtype']} {want} (manifest), got {got}", field=k)
        shard = _Shard(data)
        self.shard_loads += 1
        self._live.add(shard)
        self.peak_live_shards = max(self.peak_live_shards, len(self._live))
        return shard

    def iter_batches(self, batch_size: int, seed: int = 0, drop_last: bool = False) -> Iterator[dict[str, Any]]:
        """Shuffled batches of whole sequences ({"obs": {group: [B, T, D]}, labels [B, T, ...]}, stored dtypes).

        Shards are visited in a seeded random order, one at a time; the sequences of a shard in a random
        order; fewer than `batch_size` left at a shard's end are copied and lead the next shard's first batch.
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        gen = torch.Generator().manual_seed(seed)
        carry: dict[str, torch.Tensor] | None = None
        for i in torch.randperm(len(self.shards), generator=gen).tolist():
            shard = self._load(i)
            n = self.shards[i]["sequences"]
            perm = torch.randperm(n, generator=gen)
            pos = 0
            if carry is not None:  # complete the carried-over batch first
                pos = min(batch_size - _rows(carry), n)
                carry = {k: torch.cat([carry[k], v[perm[:pos]]]) for k, v in shard.data.items()}
                if _rows(carry) == batch_size:
                    yield _nest(carry)
                    carry = None
            while pos + batch_size <= n:
                yield _nest({k: v[perm[pos : pos + batch_size]] for k, v in shard.data.items()})
                pos += batch_size
            if pos < n:  # indexing copies: the carry keeps nothing of the shard alive
                carry = {k: v[perm[pos:]] for k, v in shard.data.items()}
            del shard  # before the next load: one shard alive at a time
        if carry is not None and not drop_last:
            yield _nest(carry)


def _rows(data: Mapping[str, torch.Tensor]) -> int:
    return next(iter(data.values())).shape[0]


def _read_manifest(path: Path) -> dict[str, Any]:
    if not path.exists():
        raise InputError(path, "no aggregate-set manifest here (written by uniexo.learning.aggregate.append_round)")
    try:
        m = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(path, f"not valid JSON: {exc}") from exc
    if not isinstance(m, dict):
        raise InputError(path, f"expected a JSON object, got {type(m).__name__}", field="<root>")
    if m.get("format") != FORMAT:
        raise InputError(path, f"expected format {FORMAT!r}, got {m.get('format')!r}", field="format")
    steps = m.get("sequence_length")
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
        raise InputError(path, f"expected an integer >= 1, got {steps!r}", field="sequence_length")
    fields = m.get("fields")
    if not isinstance(fields, dict):
        raise InputError(path, f"expected a mapping of field -> dtype and shape, got {fields!r}", field="fields")
    missing = [k for k in LABELS if k not in fields] + (
        [] if any(k.startswith(OBS_PREFIX) for k in fields) else [OBS_PREFIX + "<group>"]
    )
    if missing:
        raise InputError(path, f"missing fields {missing}", field="fields")
    for k, spec in fields.items():
        if not isinstance(spec, dict) or spec.get("dtype") not in DTYPES:
            got = spec.get("dtype") if isinstance(spec, dict) else spec
            raise InputError(path, f"expected a dtype in {sorted(DTYPES)}, got {got!r}", field=f"fields.{k}.dtype")
        shape = spec.get("shape")
        if not (isinstance(shape, list) and shape and all(isinstance(d, int) and d >= 1 for d in shape)):
            raise InputError(path, f"expected a list of positive sizes, got {shape!r}", field=f"fields.{k}.shape")
        if shape[0] != steps:
            raise InputError(path, f"first size {shape[0]} != sequence_length {steps}", field=f"fields.{k}.shape")
    shards = m.get("shards")
    if not isinstance(shards, list):
        raise InputError(path, f"expected a list, got {type(shards).__name__}", field="shards")
    counts: dict[str, int] = {}
    for i, s in enumerate(shards):
        if not isinstance(s, dict):
            raise InputError(path, f"expected an object, got {s!r}", field=f"shards[{i}]")
        name = s.get("file")
        if not isinstance(name, str) or not name or Path(name).name != name:
            raise InputError(path, f"expected a file name inside the set, got {name!r}", field=f"shards[{i}].file")
        if not (path.parent / name).is_file():
            raise InputError(path, f"shard {name} does not exist in {path.parent}", field=f"shards[{i}].file")
        for key, low in (("round", 0), ("sequences", 1)):
            v = s.get(key)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise InputError(path, f"expected an integer >= {low}, got {v!r}", field=f"shards[{i}].{key}")
        counts[str(s["round"])] = counts.get(str(s["round"]), 0) + s["sequences"]
    if m.get("rounds") != counts:
        raise InputError(path, f"expected {counts} (the shards' sum), got {m.get('rounds')!r}", field="rounds")
    if m.get("total_sequences") != sum(counts.values()):
        raise InputError(
            path, f"expected {sum(counts.values())}, got {m.get('total_sequences')!r}", field="total_sequences"
        )
    return m
