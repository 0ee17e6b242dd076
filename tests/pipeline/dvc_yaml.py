"""dvc.yaml (as uniexo.pipeline.dvcfile reads it) and the static import closure of a stage entry point."""

from __future__ import annotations

import ast
from pathlib import Path

from uniexo.pipeline import dvcfile
from uniexo.pipeline.dvcfile import paths  # noqa: F401 - re-exported for the tests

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


def _imports(path: Path) -> set[str]:
    """Every `uniexo` module `path` imports, at top level or inside functions."""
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
