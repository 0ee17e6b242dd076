"""The `uniexo` command line: fast help, and each subcommand on explicit inputs."""

import subprocess
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("mujoco", "torch", "mlflow", "mink", "mjlab", "warp", "pandas", "pyarrow", "scipy")


def uniexo(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "uniexo.cli", *args], cwd=cwd or REPO, capture_output=True, text=True, timeout=600
    )


def test_help_lists_subcommands_without_heavy_imports():
    r = uniexo("--help")
    assert r.returncode == 0
    for sub in ("params", "summary", "retarget", "stitch", "relog", "export", "deploy"):
        assert sub in r.stdout
    # --help must not pay for the training stack: nothing heavy is imported by the CLI module.
    probe = "import sys, uniexo.cli; print(','.join(m for m in %r if m in sys.modules))" % (HEAVY,)
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "", f"uniexo.cli imports {loaded} at start-up"


def test_retarget_one_bvh_writes_motion_and_quality(tmp_path, shared_mocap):
    r = uniexo(
        "retarget",
        str(shared_mocap / "cmu30" / "16_35.bvh"),
        "--skill",
        "run",
        "--out",
        str(tmp_path),
        "--workers",
        "1",
    )
    assert r.returncode == 0, r.stderr
    quality = pd.read_parquet(tmp_path / "quality.parquet")
    from uniexo.pipeline.retarget import QUALITY_COLUMNS

    for col in QUALITY_COLUMNS:
        assert col in quality.columns
    assert len(quality) == 1 and quality.frames[0] > 100  # 41 frames at 30 fps -> ~134 at 100 Hz
    motion = pd.read_parquet(tmp_path / "motion.parquet")
    assert len(motion) == quality.frames[0]
    assert quality.ik_residual_feet_mm_mean[0] < 20.0  # issue 2: jog under 20 mm


def test_retarget_bad_file_is_one_clear_error(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    r = uniexo("retarget", str(bad), "--skill", "walk", "--out", str(tmp_path / "out"))
    assert r.returncode != 0
    assert "bad.bvh" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out" / "motion.parquet").exists()


def test_params_rejects_a_wrong_key(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("profile: smoke\nstich: {}\n")
    r = uniexo("params", "--params", str(p))
    assert r.returncode == 2 and "[stich]: unknown key" in r.stderr


def test_unwritable_out_is_found_before_the_work(tmp_path, shared_mocap):
    """Issue 11: a bad --out used to surface as a traceback after the whole retargeting."""
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("x")
    for cmd in (
        ["retarget", str(shared_mocap / "cmu30" / "16_35.bvh"), "--skill", "run", "--workers", "1"],
        ["stitch", str(tmp_path / "missing.parquet")],
    ):
        r = uniexo(*cmd, "--out", str(blocker / "out"))
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        assert "[--out]: cannot be created" in r.stderr and "not_a_folder" in r.stderr
