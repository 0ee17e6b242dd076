"""Key frames and the animation are drawn in a child process with a working offscreen backend."""

from __future__ import annotations

import numpy as np
import pytest

from uniexo.eval import keyframes
from uniexo.motion.kinematics import rotation_to_wxyz, yaw_rotation


def test_the_camera_looks_at_the_right_side_of_the_walking_direction():
    # identity: MyoLeg faces -y and azimuth 0 looks at its right side (model/render.py)
    assert keyframes.side_azimuth(np.array([1.0, 0, 0, 0])) == pytest.approx(0.0, abs=1e-9)
    # yawed by +90 deg the model faces +x; its right side is seen looking along -y (azimuth -90 = 270)
    quat = rotation_to_wxyz(yaw_rotation(np.pi / 2))
    assert keyframes.side_azimuth(quat) % 360 == pytest.approx(90.0, abs=1e-6)


def test_backends_are_tried_best_first():
    assert keyframes.gl_backends({"MUJOCO_GL": "egl"})[0] == "egl"
    assert "egl" in keyframes.gl_backends({"MUJOCO_GL": "disable"})  # `make` disables GL for the parent only


def test_key_frames_and_animation_render(tmp_path):
    pose = np.zeros((2, 35))
    pose[:, 2], pose[:, 3] = 0.95, 1.0  # standing at the origin, identity root
    pose[1, 7] = 0.6  # then the right hip flexed (PIL merges identical GIF frames)
    kf = {"walk": {"policy": pose, "reference": pose, "times": [0.0, 0.1]}}
    request = keyframes.write_request(tmp_path / "r.npz", kf, {"name": "walk", "policy": pose, "reference": pose}, 48)
    files, backend = keyframes.render_in_subprocess(request, tmp_path / "out")
    if not files:
        pytest.skip(f"no offscreen rendering here: {backend}")
    from PIL import Image

    names = sorted(p.name for p in files)
    assert names[:2] == ["keyframes_walk.png", "motion_walk.gif"]
    frames = Image.open(tmp_path / "out" / "keyframes_walk.png")
    assert frames.size == (2 * 48, 2 * 48)  # two poses side by side, policy above reference
    pixels = np.asarray(frames.convert("RGB"))
    assert pixels.std() > 10  # a scene, not a blank image
    assert Image.open(tmp_path / "out" / "motion_walk.gif").n_frames == 2
