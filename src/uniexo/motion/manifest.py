"""Manifests of real-data folders: a tab-separated `file` / `skill` table labelling each clip.

Nested data sets carry their own manifests, each naming files relative to its folder; a clip takes
its label from the nearest manifest that lists it. A row naming a file that does not exist is an
error (lost data), never silently dropped.
"""

from __future__ import annotations

import csv
from pathlib import Path

from uniexo.errors import InputError


def manifest_rows(path: Path) -> list[tuple[int, str, str]]:
    """(line number, file, raw skill label) of each row of a manifest (tab-separated, with a header)."""
    if not path.exists():
        raise InputError(
            path, "real-data folders need a manifest labelling every clip (columns: file, skill)", field="data.manifest"
        )
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh, delimiter="\t")
        rows = [(reader.line_num, r) for r in reader]
    if not {"file", "skill"} <= set(reader.fieldnames or ()):  # a header alone is a manifest listing nothing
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
