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
