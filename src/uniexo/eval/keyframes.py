"""Rendered key frames and an animation of the policy beside its reference (MuJoCo's offscreen renderer).

MuJoCo fixes its GL backend when it is first imported, and the evaluation imports it long before it
renders (with `MUJOCO_GL=disable` under `make`), so the drawing runs in a child process
(`python -m uniexo.eval.keyframes REQUEST OUT`) with the backend `model.render.select_gl_backend`
picks: EGL on an NVIDIA machine, OSMesa on the CPU. The request is an .npz of MyoLeg poses (root
position and quaternion, then the 28 joints in `JOINT_NAMES` order) for the policy and the reference
at the same frames. Outputs: `keyframes_<skill>.png` (policy row above reference row), an animated
GIF (Pillow) and, where ffmpeg exists, the same as MP4 (mediapy).
"""

from __future__ import annotations

import ctypes.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from uniexo.io import atomic_path
from uniexo.model.assembly import ModelConfig, build_model
from uniexo.model.myoleg import JOINT_NAMES, joint_qpos_indices

ANIMATION_FPS = 25  # every 4th frame of the 100 Hz rollout


def gl_backends(env: dict[str, str] | None = None) -> list[str]:
    """Offscreen backends to try, best first: the one MUJOCO_GL names (mjlab sets egl unless told otherwise),
    else EGL on an NVIDIA machine and OSMesa on the CPU; then the other one (where its library exists)."""
    env = os.environ if env is None else env
    first = env.get("MUJOCO_GL", "")
    if first not in ("egl", "osmesa"):  # unset, glfw (needs a display) or disable
        first = "egl" if Path("/dev/nvidia0").exists() else "osmesa"
    order = [first, "osmesa" if first == "egl" else "egl"]
    return [b for b in order if b == "egl" or ctypes.util.find_library("OSMesa") is not None]


def write_request(path: Path, keyframes: dict[str, dict], animation: dict | None, size: int) -> Path:
    """keyframes[skill] = {"policy": (K, 35), "reference": (K, 35), "times": (K,)}; animation likewise (T, 35)."""
    arrays, meta = {}, {"size": int(size), "skills": list(keyframes), "animation": None}
    for skill, kf in keyframes.items():
        for k in ("policy", "reference", "times"):
            arrays[f"{skill}/{k}"] = np.asarray(kf[k], dtype=np.float64)
    if animation is not None:
        meta["animation"] = animation["name"]
        for k in ("policy", "reference"):
            arrays[f"animation/{k}"] = np.asarray(animation[k], dtype=np.float64)
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    return path


def render_in_subprocess(request: Path, out: Path, timeout_s: float = 600) -> tuple[list[Path], str]:
    """Run the renderer in a child on the first backend that works; (files written, backend or why none)."""
    errors = []
    for backend in gl_backends():
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        res = subprocess.run(
            [sys.executable, "-m", "uniexo.eval.keyframes", str(request), str(out)],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
        if res.returncode == 0:
            return [Path(line) for line in res.stdout.split() if line.strip()], backend
        errors.append(f"{backend}: {res.stderr.strip().splitlines()[-1] if res.stderr.strip() else res.returncode}")
    return [], "no offscreen GL backend worked (" + "; ".join(errors or ["OSMesa absent, EGL not tried"]) + ")"


# -- the child process ---------------------------------------------------------------------------


class PoseRenderer:
    """MyoLeg (no exoskeleton) drawn at given poses from the right side of the walking direction."""

    def __init__(self, size: int):
        import mujoco  # lazy: mujoco is slow; pipeline.evaluate imports this module

        self.model = build_model(ModelConfig(exo_enabled=False))
        self.data = mujoco.MjData(self.model)
        self.joint_adr = joint_qpos_indices(self.model, JOINT_NAMES)
        root = next(j for j in range(self.model.njnt) if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE)
        self.root_adr = int(self.model.jnt_qposadr[root])
        self.size = size
        self.model.vis.global_.offwidth = max(self.model.vis.global_.offwidth, size)
        self.model.vis.global_.offheight = max(self.model.vis.global_.offheight, size)
        self.model.vis.quality.offsamples = 0  # no multisampling, shadows, reflections or skybox: 15x faster on a CPU
        self.renderer = mujoco.Renderer(self.model, height=size, width=size)
        self.pelvis = self.model.body("pelvis").id

    def __call__(self, pose: np.ndarray, azimuth: float) -> np.ndarray:
        import mujoco  # lazy: mujoco is slow; pipeline.evaluate imports this module

        self.data.qpos[self.root_adr : self.root_adr + 7] = pose[:7]
        self.data.qpos[self.joint_adr] = pose[7:]
        mujoco.mj_forward(self.model, self.data)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.data.xpos[self.pelvis] + np.array([0.0, 0.0, -0.15])
        cam.distance, cam.azimuth, cam.elevation = 2.8, azimuth, -8.0
        self.renderer.update_scene(self.data, camera=cam)
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
        ):
            self.renderer.scene.flags[flag] = 0
        return self.renderer.render().copy()


def side_azimuth(quat_wxyz: np.ndarray) -> float:
    """Camera azimuth (deg) that looks at the model's right side: MyoLeg faces -y of its root frame, and
    azimuth 0 looks along +x at the right side of a model facing -y (model/render.py)."""
    w, x, y, z = quat_wxyz
    fwd = -np.array([2 * (x * y - w * z), 1 - 2 * (x * x + z * z)])  # -(R[:, 1]) in the ground plane
    return float(np.degrees(np.arctan2(fwd[0], -fwd[1])))


def _label(image: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw  # lazy: ~20 ms; only the render subprocess draws (pipeline.evaluate imports us)

    im = Image.fromarray(image)
    ImageDraw.Draw(im).text((4, 3), text, fill=(0, 0, 0))
    return np.asarray(im)


def render_request(request: Path, out: Path) -> list[Path]:
    from PIL import Image  # lazy: as in _label

    data = np.load(request)
    meta = json.loads(str(data["meta"]))
    draw = PoseRenderer(meta["size"])
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for skill in meta["skills"]:
        pol, ref, times = data[f"{skill}/policy"], data[f"{skill}/reference"], data[f"{skill}/times"]
        az = [side_azimuth(r[3:7]) for r in ref]
        top = np.concatenate([_label(draw(p, a), f"policy {t:.2f} s") for p, a, t in zip(pol, az, times)], 1)
        bottom = np.concatenate([_label(draw(r, a), f"reference {t:.2f} s") for r, a, t in zip(ref, az, times)], 1)
        path = out / f"keyframes_{skill}.png"
        with atomic_path(path) as tmp:
            Image.fromarray(np.concatenate([top, bottom], 0)).save(tmp, format="PNG")
        written.append(path)
    if meta["animation"]:
        pol, ref = data["animation/policy"], data["animation/reference"]
        frames = []
        for p, r in zip(pol, ref):
            az = side_azimuth(r[3:7])
            frames.append(np.concatenate([_label(draw(p, az), "policy"), _label(draw(r, az), "reference")], 1))
        gif = out / f"motion_{meta['animation']}.gif"
        with atomic_path(gif) as tmp:
            images = [Image.fromarray(f) for f in frames]
            images[0].save(
                tmp, format="GIF", save_all=True, append_images=images[1:], duration=1000 // ANIMATION_FPS, loop=0
            )
        written.append(gif)
        if shutil.which("ffmpeg"):
            import mediapy  # lazy: ~0.5 s, only where ffmpeg exists

            mp4 = out / f"motion_{meta['animation']}.mp4"
            with atomic_path(mp4) as tmp:
                mediapy.write_video(tmp, np.stack(frames), fps=ANIMATION_FPS, codec="h264")
            written.append(mp4)
    return written


if __name__ == "__main__":
    for p in render_request(Path(sys.argv[1]), Path(sys.argv[2])):
        print(p)
