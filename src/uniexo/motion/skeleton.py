"""The SMPL joint layout that source clips are converted to (AMASS-style joint positions).

Every source (synthetic generator, CMU BVH, SMPL `.npz`) is brought to this layout: an array of
shape (T, 24, 3) in metres, world z-up, x forward at the start of the clip where known.
"""

from __future__ import annotations

SMPL_JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hand",
    "right_hand",
)
SMPL_PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21)
NUM_SMPL_JOINTS = len(SMPL_JOINT_NAMES)
SMPL_INDEX: dict[str, int] = {name: i for i, name in enumerate(SMPL_JOINT_NAMES)}

# The joints the retargeter uses ("left_foot"/"right_foot" are the SMPL toe-base joints).
LEG_JOINTS: tuple[str, ...] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_foot",
    "right_foot",
)
