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


def test_a_clip_the_manifest_does_not_list_is_named_as_such(tmp_path):
    (tmp_path / "MANIFEST.tsv").write_text("file\tskill\n")  # a header alone: it lists nothing (was: "needs columns")
    (tmp_path / "walk_01.npz").write_bytes(b"")
    with pytest.raises(InputError) as err:
        collect_real_clips(tmp_path, "MANIFEST.tsv", "error")
    assert str(err.value).startswith(
        f"{tmp_path / 'walk_01.npz'} [skill]: no skill label in MANIFEST.tsv (the file is not listed there; expected "
    )


def test_missing_manifest_and_folder(tmp_path):
    with pytest.raises(InputError, match="manifest"):
        collect_real_clips(tmp_path, "MANIFEST.tsv", "error")
    with pytest.raises(InputError, match="data.source"):
        collect_real_clips(tmp_path / "nope", "MANIFEST.tsv", "error")


def _clip_folder(tmp_path: Path, manifest: str) -> Path:
    from tests.motion.test_bvh import bvh_text

    (tmp_path / "set").mkdir()
    (tmp_path / "a.bvh").write_text(bvh_text(frames=4))
    (tmp_path / "set" / "b.bvh").write_text(bvh_text(frames=4))
    (tmp_path / "MANIFEST.tsv").write_text(manifest)
    return tmp_path


def test_a_listed_file_that_does_not_exist_is_an_error_naming_manifest_and_line(tmp_path):
    folder = _clip_folder(tmp_path, "file\tskill\na.bvh\twalk\nset/b.bvh\trun\ngone.bvh\twalk\n")
    with pytest.raises(InputError, match="line 4: 'gone.bvh' is listed but does not exist") as err:
        collect_real_clips(folder, "MANIFEST.tsv", "error")
    assert err.value.where == str(folder / "MANIFEST.tsv") and err.value.field == "file"


def test_missing_listed_files_are_skipped_entries_with_skip(tmp_path):
    folder = _clip_folder(tmp_path, "file\tskill\na.bvh\twalk\nset/b.bvh\trun\n")
    (folder / "set" / "MANIFEST.tsv").write_text("file\tskill\nb.bvh\trun\nc.bvh\twalk\n")  # nested manifest
    clips, skipped = collect_real_clips(folder, "MANIFEST.tsv", "skip")
    assert sorted(c.clip_id for c in clips) == ["a", "set__b"]
    assert [s["path"] for s in skipped] == [str(folder / "set" / "MANIFEST.tsv")]
    assert "line 3: 'c.bvh'" in skipped[0]["reason"]
