"""dvc.yaml read as DVC shows it: `foreach` stages expanded to `name@item`, `${item}` substituted."""

from __future__ import annotations

import copy
import functools
from pathlib import Path

import yaml

from uniexo.sections import SECTIONS


def stages(root: str | Path = ".") -> dict[str, dict]:
    """Every stage of `root`'s dvc.yaml by the name dvc shows (a copy: callers may change it)."""
    path = Path(root, "dvc.yaml").resolve()
    stat = path.stat()
    return copy.deepcopy(_parse(path, stat.st_mtime_ns, stat.st_size))


@functools.lru_cache(maxsize=4)
def _parse(path: Path, mtime_ns: int, size: int) -> dict[str, dict]:
    """dvc.yaml expanded, read once per version of the file (a stage run asks for its outputs, params and inputs)."""
    raw = yaml.safe_load(path.read_text())["stages"]
    out: dict[str, dict] = {}
    for name, stage in raw.items():
        if "foreach" not in stage:
            out[name] = stage
            continue
        items = stage["foreach"]
        for index, item in enumerate(items if isinstance(items, list) else list(items)):
            text = yaml.safe_dump(stage["do"])
            if isinstance(item, dict):  # a list of mappings: DVC names the stages by index, `${item.<key>}`
                for key, value in item.items():
                    text = text.replace("${item.%s}" % key, str(value))
                out[f"{name}@{index}"] = yaml.safe_load(text)
            else:
                out[f"{name}@{item}"] = yaml.safe_load(text.replace("${item}", str(item)))
    return out


def declared(stage: str, root: str | Path = ".") -> dict | None:
    """`stage` as dvc.yaml declares it, None if there is no dvc.yaml or it lacks the stage."""
    try:
        return stages(root).get(stage)
    except OSError:
        return None


def paths(stage: dict, key: str) -> list[str]:
    """Paths of one section (`deps`, `outs`, `metrics`, `plots`), with or without per-path options."""
    return [p if isinstance(p, str) else next(iter(p)) for p in stage.get(key, [])]


def artifact_deps(stage: str, root: str | Path = ".") -> list[str]:
    """The deps of `stage` that are pipeline artifacts (not source code), [] if dvc.yaml lacks it."""
    return [p for p in paths(declared(stage, root) or {}, "deps") if p.startswith("artifacts/")]


def stage_outputs(stage: str, root: str | Path = ".") -> list[str]:
    """Every path `stage` writes (outs, metrics, plots), [] if dvc.yaml lacks it."""
    found = declared(stage, root) or {}
    return [p for key in ("outs", "metrics", "plots") for p in paths(found, key)]


def params_sections(stage: str, root: str | Path = ".") -> tuple[str, ...] | None:
    """The params.yaml sections `stage` reads: the first part of each of its dvc.yaml params keys, plus the
    stage's own section (it may read output-neutral keys of it that dvc.yaml leaves out, e.g. worker counts).
    None (every section) where no dvc.yaml declares the stage, e.g. a stage run by hand in a scratch folder."""
    found = declared(stage, root)
    if found is None:
        return None
    wanted = {p.split(".")[0] for p in paths(found, "params")} | {stage.split("@")[0]}
    return tuple(n for n in SECTIONS if n in wanted)


def code_fingerprint(stage: str, root: str | Path = ".") -> str:
    """sha256 over exactly the code `stage` runs: the source deps dvc.yaml lists for it (each file, and the .py
    files of each listed folder), by path and content. Without a dvc.yaml that declares the stage (a scratch
    folder), all of the imported uniexo package: more than the stage runs, never less."""
    import hashlib  # lazy: only the training stages fingerprint their code

    found = declared(stage, root)
    if found is None:
        package = Path(__file__).resolve().parents[1]
        files = [(f.relative_to(package.parent).as_posix(), f) for f in sorted(package.rglob("*.py"))]
    else:
        files = []
        for dep in sorted(p for p in paths(found, "deps") if not p.startswith("artifacts/")):
            path = Path(root, dep)
            found_files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
            files += [(f.relative_to(root).as_posix(), f) for f in found_files]
    h = hashlib.sha256()
    for name, f in files:
        h.update(f"{name}\0".encode() + (f.read_bytes() if f.is_file() else b"<missing>") + b"\0")
    return h.hexdigest()[:16]
