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


def test_no_file_points_to_a_guide_outside_the_repository():
    """Sources, configs and docs say what they mean in place: a style guide beside the checkout is not part of it."""
    import subprocess

    guide = "GUIDE" + ".md"  # spelled in two parts so that this file does not name it
    tracked = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    naming = []
    for rel in tracked:
        path = REPO / rel
        if path.suffix in {".py", ".md", ".yaml", ".yml", ".toml", ".sh", ".txt", ".mk", ""} and path.is_file():
            if guide in path.read_text(errors="ignore"):
                naming.append(rel)
    assert not naming, f"files that point to {guide}, which the repository does not hold: {naming}"
