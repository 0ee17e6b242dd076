"""The render script draws the model with the exoskeleton visible (osmesa on CPU)."""

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(
    ctypes.util.find_library("OSMesa") is None, reason="Debian libosmesa6 is not installed (.ci/run installs it)"
)
def test_render_script_shows_the_exoskeleton(tmp_path):
    from PIL import Image

    env = {**os.environ, "MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
    for flag in ([], ["--no-exo"]):
        r = subprocess.run(
            [sys.executable, str(REPO / "scripts/render_model.py"), "--out", str(tmp_path), "--size", "240", *flag],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 0, r.stderr

    # The motor housings are orange (MOTOR_RGBA): present with the device, absent without it.
    def orange_pixels(name):
        img = np.asarray(Image.open(tmp_path / name).convert("RGB")).astype(int)
        return int(np.sum((img[..., 0] > 180) & (img[..., 1] > 70) & (img[..., 1] < 170) & (img[..., 2] < 60)))

    with_exo, without = orange_pixels("model_hip.png"), orange_pixels("model_noexo_hip.png")
    assert with_exo > 200, with_exo
    assert without < with_exo / 10
    img = np.asarray(Image.open(tmp_path / "model_front.png"))
    assert img.std() > 10  # not a blank frame
