"""Typed configuration: `params.yaml` loaded into dataclasses, one section per stage.

A value written as ``{smoke: A, paper: B}`` is resolved to the active profile's value (the
top-level ``profile`` key), so both scales live side by side in one file and
``dvc exp run -S profile=paper`` switches every stage at once. Unknown keys and wrong types are
rejected with a message naming the dotted key.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from uniexo.errors import InputError

PROFILES = ("smoke", "paper")
Profile = Literal["smoke", "paper"]
DEFAULT_PARAMS = Path("params.yaml")


# ---------------------------------------------------------------------------------------------
# Stage sections. Library modules own the configs of their algorithms; these compose them.
# ---------------------------------------------------------------------------------------------


@dataclass
class DataConfig:
    """Stage `data`: where clips come from and how they are split."""

    source: str = "synthetic"  # "synthetic" or a folder of real clips (BVH / SMPL .npz / MyoSkeleton .npz)
    manifest: str = "MANIFEST.tsv"  # skill labels for real data: a file inside `source` (columns file, skill)
    on_bad_clip: Literal["error", "skip"] = "error"
    test_fraction: float = 0.1
    synthetic: dict[str, Any] = field(default_factory=dict)  # uniexo.motion.synthetic.SyntheticConfig fields


@dataclass
class RetargetStageConfig:
    """Stage `retarget`: IK settings (uniexo.motion.retarget.RetargetConfig fields) and workers."""

    workers: int = 2
    on_bad_clip: Literal["error", "skip"] = "error"
    ik: dict[str, Any] = field(default_factory=dict)


@dataclass
class StitchConfig:
    """Stage `stitch`: transition sequences through a standing pose (paper Sec. III-D)."""

    num_sequences: int = 600
    clips_min: int = 2
    clips_max: int = 4
    stand_seconds: float = 1.5
    blend_seconds: float = 0.5
    max_junction_jump_m: float = 0.01  # paper: pelvis continuous to within 1 cm


@dataclass
class Config:
    """The whole of params.yaml."""

    profile: Profile = "smoke"
    seed: int = 0
    data: DataConfig = field(default_factory=DataConfig)
    retarget: RetargetStageConfig = field(default_factory=RetargetStageConfig)
    stitch: StitchConfig = field(default_factory=StitchConfig)


# ---------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------


def load_config(path: str | Path = DEFAULT_PARAMS, overrides: dict[str, Any] | None = None) -> Config:
    """Read params.yaml (plus dotted-key overrides) into a Config, resolving profile values."""
    import yaml

    path = Path(path)
    if not path.exists():
        raise InputError(path, "params file not found (run from the repository root)")
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise InputError(path, f"not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise InputError(path, "top level must be a mapping of sections")
    for key, value in (overrides or {}).items():
        _set_dotted(raw, key, value)
    profile = raw.get("profile", "smoke")
    if profile not in PROFILES:
        raise InputError(path, f"must be one of {PROFILES}, got {profile!r}", field="profile")
    return from_dict(Config, raw, profile=profile, where=str(path))


def from_dict(cls: type, data: Any, *, profile: str, where: str, prefix: str = "") -> Any:
    """Build dataclass `cls` from a mapping, checking keys and types recursively."""
    if not isinstance(data, dict):
        raise InputError(where, f"expected a mapping, got {type(data).__name__}", field=prefix or "<root>")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        key = f"{prefix}.{unknown[0]}" if prefix else unknown[0]
        raise InputError(where, f"unknown key (known keys here: {sorted(names)})", field=key)
    kwargs = {}
    for name in names & set(data):
        key = f"{prefix}.{name}" if prefix else name
        kwargs[name] = _coerce(hints[name], resolve_profile(data[name], profile), profile=profile, where=where, key=key)
    return cls(**kwargs)


def resolve_profile(value: Any, profile: str) -> Any:
    """``{smoke: a, paper: b}`` -> the active profile's value; recurse into other mappings/lists."""
    if isinstance(value, dict) and value and set(value) <= set(PROFILES) and set(value) == set(PROFILES):
        return resolve_profile(value[profile], profile)
    if isinstance(value, dict):
        return {k: resolve_profile(v, profile) for k, v in value.items()}
    if isinstance(value, list):
        return [resolve_profile(v, profile) for v in value]
    return value


def _coerce(tp: Any, value: Any, *, profile: str, where: str, key: str) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, profile=profile, where=where, prefix=key)
    if tp is Any:
        return value
    if origin is Literal:
        if value not in get_args(tp):
            raise InputError(where, f"must be one of {get_args(tp)}, got {value!r}", field=key)
        return value
    if origin in (typing.Union, types.UnionType):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(arg, value, profile=profile, where=where, key=key)
            except InputError as exc:
                errors.append(exc.problem)
        raise InputError(where, " / ".join(errors), field=key)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise InputError(where, f"expected a list, got {type(value).__name__} {value!r}", field=key)
        args = get_args(tp)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise InputError(where, f"expected {len(args)} items, got {len(value)}", field=key)
            items = [_coerce(a, v, profile=profile, where=where, key=f"{key}[{i}]") for i, (a, v) in enumerate(zip(args, value))]
        else:
            item_tp = args[0] if args else Any
            items = [_coerce(item_tp, v, profile=profile, where=where, key=f"{key}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise InputError(where, f"expected a mapping, got {type(value).__name__} {value!r}", field=key)
        kt, vt = get_args(tp) or (Any, Any)
        return {_coerce(kt, k, profile=profile, where=where, key=key): _coerce(vt, v, profile=profile, where=where, key=f"{key}.{k}") for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(where, f"expected a number, got {value!r}", field=key)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(where, f"expected an integer, got {value!r}", field=key)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(where, f"expected true or false, got {value!r}", field=key)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise InputError(where, f"expected a string, got {value!r}", field=key)
        return value
    raise TypeError(f"config type {tp!r} at {key} is not supported by the loader")


def check_library_sections(cfg: Config, where: str = "params.yaml") -> None:
    """Build the library configs that params hold as free-form mappings, so bad keys surface early."""
    from uniexo.motion.retarget import RetargetConfig
    from uniexo.motion.synthetic import SyntheticConfig

    build_dataclass(SyntheticConfig, cfg.data.synthetic, where=where, key="data.synthetic").validate()
    RetargetConfig.from_dict(cfg.retarget.ik)


def build_dataclass(cls: type, data: dict[str, Any], *, where: str, key: str) -> Any:
    """Build a library config (e.g. RetargetConfig) from a free-form params mapping, checking keys/types."""
    return from_dict(cls, data, profile="smoke", where=where, prefix=key)


def _set_dotted(raw: dict, dotted: str, value: Any) -> None:
    node = raw
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def to_flat_dict(obj: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten a (dataclass) config into dotted keys, for MLflow params."""
    if dataclasses.is_dataclass(obj):
        obj = dataclasses.asdict(obj)
    out: dict[str, Any] = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(to_flat_dict(v, f"{prefix}.{k}" if prefix else str(k)))
    else:
        out[prefix] = obj
    return out
