"""A stage's Parquet inputs as MLflow dataset inputs: name = path, digest = DVC's md5 of the file.

The digest is the same md5 DVC records for the file (in dvc.lock, or in the `.dir` listing of a
folder output), so a run's "Dataset" column says exactly which version of a table it read.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from uniexo.errors import InputError

ARROW_TO_MLFLOW = {
    "double": "double",
    "float": "float",
    "int64": "long",
    "int32": "integer",
    "bool": "boolean",
    "string": "string",
    "large_string": "string",
}


def parquet_files(paths: list[str | Path]) -> list[Path]:
    """The Parquet tables among `paths` (folders expanded, sorted)."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found.extend(sorted(p.rglob("*.parquet")))
        elif p.suffix == ".parquet" and p.is_file():
            found.append(p)
    return found


def md5(path: Path) -> str:
    h = hashlib.md5()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def describe(path: Path) -> dict[str, str]:
    """The fields of an MLflow Dataset for one Parquet file (schema as MLflow's colspec, rows as profile)."""
    import pyarrow as pa  # lazy: pyarrow is slow; pipeline.common imports this module via tracking
    import pyarrow.parquet as pq  # lazy: as pyarrow

    try:
        meta = pq.ParquetFile(path)
    except (pa.ArrowException, OSError) as exc:  # the named error `read_table` gives, before the stage reads it
        raise InputError(path, f"not a readable Parquet table ({type(exc).__name__}: {exc})") from None
    cols = [
        {"name": f.name, "type": ARROW_TO_MLFLOW.get(str(f.type), "binary" if "binary" in str(f.type) else str(f.type))}
        for f in meta.schema_arrow
    ]
    return {
        "name": path.as_posix(),
        "digest": md5(path),
        "source_type": "local",
        "source": json.dumps({"uri": path.resolve().as_uri()}),
        "schema": json.dumps({"mlflow_colspec": cols}),
        "profile": json.dumps({"num_rows": meta.metadata.num_rows, "num_bytes": path.stat().st_size}),
    }
