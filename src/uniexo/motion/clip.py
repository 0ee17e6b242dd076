"""A source clip as it comes from a dataset, before retargeting."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uniexo.errors import InputError
from uniexo.motion.skeleton import NUM_SMPL_JOINTS
from uniexo.motion.skills import ALL_LABELS


@dataclass
class SourceClip:
    """One motion clip in a source convention.

    Exactly one of `joints` (SMPL-layout joint positions, (T, 24, 3), metres, z-up) and
    `joint_angles` (MyoSkeleton/MyoLeg joint angles by joint name, each (T,), radians, with
    `root_pos` (T, 3) and `root_quat` (T, 4, w-first)) is set.
    """

    clip_id: str
    skill: str
    fps: float
    source: str  # "synthetic" | "bvh" | "smpl_npz" | "myoskeleton"
    path: str
    joints: np.ndarray | None = None
    joint_angles: dict[str, np.ndarray] | None = None
    root_pos: np.ndarray | None = None
    root_quat: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        if self.joints is not None:
            return int(self.joints.shape[0])
        assert self.root_pos is not None
        return int(self.root_pos.shape[0])

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps

    def validate(self) -> "SourceClip":
        """Raise InputError naming the file and the field for anything a retargeter cannot use."""
        if self.skill not in ALL_LABELS:
            raise InputError(self.path, f"skill label {self.skill!r} is not one of {ALL_LABELS}", field="skill")
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise InputError(self.path, f"fps must be a positive number, got {self.fps!r}", field="fps")
        if (self.joints is None) == (self.joint_angles is None):
            raise InputError(self.path, "a clip needs exactly one of joint positions or joint angles")
        if self.joints is not None:
            j = self.joints
            if j.ndim != 3 or j.shape[1:] != (NUM_SMPL_JOINTS, 3):
                raise InputError(
                    self.path, f"joint positions must have shape (T, 24, 3), got {j.shape}", field="joints"
                )
            if not np.all(np.isfinite(j)):
                bad = np.argwhere(~np.isfinite(j))[0]
                raise InputError(
                    self.path, f"non-finite joint position at frame {bad[0]}, joint {bad[1]}", field="joints"
                )
        else:
            if self.root_pos is None or self.root_quat is None:
                raise InputError(self.path, "joint-angle clips need root_pos and root_quat", field="root")
            for name, values in {"root_pos": self.root_pos, "root_quat": self.root_quat, **self.joint_angles}.items():
                if values.shape[0] != self.root_pos.shape[0]:
                    raise InputError(
                        self.path, f"{values.shape[0]} frames, expected {self.root_pos.shape[0]}", field=name
                    )
                if not np.all(np.isfinite(values)):
                    raise InputError(self.path, "non-finite values", field=name)
        if self.num_frames < 2:
            raise InputError(self.path, f"a clip needs at least 2 frames, got {self.num_frames}", field="frames")
        return self
