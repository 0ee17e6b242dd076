"""The one loader that turns params mappings into typed dataclasses, with ranges, naming dotted keys.

It sits low (it imports only `uniexo.errors`), so a library module can declare its config as a
plain dataclass, mark value ranges on its fields and have checkpoints or params built through the
same code as `params.yaml` (`uniexo.config` composes the sections; nothing here knows them).

- Types come from the annotations: bool, int, float (finite), str, Literal, Optional / unions,
  tuple (fixed or `...`), list, dict, nested dataclasses, Any.
- Ranges: ``x: float = field(default=1.0, metadata=bounds(gt=0))``; a bound applies to a number,
  or to every number inside a tuple / list / dict value.
- Cross-field rules: a dataclass may define ``validate(self)`` (or check in ``__post_init__``)
  raising `InputError` with `field` relative to that dataclass; the loader reports it under the
  dotted key and the file it read.
- ``{smoke: A, paper: B}`` values resolve to the active profile when a profile is given.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Literal, TypeVar, get_args, get_origin

from uniexo.errors import InputError

PROFILES = ("smoke", "fast", "paper")
FALLBACK = {"fast": "paper"}  # a profile value without a `fast` entry takes the paper's: it does not change speed
RANGE_KEY = "range"
T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Bounds:
    """Closed (ge/le) or open (gt/lt) limits on a numeric field."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    def problem(self, value: float) -> str | None:
        """Why `value` is out of range, or None. Written so NaN fails every bound."""
        checks = [
            (self.ge, ">=", lambda v, b: v >= b),
            (self.gt, ">", lambda v, b: v > b),
            (self.le, "<=", lambda v, b: v <= b),
            (self.lt, "<", lambda v, b: v < b),
        ]
        if all(ok(value, b) for b, _, ok in checks if b is not None):
            return None
        return f"must be {' and '.join(f'{op} {b:g}' for b, op, _ in checks if b is not None)}, got {value!r}"


def bounds(
    *, ge: float | None = None, gt: float | None = None, le: float | None = None, lt: float | None = None
) -> dict[str, Bounds]:
    """Field metadata declaring a numeric range: ``field(default=3, metadata=bounds(ge=1))``."""
    return {RANGE_KEY: Bounds(ge=ge, gt=gt, le=le, lt=lt)}


def build(cls: type[T], data: Any, *, where: str, prefix: str = "", profile: str | None = None) -> T:
    """Build dataclass `cls` from a mapping: known keys only, types and ranges checked, then validate().

    `where` is the file (or source) reported, `prefix` the dotted key of `data` in it.
    """
    if not isinstance(data, dict):
        raise InputError(where, f"expected a mapping, got {type(data).__name__}", field=prefix or "<root>")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    odd = [k for k in data if not isinstance(k, str)]
    if odd:
        raise InputError(
            where, f"key {odd[0]!r} is not a name (known keys here: {sorted(fields)})", field=prefix or "<root>"
        )
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise InputError(where, f"unknown key (known keys here: {sorted(fields)})", field=_join(prefix, unknown[0]))
    kwargs = {}
    for name in [n for n in fields if n in data]:
        key = _join(prefix, name)
        value = resolve_profile(data[name], profile) if profile else data[name]
        value = _coerce(hints[name], value, where=where, key=key, profile=profile)
        rng = fields[name].metadata.get(RANGE_KEY)
        if rng is not None:
            _check_range(rng, value, where=where, key=key)
        kwargs[name] = value
    try:
        obj = cls(**kwargs)
        validate = getattr(obj, "validate", None)
        if callable(validate):
            validate()
    except InputError as exc:
        raise InputError(where, exc.problem, field=_relative_key(prefix, exc.field)) from exc
    return obj


def check_ranges(obj: Any, where: str, prefix: str = "") -> None:
    """Check `obj`'s field values against their declared bounds, for configs built in code (a CLI's flags);
    `prefix` is `obj`'s dotted key (errors name `prefix.field`)."""
    for f in dataclasses.fields(obj):
        rng = f.metadata.get(RANGE_KEY)
        if rng is not None:
            _check_range(rng, getattr(obj, f.name), where=where, key=f"{prefix}.{f.name}" if prefix else f.name)


def resolve_profile(value: Any, profile: str) -> Any:
    """``{smoke: a, fast: f, paper: b}`` -> the active profile's value (``fast`` may be left out: it falls back to
    ``paper``); recurse into other mappings/lists."""
    if isinstance(value, dict) and value and {"smoke", "paper"} <= set(value) <= set(PROFILES):
        return resolve_profile(value[profile] if profile in value else value[FALLBACK[profile]], profile)
    if isinstance(value, dict):
        return {k: resolve_profile(v, profile) for k, v in value.items()}
    if isinstance(value, list):
        return [resolve_profile(v, profile) for v in value]
    return value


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


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _relative_key(prefix: str, field: str | None) -> str:
    """A validate() error's field under `prefix`, unless it already carries the full dotted key."""
    if not field:
        return prefix or "<root>"
    if prefix and (field == prefix or field.startswith(prefix + ".")):
        return field
    return _join(prefix, field)


def _check_range(rng: Bounds, value: Any, *, where: str, key: str) -> None:
    if isinstance(value, bool) or value is None:
        return
    if isinstance(value, (int, float)):
        problem = rng.problem(value)
        if problem:
            raise InputError(where, problem, field=key)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_range(rng, v, where=where, key=f"{key}[{i}]")
    elif isinstance(value, dict):
        for k, v in value.items():
            _check_range(rng, v, where=where, key=f"{key}.{k}")


def _coerce(tp: Any, value: Any, *, where: str, key: str, profile: str | None) -> Any:
    origin = get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return build(tp, value, where=where, prefix=key, profile=profile)
    if tp is Any:
        return value
    if origin is Literal:
        if value not in get_args(tp):
            raise InputError(where, f"must be one of {get_args(tp)}, got {value!r}", field=key)
        return value
    if origin in (typing.Union, types.UnionType):
        return _coerce_union(get_args(tp), value, where=where, key=key, profile=profile)
    if origin in (list, tuple):
        return _coerce_sequence(tp, value, where=where, key=key, profile=profile)
    if origin is dict:
        if not isinstance(value, dict):
            raise InputError(where, f"expected a mapping, got {type(value).__name__} {value!r}", field=key)
        kt, vt = get_args(tp) or (Any, Any)
        return {
            _coerce(kt, k, where=where, key=key, profile=profile): _coerce(
                vt, v, where=where, key=f"{key}.{k}", profile=profile
            )
            for k, v in value.items()
        }
    return _coerce_scalar(tp, value, where=where, key=key)


def _coerce_union(args: tuple, value: Any, *, where: str, key: str, profile: str | None) -> Any:
    if value is None and type(None) in args:
        return None
    errors = []
    for arg in args:
        if arg is type(None):
            continue
        try:
            return _coerce(arg, value, where=where, key=key, profile=profile)
        except InputError as exc:
            errors.append(exc.problem)
    if type(None) in args:
        errors.append("or null")
    raise InputError(where, " / ".join(errors), field=key)


def _coerce_sequence(tp: Any, value: Any, *, where: str, key: str, profile: str | None) -> Any:
    origin, args = get_origin(tp), get_args(tp)
    if not isinstance(value, (list, tuple)):
        raise InputError(where, f"expected a list, got {type(value).__name__} {value!r}", field=key)
    if origin is tuple and args and args[-1] is not Ellipsis:
        if len(args) != len(value):
            raise InputError(where, f"expected {len(args)} items, got {len(value)}", field=key)
        types_ = list(args)
    else:
        types_ = [args[0] if args else Any] * len(value)
    items = [
        _coerce(a, v, where=where, key=f"{key}[{i}]", profile=profile) for i, (a, v) in enumerate(zip(types_, value))
    ]
    return tuple(items) if origin is tuple else items


def _coerce_scalar(tp: Any, value: Any, *, where: str, key: str) -> Any:
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(where, f"expected a number, got {value!r}", field=key)
        if not math.isfinite(value):
            raise InputError(where, f"expected a finite number, got {value!r}", field=key)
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
