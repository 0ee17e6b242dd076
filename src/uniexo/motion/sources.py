"""Where the `data` stage's clips come from: the synthetic generator or a folder of real clips.

A real-data folder holds BVH / SMPL `.npz` / MyoSkeleton files and a manifest (TSV with at
least the columns `file` and `skill`) that labels each one. Skill labels are the canonical names
(walk, turn, backward, run, stand) or free text that `loaders.skill_from_label` maps to one
(e.g. `walk_turn (90-deg left)` -> turn).
"""

from __future__ import annotations

from pathlib import Path

from uniexo.errors import InputError
from uniexo.motion.clip import SourceClip
from uniexo.motion.loaders import load_source, skill_from_label
from uniexo.motion.manifest import manifest_label, missing_manifest_files, read_manifest
from uniexo.motion.skills import ALL_LABELS
from uniexo.motion.synthetic import SyntheticConfig, generate_clips

CLIP_SUFFIXES = (".bvh", ".npz")


def collect_real_clips(folder: Path, manifest_name: str, on_bad_clip: str) -> tuple[list[SourceClip], list[dict]]:
    """Load every clip file under `folder` (recursively) that the manifest labels."""
    if not folder.is_dir():
        raise InputError(folder, "data.source is neither 'synthetic' nor an existing folder", field="data.source")
    manifests = {folder: read_manifest(folder, manifest_name)}
    clips, skipped = [], []
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower() in CLIP_SUFFIXES)
    if not files:
        raise InputError(folder, f"no clip files ({', '.join(CLIP_SUFFIXES)}) found", field="data.source")
    for path in files:
        rel = path.relative_to(folder).as_posix()
        try:
            raw = manifest_label(path, folder, manifest_name, manifests)
            skill = skill_from_label(raw) if raw else None
            if skill is None:
                got = "the file is not listed there" if raw is None else f"got {raw!r}"
                raise InputError(
                    path, f"no skill label in {manifest_name} ({got}; expected one of {ALL_LABELS})", field="skill"
                )
            clips.extend(load_source(path, skill=skill, clip_id=rel.rsplit(".", 1)[0].replace("/", "__")))
        except InputError as exc:
            if on_bad_clip != "skip":
                raise
            skipped.append({"path": str(path), "reason": str(exc)})
    for exc in missing_manifest_files(folder, manifest_name):
        if on_bad_clip != "skip":
            raise exc
        skipped.append({"path": str(exc.where), "reason": str(exc)})
    return clips, skipped


def collect_clips(
    source: str, manifest_name: str, synthetic: SyntheticConfig, on_bad_clip: str, seed: int
) -> tuple[list[SourceClip], list[dict]]:
    if source == "synthetic":
        return [c.validate() for c in generate_clips(synthetic, seed)], []
    return collect_real_clips(Path(source), manifest_name, on_bad_clip)
