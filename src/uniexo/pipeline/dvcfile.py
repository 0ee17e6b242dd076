"""dvc.yaml read as DVC shows it: `foreach` stages expanded to `name@item`, `${item}` substituted."""

from __future__ import annotations

from pathlib import Path

import yaml

from uniexo.sections import SECTIONS


def stages(root: str | Path = ".") -> dict[str, dict]:

    raw = yaml.safe_load((Path(root) / "dvc.yaml").read_text())["stages"]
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


def paths(stage: dict, key: str) -> list[str]:
    """Paths of one section (`deps`, `outs`, `metrics`, `plots`), with or without per-path options."""
    return [p if isinstance(p, str) else next(iter(p)) for p in stage.get(key, [])]


def artifact_deps(stage: str, root: str | Path = ".") -> list[str]:
    """The deps of `stage` that are pipeline artifacts (not source code), [] if dvc.yaml lacks it."""
    try:
        declared = stages(root).get(stage)
    except OSError:
        return []
    return [p for p in paths(declared or {}, "deps") if p.startswith("artifacts/")]


def stage_outputs(stage: str, root: str | Path = ".") -> list[str]:
    """Every path `stage` writes (outs, metrics, plots), [] if dvc.yaml lacks it."""
    try:
        declared = stages(root).get(stage) or {}
    except OSError:
        return []
    return [p for key in ("outs", "metrics", "plots") for p in paths(declared, key)]


def params_sections(stage: str, root: str | Path = ".") -> tuple[str, ...] | None:
    """The params.yaml sections `stage` reads: the first part of each of its dvc.yaml params keys, plus the
    stage's own section (it may read output-neutral keys of it that dvc.yaml leaves out, e.g. worker counts).
    None (every section) where no dvc.yaml declares the stage, e.g. a stage run by hand in a scratch folder."""
    try:
        declared = stages(root).get(stage)
    except OSError:
        declared = None
    if declared is None:
        return None
    wanted = {p.split(".")[0] for p in paths(declared, "params")} | {stage.split("@")[0]}
    return tuple(n for n in SECTIONS if n in wanted)
