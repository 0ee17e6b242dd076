"""Load any supported motion file into `SourceClip`s, detecting the format from content and extension.

Formats: BVH (text starting with HIERARCHY), SMPL joint-position `.npz`, MyoSkeleton joint-angle
`.npz` (LocoMuJoCo). A clip's skill comes from the caller or, if not given, from a MANIFEST.tsv
(columns `file` and `skill`) in the file's folder or one of its two parents.
"""

from __future__ import annotations

from pathlib import Path

from uniexo.errors import InputError
from uniexo.motion.bvh import load_bvh
from uniexo.motion.clip import SourceClip
from uniexo.motion.manifest import manifest_label
from uniexo.motion.myoskeleton import is_myoskeleton_npz, load_myoskeleton
from uniexo.motion.npz import read_npz
from uniexo.motion.skills import ALL_LABELS
from uniexo.motion.smpl_npz import is_smpl_npz, load_smpl_npz

FORMATS = ("bvh", "smpl_npz", "myoskeleton")


def detect_format(path: str | Path) -> str:
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found")
    with open(path, "rb") as fh:
        head = fh.read(64)
    if head.lstrip().startswith(b"HIERARCHY") or path.suffix.lower() == ".bvh":
        return "bvh"
    if head.startswith(b"PK") or path.suffix.lower() == ".npz":
        files = list(read_npz(path))
        if is_smpl_npz(files):
            return "smpl_npz"
        if is_myoskeleton_npz(files):
            return "myoskeleton"
        raise InputError(path, f"npz holds neither SMPL joint positions nor MyoSkeleton joint angles (keys {files})")
    raise InputError(path, "unknown motion file format (expected .bvh or .npz)")


def skill_from_label(text: str) -> str | None:
    """Map a manifest's free-text skill (e.g. 'walk_turn (90-deg left)', 'run_jog') to a label."""
    word = text.strip().split(" ")[0].split("(")[0].lower()
    if "->" in word:  # a sequence of activities has no single skill
        return None
    for label, prefixes in (
        ("turn", ("walk_turn", "turn")),
        ("backward", ("walk_back", "backward")),
        ("run", ("run", "jog")),
        ("walk", ("walk",)),
        ("stand", ("stand", "idle")),
    ):
        if word.startswith(prefixes):
            return label
    return None


def skill_from_manifest(path: str | Path) -> str | None:
    """The skill a MANIFEST.tsv in the file's folder or one of its two parents gives it."""
    path = Path(path).resolve()
    raw = manifest_label(path, path.parents[min(2, len(path.parents) - 1)])
    return skill_from_label(raw) if raw else None


def load_source(path: str | Path, skill: str | None = None, clip_id: str | None = None, **options) -> list[SourceClip]:
    """Read one file -> validated SourceClips (several for multi-trajectory MyoSkeleton files).

    options: `unit` for BVH (see uniexo.motion.bvh.UNITS), `yaw_offset` for MyoSkeleton.
    """
    path = Path(path)
    fmt = detect_format(path)
    if skill is None:
        skill = skill_from_manifest(path)
        if skill is None:
            raise InputError(
                path, "no skill label (pass --skill/skill= or list the file in a MANIFEST.tsv)", field="skill"
            )
    if skill not in ALL_LABELS:
        raise InputError(path, f"skill label {skill!r} is not one of {ALL_LABELS}", field="skill")
    clip_id = clip_id or path.stem
    if fmt == "bvh":
        joints, fps, meta = load_bvh(path, unit=options.get("unit"))
        clips = [SourceClip(clip_id, skill, fps, "bvh", str(path), joints=joints, meta=meta)]
    elif fmt == "smpl_npz":
        joints, fps, meta = load_smpl_npz(path)
        clips = [SourceClip(clip_id, skill, fps, "smpl_npz", str(path), joints=joints, meta=meta)]
    else:
        trajs = load_myoskeleton(path, yaw_offset=float(options.get("yaw_offset", 0.0)))
        clips = [
            SourceClip(
                clip_id if len(trajs) == 1 else f"{clip_id}_{i:03d}",
                skill,
                t["fps"],
                "myoskeleton",
                str(path),
                joint_angles=t["joint_angles"],
                root_pos=t["root_pos"],
                root_quat=t["root_quat"],
                meta=t["meta"],
            )
            for i, t in enumerate(trajs)
        ]
    return [c.validate() for c in clips]
