"""dvc.yaml (as uniexo.pipeline.dvcfile reads it) and the code each stage runs, statically.

`python -m tests.pipeline.dvc_yaml` prints, per stage, the source deps dvc.yaml misses and those it lists for
nothing; `--write` fixes them in place (after moving or adding a module), which the tests then check."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from uniexo.pipeline import dvcfile
from uniexo.pipeline.dvcfile import params_sections, paths
from uniexo.sections import section_module

REPO = Path(__file__).resolve().parents[2]
SRC = REPO / "src"


def stages(root: Path = REPO) -> dict[str, dict]:
    """`dvc.yaml` stages by the name dvc shows (`train_expert@walk`)."""
    return dvcfile.stages(root)


def _module_file(module: str) -> Path | None:
    base = SRC.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _package_inits(module: str) -> list[Path]:
    """Importing a.b.c runs a/__init__.py and a/b/__init__.py first."""
    parts = module.split(".")
    return [f for i in range(1, len(parts)) if (f := SRC.joinpath(*parts[:i], "__init__.py")).is_file()]


CLASS_PATH = re.compile(r"(uniexo(?:\.\w+)+):\w+")  # rsl_rl's `class_name` form: "uniexo.policies.expert:ExpertModel"
LOADED_PER_STAGE = SRC / "uniexo" / "sections" / "__init__.py"  # its class paths: only the stage's own sections


def _imports(path: Path) -> set[str]:
    """Every `uniexo` module `path` imports, at top level or inside functions, or names as a class path string
    (rsl_rl builds its models from those)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(SRC).with_suffix("").parts if path.is_relative_to(SRC) else ()
    package = rel[:-1] if rel and rel[-1] != "__init__" else rel[:-1]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package[: len(package) - node.level + 1])
                mod = f"{base}.{node.module}" if node.module else base
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)  # `from pkg import submodule`
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and path != LOADED_PER_STAGE:
            if m := CLASS_PATH.fullmatch(node.value):
                found.add(m.group(1))
    return {m for m in found if m == "uniexo" or m.startswith("uniexo.")}


def import_closure(entry: Path, not_followed: set[Path] = frozenset()) -> set[Path]:
    """The files under src/uniexo that running `entry` may execute (static: ast over all imports); the imports of
    `not_followed` modules are not walked (they are in the closure themselves)."""
    seen: set[Path] = set()
    todo = [entry]
    while todo:
        path = todo.pop()
        if path in not_followed:
            continue
        for module in _imports(path):
            for f in [_module_file(module), *_package_inits(module)]:
                if f is not None and f not in seen:
                    seen.add(f)
                    todo.append(f)
    return seen


def covered(path: Path, deps: list[str], root: Path = REPO) -> bool:
    """Whether a dependency (a file, or a folder above it) covers `path`."""
    return any(path == root / d or (root / d) in path.parents for d in deps)


# Modules that cannot change what a stage writes, left out of its deps so that editing them does not
# re-run hours of training: the MLflow logging (it only reports what the stage computed). What only they
# import (provenance, for the run's commit tag) is left out with them.
OUTPUT_NEUTRAL = {
    *(SRC / "uniexo" / "tracking").glob("*.py"),
    *(SRC / "uniexo" / f for f in ("execution.py", "dataset_inputs.py", "pipeline/dvcfile.py")),
}
SOURCE_PREFIXES = ("stages/", "src/", "deploy/")  # deploy/: the Pi runtime the export and deploy stages use


def entry_point(stage: dict) -> Path:
    script = re.search(r"(stages/\S+\.py)", stage["cmd"])
    assert script, f"cmd {stage['cmd']!r} runs no stages/*.py entry point"
    return REPO / script.group(1)


# Model classes a checkpoint names (rsl_rl's `class_name`, stored in the artifact) and the loading stage builds.
CHECKPOINT_CODE = {"artifacts/dagger": SRC / "uniexo" / "policies" / "unified.py"}
CHECKPOINT_CODE["artifacts/finetune"] = CHECKPOINT_CODE["artifacts/dagger"]


def stage_code(name: str, all_stages: dict[str, dict] | None = None) -> set[Path]:
    """The source files stage `name` may execute: its entry point's import closure, that of the config modules
    of the params sections it loads (`stage_main` imports those by name, so ast cannot see them) and that of
    the model classes its input checkpoints name."""
    all_stages = all_stages or stages()
    entry = entry_point(all_stages[name])
    code = {entry} | import_closure(entry, OUTPUT_NEUTRAL)
    for dep in paths(all_stages[name], "deps"):
        for artifact, module in CHECKPOINT_CODE.items():
            if dep.startswith(artifact):
                code |= {module} | import_closure(module, OUTPUT_NEUTRAL)
    for section in params_sections(name, REPO):
        module = SRC.joinpath(*section_module(section).split(".")).with_suffix(".py")
        code |= {module} | import_closure(module, OUTPUT_NEUTRAL)
    return code - OUTPUT_NEUTRAL


def dep_problems(name: str, all_stages: dict[str, dict]) -> tuple[list[str], list[str]]:
    """Stage `name`'s source files dvc.yaml misses, and its `src/` deps that cover no code the stage runs."""
    deps = paths(all_stages[name], "deps")
    code = stage_code(name, all_stages)
    missing = sorted(str(f.relative_to(REPO)) for f in code if not covered(f, deps))
    extra = [d for d in deps if d.startswith("src/") and not any(covered(f, [d]) for f in code)]
    return missing, extra


def fix_deps(text: str, all_stages: dict[str, dict]) -> str:
    """dvc.yaml's text with each stage's missing source deps added after `src/uniexo/config.py` and its needless
    `src/` deps removed (a foreach stage: from its first item; the items share their code)."""
    lines = text.split("\n")
    starts = [(i, m.group(1)) for i, line in enumerate(lines) if (m := re.match(r"^  (\w+):\s*(#.*)?$", line))]
    starts.append((len(lines), None))
    for (a, name), (b, _) in reversed(list(zip(starts, starts[1:]))):
        expanded = next(n for n in all_stages if n == name or n.startswith(name + "@"))
        missing, extra = dep_problems(expanded, all_stages)
        block = [ln for ln in lines[a:b] if not any(re.fullmatch(rf"\s*- {re.escape(e)}(\s*#.*)?", ln) for e in extra)]
        if missing:
            at = next(i for i, ln in enumerate(block) if ln.strip() == "- src/uniexo/config.py")
            indent = block[at][: len(block[at]) - len(block[at].lstrip())]
            block[at + 1 : at + 1] = [f"{indent}- {m}" for m in missing]
        lines[a:b] = block
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    all_stages = stages()
    for stage in all_stages:
        missing, extra = dep_problems(stage, all_stages)
        if missing or extra:
            print(f"{stage}: missing {missing}, needless {extra}")
    if "--write" in sys.argv:
        (REPO / "dvc.yaml").write_text(fix_deps((REPO / "dvc.yaml").read_text(), all_stages))
