"""docs/architecture.md stays true: every file it names exists."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_every_path_the_architecture_page_names_exists():
    text = (REPO / "docs" / "architecture.md").read_text()
    named = set(re.findall(r"`((?:src|tests|benchmarks|stages|deploy)/[\w/.<>-]+)`", text))
    concrete = {p for p in named if "<" not in p}
    assert len(concrete) >= 15  # the page names its modules
    missing = sorted(p for p in concrete if not (REPO / p).exists())
    assert not missing, f"docs/architecture.md names files that do not exist: {missing}"
    for module in re.findall(r"`([a-z_]+\.py)`", text):  # bare names: a module somewhere in the package
        assert list((REPO / "src" / "uniexo").rglob(module)), f"docs/architecture.md names {module}, not in src/uniexo"
