"""Typed configuration: `params.yaml` loaded into dataclasses, one section per stage.

A value written as ``{smoke: A, paper: B}`` is resolved to the active profile's value (the
top-level ``profile`` key), so both scales live side by side in one file and
``dvc exp run -S profile=paper`` switches every stage at once. Every section, library configs
included, is built by the one loader `uniexo.typed_config.build`: unknown keys, wrong types and
out-of-range values are rejected at load with a message naming the dotted key. A new stage's
section is one line of `uniexo.sections.SECTIONS`, its module, and its block in params.yaml; a stage
loads only the sections its dvc.yaml params list (`load_config(sections=)`).
"""

from __future__ import annotations

from dataclasses import field, make_dataclass
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any, Literal

from uniexo.errors import InputError
from uniexo.sections import SECTIONS, section_class
from uniexo.typed_config import PROFILES, bounds, build, resolve_profile, to_flat_dict

__all__ = ["PROFILES", "SECTIONS", "config_class", "load_config", "resolve_profile", "set_dotted", "to_flat_dict"]

Profile = Literal["smoke", "fast", "paper"]
DEFAULT_PARAMS = Path("params.yaml")
TOP_LEVEL = ("profile", "seed")  # the keys above the sections


def config_class(sections: tuple[str, ...] | None = None) -> type:
    """The dataclass of params.yaml with `sections` (None: all of them), one field per section, its section
    modules imported now. A section not loaded is an AttributeError naming what to fix, so a stage that
    reads a section its dvc.yaml params do not list fails at once instead of reading a stale default."""
    names = tuple(SECTIONS) if sections is None else tuple(n for n in SECTIONS if n in sections)
    unknown = sorted(set(sections or ()) - set(SECTIONS))
    if unknown:
        raise ValueError(f"unknown params sections {unknown}; known: {sorted(SECTIONS)}")
    if names not in _CLASSES:
        fields = [
            ("profile", Profile, field(default="smoke")),
            ("seed", int, field(default=0, metadata=bounds(ge=0))),  # numpy's seeds are non-negative
        ]
        classes = {n: section_class(n) for n in names}
        fields += [(n, cls, field(default_factory=cls)) for n, cls in classes.items()]

        def __getattr__(self, name: str):  # only called for attributes that do not exist
            if name in SECTIONS:
                raise AttributeError(
                    f"params section {name!r} was not loaded (loaded: {list(names)}): a stage reads the sections "
                    f"its dvc.yaml params list; add `{name}` (or the keys it reads) there"
                )
            raise AttributeError(name)

        doc = "params.yaml, one field per section" + ("" if sections is None else f" (loaded: {', '.join(names)})")
        _CLASSES[names] = make_dataclass(
            "Config", fields, namespace={"__getattr__": __getattr__, "__doc__": doc, "__module__": __name__}
        )
    return _CLASSES[names]


_CLASSES: dict[tuple[str, ...], type] = {}


def __getattr__(name: str):
    """`uniexo.config.Config`: the class of the whole of params.yaml (every section module imported on use)."""
    if name == "Config":
        return config_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------


def load_config(
    path: str | Path = DEFAULT_PARAMS, overrides: dict[str, Any] | None = None, sections: tuple[str, ...] | None = None
):
    """Read params.yaml (plus dotted-key overrides) into a Config, resolving profile values.

    `sections` (None: all) are built and checked; the others are only checked to be known section names, so a
    stage neither imports nor validates the configs of sections it does not read."""
    path = Path(path)
    raw = _read(path)
    for key, value in (overrides or {}).items():
        set_dotted(raw, key, value)
    profile = raw.get("profile", "smoke")
    if profile not in PROFILES:
        raise InputError(path, f"must be one of {PROFILES}, got {profile!r}", field="profile")
    known = set(TOP_LEVEL) | set(SECTIONS)
    unknown = sorted(str(k) for k in raw if k not in known)
    if unknown:
        raise InputError(path, f"unknown key (known keys here: {sorted(known)})", field=unknown[0])
    cls = config_class(sections)
    names = {f.name for f in dataclass_fields(cls)}  # the top-level keys and the sections asked for
    wanted = {k: v for k, v in raw.items() if k in names}
    return build(cls, wanted, profile=profile, where=str(path))


def resolved_params(path: str | Path = DEFAULT_PARAMS) -> dict[str, Any]:
    """The whole params file as written, each `{smoke: A, paper: B}` resolved to its profile: what a report shows
    without importing every section's config module (every field is written there: tests/test_defaults.py)."""
    raw = _read(Path(path))
    return resolve_profile(raw, raw.get("profile", "smoke"))


def _read(path: Path) -> dict[str, Any]:
    """params.yaml as a mapping, or an InputError naming the file."""
    import yaml  # lazy: yaml (~20 ms) would near double `import uniexo.config`, which cli --help also loads

    if not path.exists():
        raise InputError(path, "params file not found (run from the repository root)")
    try:
        raw = yaml.load(path.read_text(), Loader=_unique_key_loader()) or {}
    except yaml.YAMLError as exc:
        raise InputError(path, f"not valid YAML: {_one_line(exc)}") from None
    if not isinstance(raw, dict):
        raise InputError(path, "top level must be a mapping of sections")
    return raw


def _one_line(exc) -> str:
    """A YAML error as one line: what is wrong and where (PyYAML's own text spans several, with a caret)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or str(exc)
    return " ".join((problem + (f" (line {mark.line + 1})" if mark else "")).split())


def _unique_key_loader():
    """PyYAML's safe loader refusing a key written twice in one mapping (YAML forbids it, DVC refuses it; PyYAML
    would keep the last silently)."""
    import yaml  # lazy: as in _read

    class Loader(yaml.SafeLoader):
        pass

    def mapping(loader, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = loader.construct_object(key_node, deep=deep)
            if not isinstance(key, str):  # a list as a key is unhashable; a number never names a params key
                what = repr(key) if isinstance(key_node, yaml.ScalarNode) else f"a {key_node.id}"
                raise yaml.constructor.ConstructorError(None, None, f"key {what} is not a name", key_node.start_mark)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return loader.construct_mapping(node, deep=deep)

    Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
    return Loader


def set_dotted(raw: dict, dotted: str, value: Any) -> None:
    """Set `a.b.c` in a nested params mapping (the `dvc exp run -S` key form), making sections as needed."""
    node = raw
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
