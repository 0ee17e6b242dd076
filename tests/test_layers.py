"""The dependency direction (docs/architecture.md's layers): thin stage entry points -> stage bodies ->
evaluation, training and environments -> model/motion primitives. Nothing imports a module of a higher layer, and no
modules import each other in a cycle (imports inside functions count: they are imports too)."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "uniexo"
PI = Path(__file__).resolve().parents[1] / "deploy" / "src" / "uniexo_pi"  # the Pi runtime, its own package

# Lower numbers are lower layers; a module may import its own layer or below.
LAYERS = {
    "errors": 0,
    "typed_config": 0,
    "io": 0,
    "artifacts": 0,
    "provenance": 0,
    "console": 0,
    "model": 1,
    "motion": 1,
    "envs": 2,
    "policies": 2,
    "rl": 3,
    "learning": 3,
    "predictor": 3,
    "coadapt": 3,
    "tracking": 3,  # MLflow knows no params schema: it sits below config
    "execution": 3,
    "dataset_inputs": 3,
    "config": 4,
    "sections": 4,
    "eval": 5,
    "export": 5,
    "training": 5,
    "pipeline": 6,
    "summary": 6,
    "dev": 7,
    "cli": 7,
}


def import_graph(root: Path = SRC, package: str = "uniexo") -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    prefix = package + "."
    for path in root.rglob("*.py"):
        parts = (package,) + path.relative_to(root).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith(prefix):
                deps.add(node.module)
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith(prefix)}
        graph[name] = deps
    return graph


def _package(module: str) -> str:
    return module.split(".")[1]


def test_every_package_has_a_layer():
    assert {_package(m) for m in import_graph() if m != "uniexo"} <= set(LAYERS)


def test_no_module_imports_a_higher_layer():
    upward = sorted(
        (m, d)
        for m, deps in import_graph().items()
        if m != "uniexo"
        for d in deps
        if LAYERS[_package(d)] > LAYERS[_package(m)]
    )
    assert not upward, f"imports against the layer order: {upward}"


import pytest  # noqa: E402


@pytest.mark.parametrize("root, package", [(SRC, "uniexo"), (PI, "uniexo_pi")], ids=["uniexo", "uniexo_pi"])
def test_no_import_cycles_between_modules(root, package):
    graph = import_graph(root, package)
    resolved = {m: {d if d in graph else d.rsplit(".", 1)[0] for d in deps} & set(graph) for m, deps in graph.items()}
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(m: str, stack: list[str]) -> bool:
        state[m] = 1
        for d in sorted(resolved[m]):
            if d.startswith(m + ".") or m.startswith(d + "."):
                continue  # a package and its own submodules
            if state.get(d) == 1:
                cycle.extend(stack[stack.index(d) :] + [d] if d in stack else [m, d])
                return True
            if state.get(d) is None and visit(d, stack + [d]):
                return True
        state[m] = 2
        return False

    for m in sorted(resolved):
        if state.get(m) is None and visit(m, [m]):
            break
    assert not cycle, f"import cycle: {' -> '.join(cycle)}"
