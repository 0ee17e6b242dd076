"""Split a file into parts the device host can send back (<= 16 MiB each), and join them again.

python benchmarks/gpu/parts.py split walk_actor.pt OUT/       # OUT/walk_actor.pt.part00, ...
python benchmarks/gpu/parts.py join  OUT/walk_actor.pt        # from OUT/walk_actor.pt.part*
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path

PART_BYTES = 15 * 2**20  # under the 16 MiB a returned file may have


def split(path: str | Path, out_dir: str | Path, part_bytes: int = PART_BYTES) -> list[Path]:
    """Write `path` as `<name>.partNN` files plus a `<name>.sha256` under `out_dir`."""
    path, out_dir = Path(path), Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = path.read_bytes()
    parts = []
    for i in range(0, max(len(data), 1), part_bytes):
        p = out_dir / f"{path.name}.part{i // part_bytes:02d}"
        p.write_bytes(data[i : i + part_bytes])
        parts.append(p)
    (out_dir / f"{path.name}.sha256").write_text(hashlib.sha256(data).hexdigest() + "\n")
    return parts


def join(path: str | Path) -> Path:
    """Rebuild `path` from its `.partNN` siblings, checking the recorded sha256 when present."""
    path = Path(path)
    parts = sorted(path.parent.glob(f"{path.name}.part*"))
    if not parts:
        raise FileNotFoundError(f"{path}: no {path.name}.partNN files next to it")
    data = b"".join(p.read_bytes() for p in parts)
    digest = path.parent / f"{path.name}.sha256"
    if digest.exists() and digest.read_text().strip() != hashlib.sha256(data).hexdigest():
        raise ValueError(f"{path}: joined parts do not match {digest.name}")
    path.write_bytes(data)
    return path


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("split", "join"))
    ap.add_argument("path")
    ap.add_argument("out_dir", nargs="?")
    a = ap.parse_args()
    print(split(a.path, a.out_dir or ".") if a.action == "split" else join(a.path))
