"""A failing stage exits with one clear line and leaves no half-written artifact."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def run_stage(tmp_path, stage, params_text):
    (tmp_path / "params.yaml").write_text(params_text)
    env = {
        "PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin",
        "PYTHONPATH": str(REPO / "src"),
        "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path}/mlflow.db",
        "HOME": str(tmp_path),
    }
    return subprocess.run(
        [sys.executable, str(REPO / "stages" / f"{stage}.py")],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_wrong_params_key_names_it(tmp_path):
    r = run_stage(tmp_path, "data", "profile: smoke\ndata:\n  sourc: synthetic\n")
    assert r.returncode == 2
    assert "[data.sourc]: unknown key" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "artifacts").exists()


def test_missing_input_names_the_file(tmp_path):
    r = run_stage(tmp_path, "stitch", "profile: smoke\n")
    assert r.returncode == 2
    assert "artifacts/retarget/train.parquet" in r.stderr and "dvc repro" in r.stderr
    assert not (tmp_path / "artifacts" / "stitch").exists()


def test_bad_real_clip_stops_data_stage_cleanly(tmp_path):
    clips = tmp_path / "clips"
    clips.mkdir()
    (clips / "MANIFEST.tsv").write_text("file\tskill\nbroken.bvh\twalk\n")
    (clips / "broken.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n")  # truncated
    r = run_stage(tmp_path, "data", f"profile: smoke\ndata:\n  source: {clips}\n")
    assert r.returncode == 2, r.stderr
    assert "broken.bvh" in r.stderr
    assert not (tmp_path / "artifacts").exists()


def test_coadapt_without_its_actors_names_the_missing_checkpoint(tmp_path):
    r = run_stage(tmp_path, "coadapt", "profile: smoke\n")
    assert r.returncode == 2, r.stderr
    assert "artifacts/finetune/model.pt" in r.stderr and "dvc repro finetune" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "artifacts" / "coadapt").exists()


def _stage_main_in(tmp_path, monkeypatch, body):
    """`stage_main("stitch", body)` in `tmp_path`, its exit code and stderr."""
    import pytest

    from uniexo.pipeline.common import stage_main

    (tmp_path / "params.yaml").write_text("profile: smoke\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path}/mlflow.db")
    monkeypatch.setattr(sys, "argv", ["stitch"])
    with pytest.raises(SystemExit) as stop:
        stage_main("stitch", body)
    return stop.value.code


def test_an_unwritable_output_folder_fails_before_the_work(tmp_path, monkeypatch, capsys):
    """Was: found only when the results were written, after every training iteration had run."""
    import uniexo.pipeline.common as common

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(common.tempfile, "TemporaryFile", refuse)  # (root ignores a read-only mode bit)
    ran = []
    assert _stage_main_in(tmp_path, monkeypatch, ran.append) == 2
    err = capsys.readouterr().err
    assert ran == [] and "[outs]: not writable" in err and "Permission denied" in err and "Traceback" not in err


def test_a_full_disk_is_one_line(tmp_path, monkeypatch, capsys):
    """Was: 48 lines of traceback."""

    def body(ctx):
        raise OSError(28, "No space left on device", "artifacts/finetune/model.pt")

    assert _stage_main_in(tmp_path, monkeypatch, body) == 1
    err = capsys.readouterr().err
    ours = [line for line in err.splitlines() if line.startswith("uniexo stitch")]  # (MLflow logs its own lines)
    assert len(ours) == 1 and "Traceback" not in err
    assert "No space left on device" in ours[0] and "artifacts/finetune/model.pt" in ours[0]


def test_a_dep_that_is_not_parquet_is_named_before_mlflow_logs_it(tmp_path):
    """Was: the MLflow input logging (before the stage's own `read_table`) raised a pyarrow traceback."""
    import pytest

    from uniexo.dataset_inputs import describe
    from uniexo.errors import InputError

    bad = tmp_path / "train.parquet"
    bad.write_text("clip,frame\na,0\n")
    with pytest.raises(InputError, match="not a readable Parquet table") as err:
        describe(bad)
    assert err.value.where == str(bad)


def _data_of_one_positions_clip(tmp_path, params_tail: str = "") -> str:
    """The data stage run on a folder of one real SMPL-positions clip (its joints in a line: IK cannot use them)."""
    import numpy as np

    clips = tmp_path / "clips"
    clips.mkdir()
    (clips / "MANIFEST.tsv").write_text("file\tskill\nwalk_01.npz\twalk\n")
    joints = np.zeros((40, 24, 3))
    joints[:, :, 2] = np.linspace(0.0, 1.7, 24)
    joints[:, :, 0] += np.linspace(0.0, 1.3, 40)[:, None]
    np.savez(clips / "walk_01.npz", positions=joints, fps=np.array(30.0))
    params = f"profile: smoke\ndata:\n  source: {clips}\n{params_tail}"
    r = run_stage(tmp_path, "data", params)
    assert r.returncode == 0, r.stderr
    return params


def test_a_positions_clip_missing_from_the_data_manifest_is_one_line(tmp_path):
    """Dropped from manifest.parquet after the data stage: retarget was a `KeyError` traceback naming no file."""
    import pandas as pd

    params = _data_of_one_positions_clip(tmp_path)
    manifest = tmp_path / "artifacts" / "data" / "manifest.parquet"
    pd.read_parquet(manifest).iloc[0:0].to_parquet(manifest, index=False)
    r = run_stage(tmp_path, "retarget", params)
    assert r.returncode == 2, r.stderr
    ours = [line for line in r.stderr.splitlines() if line.startswith("uniexo retarget")]
    assert ours == [
        "uniexo retarget: error: artifacts/data/positions.parquet [clip_id]: clip 'walk_01' is not in the manifest "
        "artifacts/data/manifest.parquet (the data stage writes both: `dvc repro data`)"
    ], r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "artifacts" / "retarget").exists()


def test_retarget_skipping_every_clip_is_one_line(tmp_path):
    """Was: a `KeyError: 'clip'` traceback from writing the empty quality table."""
    params = _data_of_one_positions_clip(tmp_path, "retarget:\n  on_bad_clip: skip\n")
    r = run_stage(tmp_path, "retarget", params)
    assert r.returncode == 2, r.stderr
    ours = [line for line in r.stderr.splitlines() if line.startswith("uniexo retarget")]
    assert len(ours) == 1 and "Traceback" not in r.stderr, r.stderr
    assert ours[0].startswith(
        "uniexo retarget: error: artifacts/data/manifest.parquet: no clip could be retargeted (1 skipped, the first: "
    )
    assert ours[0].endswith("; nothing written") and not (tmp_path / "artifacts" / "retarget").exists()
