from pathlib import Path

import pytest

from uniexo.errors import InputError
from uniexo.motion.sources import collect_real_clips


def test_real_folder_uses_nested_manifests(shared_mocap):
    clips, skipped = collect_real_clips(shared_mocap, "MANIFEST.tsv", "skip")
    got = {c.clip_id: c.skill for c in clips}
    assert got["cmu__02_01"] == "walk"
    assert got["cmu30__16_27"] == "turn"  # labelled by cmu30/MANIFEST.tsv
    assert got["cmu30__16_35"] == "run"
    # "stand->walk->stop" names no single skill: skipped with the reason
    assert any("131_01.bvh" in s["path"] and "no skill label" in s["reason"] for s in skipped)


def test_unlabelled_clip_stops_the_stage_by_default(tmp_path):
    (tmp_path / "MANIFEST.tsv").write_text("file\tskill\nother.bvh\twalk\n")
    (tmp_path / "a.bvh").write_text("HIERARCHY\n")
    with pytest.raises(InputError, match="a.bvh.*no skill label"):
        collect_real_clips(tmp_path, "MANIFEST.tsv", "error")


def test_missing_manifest_and_folder(tmp_path):
    with pytest.raises(InputError, match="manifest"):
        collect_real_clips(tmp_path, "MANIFEST.tsv", "error")
    with pytest.raises(InputError, match="data.source"):
        collect_real_clips(tmp_path / "nope", "MANIFEST.tsv", "error")
