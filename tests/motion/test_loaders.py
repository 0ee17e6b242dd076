"""Format detection, skill labels from manifests, and file-level errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.motion.test_myoskeleton import write_locomujoco
from uniexo.errors import InputError
from uniexo.motion.loaders import detect_format, load_source, skill_from_label, skill_from_manifest

DATA = Path(__file__).parents[1] / "data"


def test_detect_formats(tmp_path):
    assert detect_format(DATA / "tiny_cgspeed.bvh") == "bvh"
    np.savez(tmp_path / "smpl.npz", positions=np.zeros((3, 24, 3)), fps=30)
    assert detect_format(tmp_path / "smpl.npz") == "smpl_npz"
    write_locomujoco(tmp_path / "myo.npz")
    assert detect_format(tmp_path / "myo.npz") == "myoskeleton"
    # Content wins over the extension: a BVH saved as .txt is still a BVH.
    (tmp_path / "clip.txt").write_text((DATA / "tiny_cgspeed.bvh").read_text())
    assert detect_format(tmp_path / "clip.txt") == "bvh"
    np.savez(tmp_path / "other.npz", weights=np.zeros(3))
    with pytest.raises(InputError, match="neither"):
        detect_format(tmp_path / "other.npz")
    (tmp_path / "x.csv").write_text("a,b\n")
    with pytest.raises(InputError, match="unknown motion file format"):
        detect_format(tmp_path / "x.csv")


def test_skill_labels():
    assert skill_from_label("walk_turn (90-deg left)") == "turn"
    assert skill_from_label("run_jog") == "run"
    assert skill_from_label('walk_straight (CMU 02_01 "walk")') == "walk"
    assert skill_from_label("stand (genuine idle)") == "stand"
    assert skill_from_label("stand->walk->stop (stylised)") is None


def test_manifest_lookup_and_missing_skill(tmp_path):
    sub = tmp_path / "set"
    sub.mkdir()
    clip = sub / "a.bvh"
    clip.write_text((DATA / "tiny_cgspeed.bvh").read_text())
    with pytest.raises(InputError) as info:
        load_source(clip)
    assert info.value.field == "skill" and str(clip) in str(info.value)
    (tmp_path / "MANIFEST.tsv").write_text("file\tskill\nset/a.bvh\twalk_turn (left)\n")
    assert skill_from_manifest(clip) == "turn"
    (c,) = load_source(clip)
    assert c.skill == "turn" and c.source == "bvh" and c.clip_id == "a" and c.num_frames == 12
    with pytest.raises(InputError, match="skill label"):
        load_source(clip, skill="dance")


def test_real_manifests_label_the_shared_clips(shared_mocap):
    assert load_source(shared_mocap / "cmu30" / "16_27.bvh")[0].skill == "turn"
    assert load_source(shared_mocap / "cmu30" / "16_35.bvh")[0].skill == "run"
    assert load_source(shared_mocap / "cmu" / "02_01.bvh")[0].skill == "walk"
