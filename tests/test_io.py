import pytest

from uniexo.io import atomic_path, write_json


def test_atomic_dir_replaces_only_on_success(tmp_path):
    out = tmp_path / "artifacts" / "data"
    with atomic_path(out) as tmp:
        tmp.mkdir()
        (tmp / "a.txt").write_text("first")
    assert (out / "a.txt").read_text() == "first"
    with pytest.raises(RuntimeError):
        with atomic_path(out) as tmp:
            tmp.mkdir()
            (tmp / "a.txt").write_text("half")
            raise RuntimeError("stage failed")
    assert (out / "a.txt").read_text() == "first"  # the old output is untouched
    assert sorted(p.name for p in out.parent.iterdir()) == ["data"]  # no temp leftovers


def test_atomic_write_that_writes_nothing_fails(tmp_path):
    with pytest.raises(FileNotFoundError):
        with atomic_path(tmp_path / "x.json"):
            pass
    assert list(tmp_path.iterdir()) == []


def test_write_json(tmp_path):
    import numpy as np

    write_json(tmp_path / "m.json", {"a": np.float32(1.5), "b": np.arange(2)})
    assert (tmp_path / "m.json").read_text().count("1.5") == 1
