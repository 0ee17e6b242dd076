"""Where the `data` stage's clips come from: the synthetic generator or a folder of real clips.

A real-data folder holds BVH / SMPL `.npz` / MyoSkeleton files and a manifest (TSV with at
least the columns `file` and `skill`) that labels each one. Skill labels are the canonical names
(walk, turn, backward, run, stand) or free text that `loaders.skill_from_label` maps to one
(e.g. `walk_turn (90-deg left)` -> turn).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from uniexo.errors import InputError
from uniexo.motion.clip import SourceClip
from uniexo.motion.skills import ALL_LABELS

if TYPE_CHECKING:
    from uniexo.motion.synthetic import SyntheticConfig

CLIP_SUFFIXES = (".bvh", ".npz")


def manifest_rows(path: Path) -> list[tuple[int, str, str]]:
    """(line number, file, raw skill label) of each row of a manifest (tab-separated, with a header)."""
    import csv

    if not path.exists():
        raise InputError(
            path, "real-data folders need a manifest labelling every clip (columns: file, skill)", field="data.manifest"
        )
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh, delimiter="\t")
        rows = [(reader.line_num, r) for r in reader]
    if not rows or "file" not in rows[0][1] or "skill" not in rows[0][1]:
        raise InputError(path, "manifest needs tab-separated columns `file` and `skill`", field="columns")
    return [(n, r["file"].strip(), (r.get("skill") or "").strip()) for n, r in rows if (r.get("file") or "").strip()]


def read_manifest(folder: Path, manifest_name: str) -> dict[str, str]:
    """file name -> raw skill label, from the folder's manifest (tab-separated)."""
    return {name: label for _, name, label in manifest_rows(folder / manifest_name)}


def missing_manifest_files(folder: Path, manifest_name: str) -> list[InputError]:
    """One error (naming the manifest, its line and the file) per manifest row under `folder`
    whose file does not exist: a clip listed but absent is lost data, not a silent drop."""
    errors = []
    for manifest in sorted(folder.rglob(manifest_name)):
        for line, name, _ in manifest_rows(manifest):
            if not (manifest.parent / name).exists():
                errors.append(
                    InputError(
                        manifest,
                        f"line {line}: {name!r} is listed but does not exist in {manifest.parent}",
                        field="file",
                    )
                )
    return errors


def collect_real_clips(folder: Path, manifest_name: str, on_bad_clip: str) -> tuple[list[SourceClip], list[dict]]:
    """Load every clip file under `folder` (recursively) that the manifest labels."""
    from uniexo.motion.loaders import load_source, skill_from_label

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
                raise InputError(
                    path,
                    f"no skill label in {manifest_name} (got {raw!r}; expected one of {ALL_LABELS})",
                    field="skill",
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


def manifest_label(
    path: Path, root: Path, manifest_name: str = "MANIFEST.tsv", cache: dict[Path, dict[str, str]] | None = None
) -> str | None:
    """The raw label of `path` in the nearest manifest listing it, from its folder up to `root`
    (nested data sets: each folder's manifest names its files relative to that folder)."""
    cache = {} if cache is None else cache
    for d in [path.parent, *path.parent.parents]:
        if d not in cache:
            cache[d] = read_manifest(d, manifest_name) if (d / manifest_name).exists() else {}
        rel = path.relative_to(d).as_posix()
        if rel in cache[d]:
            return cache[d][rel]
        if d == root:
            return None
    return None


def collect_clips(
    source: str, manifest_name: str, synthetic: SyntheticConfig, on_bad_clip: str, seed: int
) -> tuple[list[SourceClip], list[dict]]:
    if source == "synthetic":
        from uniexo.motion.synthetic import generate_clips

        return [c.validate() for c in generate_clips(synthetic, seed)], []
    return collect_real_clips(Path(source), manifest_name, on_bad_clip)
