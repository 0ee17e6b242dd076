"""A checkout is dirty when its sources differ from the commit, not when the pipeline rewrote its own outputs."""

import subprocess

from uniexo.provenance import describe, git_state


def test_pipeline_outputs_do_not_make_a_checkout_dirty(tmp_path, monkeypatch):
    monkeypatch.delenv("UNIEXO_COMMIT", raising=False)
    env = ["-c", "user.name=t", "-c", "user.email=t@t"]
    (tmp_path / "reports").mkdir()
    for name in ("dvc.lock", "reports/index.html", "code.py"):
        (tmp_path / name).write_text("a\n")
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    subprocess.run(["git", *env, "add", "-A"], cwd=tmp_path, check=True)
    subprocess.run(["git", *env, "commit", "-qm", "x"], cwd=tmp_path, check=True)
    head = git_state(tmp_path)["git_commit"]
    assert len(head) == 40 and git_state(tmp_path)["git_dirty"] is False
    (tmp_path / "dvc.lock").write_text("b\n")
    (tmp_path / "reports/index.html").write_text("b\n")
    assert git_state(tmp_path) == {"git_commit": head, "git_dirty": False} and describe(tmp_path) == head
    (tmp_path / "code.py").write_text("b\n")
    assert git_state(tmp_path)["git_dirty"] is True and describe(tmp_path) == f"{head}-dirty"
    assert git_state(tmp_path / "nowhere") == {"git_commit": "unknown", "git_dirty": None}


def test_a_copied_checkout_names_its_commit_in_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv("UNIEXO_COMMIT", "9ddf126")
    assert git_state(tmp_path / "nowhere") == {"git_commit": "9ddf126", "git_dirty": None}
    assert describe(tmp_path) == "9ddf126"
