"""dvc.yaml's code deps against the code each stage runs, statically (`uniexo dev deps`).

A stage's source deps are the import closure of its entry point (ast over every import, at top level or inside
functions), of the config modules of the params sections it loads (`stage_main` imports those by name, so ast
cannot see them) and of the model classes its input checkpoints name. `dep_problems` lists what dvc.yaml misses
and what it lists for nothing; `fix_deps` rewrites dvc.yaml's text with both fixed (after a module moves or is
added). Every function takes the checkout's root: dvc.yaml there, the package under `<root>/src`.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from uniexo.pipeline import dvcfile
from uniexo.pipeline.dvcfile import params_sections, paths
from uniexo.sections import section_module

CLASS_PATH = re.compile(r"(uniexo(?:\.\w+)+):\w+")  # rsl_rl's `class_name` form: "uniexo.policies.expert:ExpertModel"
LOADED_PER_STAGE = "src/uniexo/sections/__init__.py"  # its class paths: only the stage's own sections are loaded
# Modules that cannot change what a stage writes, left out of its deps so that editing them does not re-run hours of
# training: the MLflow logging (it only reports what the stage computed). What only they import (provenance, for
# the run's commit tag) is left out with them.
OUTPUT_NEUTRAL = ("src/uniexo/tracking", "src/uniexo/execution.py", "src/uniexo/dataset_inputs.py")
OUTPUT_NEUTRAL += ("src/uniexo/pipeline/dvcfile.py",)
SOURCE_PREFIXES = ("stages/", "src/", "deploy/")  # deploy/: the Pi runtime the export and deploy stages use
# Model classes a checkpoint names (rsl_rl's `class_name`, stored in the artifact) and the loading stage builds.
CHECKPOINT_CODE = {
    "artifacts/dagger": "src/uniexo/policies/unified.py",
    "artifacts/finetune": "src/uniexo/policies/unified.py",
}


def stages(root: Path) -> dict[str, dict]:
    """`dvc.yaml` stages by the name dvc shows (`train_expert@walk`)."""
    return dvcfile.stages(root)


def _module_file(src: Path, module: str) -> Path | None:
    base = src.joinpath(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _package_inits(src: Path, module: str) -> list[Path]:
    """Importing a.b.c runs a/__init__.py and a/b/__init__.py first."""
    parts = module.split(".")
    return [f for i in range(1, len(parts)) if (f := src.joinpath(*parts[:i], "__init__.py")).is_file()]


def _imports(path: Path, src: Path) -> set[str]:
    """Every `uniexo` module `path` imports, at top level or inside functions, or names as a class path string
    (rsl_rl builds its models from those)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    rel = path.relative_to(src).with_suffix("").parts if path.is_relative_to(src) else ()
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
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and path != src.parent / LOADED_PER_STAGE:
            if m := CLASS_PATH.fullmatch(node.value):
                found.add(m.group(1))
    return {m for m in found if m == "uniexo" or m.startswith("uniexo.")}


def import_closure(entry: Path, src: Path, not_followed: set[Path] = frozenset()) -> set[Path]:
    """The files under `src`/uniexo that running `entry` may execute (static: ast over all imports); the imports
    of `not_followed` modules are not walked (they are in the closure themselves)."""
    seen: set[Path] = set()
    todo = [entry]
    while todo:
        path = todo.pop()
        if path in not_followed:
            continue
        for module in _imports(path, src):
            for f in [_module_file(src, module), *_package_inits(src, module)]:
                if f is not None and f not in seen:
                    seen.add(f)
                    todo.append(f)
    return seen


def covered(path: Path, deps: list[str], root: Path) -> bool:
    """Whether a dependency (a file, or a folder above it) covers `path`."""
    return any(path == root / d or (root / d) in path.parents for d in deps)


def output_neutral(root: Path) -> set[Path]:
    return {f for d in OUTPUT_NEUTRAL for f in ([root / d] if d.endswith(".py") else (root / d).glob("*.py"))}


def entry_point(stage: dict, root: Path) -> Path:
    script = re.search(r"(stages/\S+\.py)", stage["cmd"])
    if not script:
        raise ValueError(f"cmd {stage['cmd']!r} runs no stages/*.py entry point")
    return root / script.group(1)


def stage_code(name: str, root: Path, all_stages: dict[str, dict] | None = None) -> set[Path]:
    """The source files stage `name` may execute (see the module's docstring)."""
    all_stages = all_stages or stages(root)
    src, neutral = root / "src", output_neutral(root)
    entry = entry_point(all_stages[name], root)
    code = {entry} | import_closure(entry, src, neutral)
    for dep in paths(all_stages[name], "deps"):
        for artifact, module in CHECKPOINT_CODE.items():
            if dep.startswith(artifact):
                code |= {root / module} | import_closure(root / module, src, neutral)
    for section in params_sections(name, root):
        module = src.joinpath(*section_module(section).split(".")).with_suffix(".py")
        code |= {module} | import_closure(module, src, neutral)
    return code - neutral


def dep_problems(name: str, root: Path, all_stages: dict[str, dict] | None = None) -> tuple[list[str], list[str]]:
    """Stage `name`'s source files dvc.yaml misses, and its `src/` deps that cover no code the stage runs."""
    all_stages = all_stages or stages(root)
    deps = paths(all_stages[name], "deps")
    code = stage_code(name, root, all_stages)
    missing = sorted(f.relative_to(root).as_posix() for f in code if not covered(f, deps, root))
    extra = [d for d in deps if d.startswith("src/") and not any(covered(f, [d], root) for f in code)]
    return missing, extra


def all_problems(root: Path) -> dict[str, tuple[list[str], list[str]]]:
    """(missing, needless) per stage that has either."""
    all_stages = stages(root)
    found = {name: dep_problems(name, root, all_stages) for name in all_stages}
    return {name: p for name, p in found.items() if p[0] or p[1]}


def fix_deps(text: str, root: Path, all_stages: dict[str, dict] | None = None) -> str:
    """dvc.yaml's text with each stage's missing source deps added after `src/uniexo/config.py` and its needless
    `src/` deps removed (a foreach stage: from its first item; the items share their code)."""
    all_stages = all_stages or stages(root)
    lines = text.split("\n")
    starts = [(i, m.group(1)) for i, line in enumerate(lines) if (m := re.match(r"^  (\w+):\s*(#.*)?$", line))]
    starts.append((len(lines), None))
    for (a, name), (b, _) in reversed(list(zip(starts, starts[1:]))):
        expanded = next(n for n in all_stages if n == name or n.startswith(name + "@"))
        missing, extra = dep_problems(expanded, root, all_stages)
        block = [ln for ln in lines[a:b] if not any(re.fullmatch(rf"\s*- {re.escape(e)}(\s*#.*)?", ln) for e in extra)]
        if missing:
            at = next(i for i, ln in enumerate(block) if ln.strip() == "- src/uniexo/config.py")
            indent = block[at][: len(block[at]) - len(block[at].lstrip())]
            block[at + 1 : at + 1] = [f"{indent}- {m}" for m in missing]
        lines[a:b] = block
    return "\n".join(lines)
