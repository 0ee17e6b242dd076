"""DVC itself, on a scratch checkout: editing one section's config module marks only the stages that load it."""

from __future__ import annotations

import json
import subprocess

import pytest

from tests.conftest import pipeline_env, scratch_checkout


def _stages_changed_by(checkout, path: str) -> set[str]:
    """Stages whose `dvc status` lists `path` among their changed deps."""
    out = subprocess.run(
        ["dvc", "status", "--json"], cwd=checkout, env=pipeline_env(checkout), capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    changed = set()
    for stage, problems in json.loads(out.stdout or "{}").items():
        for problem in problems:
            if isinstance(problem, dict) and path in problem.get("changed deps", {}):
                changed.add(stage.split(":")[-1])  # `dvc.yaml:evaluate` in some versions
    return changed


@pytest.mark.parametrize(
    "module, readers",
    [
        ("src/uniexo/sections/evaluate.py", {"evaluate"}),
        ("src/uniexo/sections/deploy.py", {"deploy"}),
        ("src/uniexo/sections/record_rollouts.py", {"record_rollouts"}),
    ],
)
def test_editing_one_section_module_marks_only_its_readers(tmp_path, module, readers):
    checkout = scratch_checkout(tmp_path / "checkout")
    before = _stages_changed_by(checkout, module)  # a lock older than the code may already list it
    with (checkout / module).open("a") as f:
        f.write("\n# an edit\n")
    assert before <= readers
    assert _stages_changed_by(checkout, module) == readers
