"""The shape of the code, kept by tests: modules stay short, and a function-local import says why it is local
(and does not repeat an import of the file's top)."""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

from tests.conftest import REPO

ROOTS = (REPO / "src" / "uniexo", REPO / "deploy" / "src" / "uniexo_pi")
MAX_LINES = 450
# Modules over the limit today, each with why it stays for now; an entry must go once its module is split.
LONG_MODULES = {
    "src/uniexo/rl/trainer.py": "the PPO runner, being reworked by the lead; split it (e.g. the stats and the loop)",
}


def _modules() -> list[Path]:
    return sorted(p for root in ROOTS for p in root.rglob("*.py"))


def _rel(path: Path) -> str:
    return path.relative_to(REPO).as_posix()


def test_no_module_passes_450_lines():
    lengths = {_rel(p): len(p.read_text().splitlines()) for p in _modules()}
    long = {p: n for p, n in lengths.items() if n > MAX_LINES and p not in LONG_MODULES}
    assert not long, f"modules over {MAX_LINES} lines (split them by job): {long}"
    short_again = sorted(p for p in LONG_MODULES if lengths.get(p, 0) <= MAX_LINES)
    assert not short_again, f"no longer over {MAX_LINES} lines (or gone): drop from LONG_MODULES: {short_again}"


def _local_imports(tree: ast.Module):
    for func in ast.walk(tree):
        if isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(func):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    yield node


def _imported(node: ast.Import | ast.ImportFrom) -> set[tuple[str, str]]:
    module = node.module if isinstance(node, ast.ImportFrom) else None
    return {(f"{'.' * getattr(node, 'level', 0)}{module or ''}", a.name) for a in node.names}


def _comment_lines(text: str) -> set[int]:
    return {t.start[0] for t in tokenize.generate_tokens(io.StringIO(text).readline) if t.type == tokenize.COMMENT}


def local_import_problems(text: str, where: str = "<text>") -> list[str]:
    """A function-local import without a comment on its lines, or one the module's top already imports."""
    tree = ast.parse(text)
    comments = _comment_lines(text)
    top = set().union(*(_imported(n) for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))))
    problems = []
    for node in _local_imports(tree):
        if not comments & set(range(node.lineno, node.end_lineno + 1)):
            problems.append(f"{where}:{node.lineno}: a local import without its reason (# lazy: ...)")
        if _imported(node) & top:
            problems.append(f"{where}:{node.lineno}: imported at the top of the file too")
    return problems


def test_a_function_local_import_says_why_and_is_not_at_the_top_too():
    problems = [p for path in _modules() for p in local_import_problems(path.read_text(), _rel(path))]
    assert not problems, "\n".join(problems)


def test_the_lint_sees_a_bare_local_import_and_a_repeated_one():
    text = (
        "import json\n"
        "from a import b\n\n"
        "def f():\n"
        "    import torch  # lazy: slow\n"
        "    from x import (  # lazy: as torch\n        y,\n    )\n"
        "    import yaml\n"
        "    from a import b  # lazy: no\n"
    )
    assert local_import_problems(text) == [
        "<text>:9: a local import without its reason (# lazy: ...)",
        "<text>:10: imported at the top of the file too",
    ]
