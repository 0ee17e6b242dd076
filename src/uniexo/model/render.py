"""Offscreen snapshots of the model, so a person can check where the exoskeleton sits.

MuJoCo picks its GL backend from MUJOCO_GL when `mujoco` is first imported: call
`select_gl_backend()` before that (egl where an NVIDIA device exists, else osmesa, which needs
Debian's libosmesa6).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image

from uniexo.io import atomic_path
from uniexo.model.exoskeleton import set_exo_pose
from uniexo.model.myoleg import coupled_knee_values, knee_coupling_polynomials

if TYPE_CHECKING:
    import mujoco


def select_gl_backend() -> str:
    """Set MUJOCO_GL / PYOPENGL_PLATFORM unless the caller already chose; return the backend."""
    backend = os.environ.get("MUJOCO_GL") or ("egl" if Path("/dev/nvidia0").exists() else "osmesa")
    os.environ["MUJOCO_GL"] = backend
    os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


@dataclass(frozen=True)
class View:
    """A free camera: looks at `lookat` (world, or relative to `track_body` if set) from `distance`."""

    name: str
    lookat: tuple[float, float, float]
    distance: float
    azimuth: float  # deg; MyoLeg faces world -y, so 90 looks at its front, 0 at its right side
    elevation: float  # deg, negative looks down
    track_body: str | None = None


# Front, right side, and a close-up of the right hip (model at the identity root pose, facing -y).
DEFAULT_VIEWS: tuple[View, ...] = (
    View("front", (0.0, 0.0, -0.1), 2.6, 90.0, -8.0, track_body="pelvis"),
    View("side", (0.0, 0.0, -0.1), 2.6, 0.0, -8.0, track_body="pelvis"),
    View("hip", (-0.12, 0.0, -0.08), 0.85, 35.0, -12.0, track_body="pelvis"),
    View("back", (0.0, 0.0, -0.05), 1.4, -120.0, -10.0, track_body="pelvis"),
)


def stride_pose(model: "mujoco.MjModel", data: "mujoco.MjData", height: float = 0.98) -> None:
    """A mid-stride pose (right hip flexed, left extended, some knee flexion), feet near the floor.

    Sets `data` in place; knee coupled coordinates follow their polynomials and the exo joints (if
    any) are solved to match the thighs, so the picture shows a consistent state.
    """
    import mujoco  # lazy: MUJOCO_GL must be set (select_gl_backend) before mujoco is first imported

    mujoco.mj_resetData(model, data)
    pose = {
        "hip_flexion_r": 0.45,
        "hip_flexion_l": -0.2,
        "hip_adduction_r": -0.05,
        "hip_adduction_l": -0.05,
        "knee_angle_r": 0.5,
        "knee_angle_l": 0.15,
        "ankle_angle_r": 0.05,
        "ankle_angle_l": -0.1,
    }
    for name, value in pose.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = value
    for coupled, (driver, coeffs) in knee_coupling_polynomials(model).items():
        q = data.qpos[model.jnt_qposadr[model.joint(driver).id]]
        data.qpos[model.jnt_qposadr[model.joint(coupled).id]] = coupled_knee_values(q, coeffs)
    data.qpos[2] = height
    if any(model.joint(i).name.startswith("exo_") for i in range(model.njnt)):
        set_exo_pose(model, data)
    mujoco.mj_forward(model, data)


def render_views(
    model: "mujoco.MjModel",
    data: "mujoco.MjData",
    views: tuple[View, ...] = DEFAULT_VIEWS,
    width: int = 960,
    height: int = 960,
) -> dict[str, np.ndarray]:
    """RGB images (height, width, 3) of `data` from each view, keyed by view name."""
    import mujoco  # lazy: MUJOCO_GL must be set (select_gl_backend) before mujoco is first imported

    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    images = {}
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for view in views:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            lookat = np.asarray(view.lookat, float)
            if view.track_body is not None:
                lookat = lookat + data.xpos[model.body(view.track_body).id]
            cam.lookat[:] = lookat
            cam.distance, cam.azimuth, cam.elevation = view.distance, view.azimuth, view.elevation
            renderer.update_scene(data, camera=cam)
            images[view.name] = renderer.render().copy()
    return images


def save_png(image: np.ndarray, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")
