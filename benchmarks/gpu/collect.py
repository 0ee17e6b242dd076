"""Put what a device call returned where it belongs in this checkout (run here, after each call).

python benchmarks/gpu/collect.py <files_at>

- `*.json` records and `*.log` logs -> `benchmarks/results/` (logs named with the GPU, from `gpu.txt`);
- the learning figure -> `reports/gpu/walk_expert_learning.png`;
- `report_gpu.tar.gz` -> its `reports/` under `reports/gpu/`, its MLflow journal under `.mlflow-pending/`
  (replay with `uniexo relog`), its params as `reports/gpu/params.yaml`;
- checkpoint parts (`*.pt.partNN`, `*.sha256`) and `warp_cache.tgz` -> `artifacts/gpu/`, where the next
  session's call carries them (a later call need not retrain what an earlier one trained).
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RESULTS, REPORT, CARRIED = ROOT / "benchmarks/results", ROOT / "reports/gpu", ROOT / "artifacts/gpu"


def gpu_tag(src: Path) -> str:
    """`h100` / `h200` from the `nvidia-smi` line a call wrote to gpu.txt, else from its records' device field."""
    text = " ".join(p.read_text(errors="replace") for p in [src / "gpu.txt", *src.glob("*.json")] if p.exists())
    m = re.search(r"\b([A-Z]\d{3})\b", text)
    return m.group(1).lower() if m else "gpu"


def extract_report(tar_path: Path) -> list[Path]:
    """The report tarball's `reports/` under `reports/gpu/`, its `.mlflow-pending/` here, its params beside the
    report; tarfile's "data" filter refuses absolute paths, `..`, links out and special files."""
    placed = []
    with tempfile.TemporaryDirectory() as tmp, tarfile.open(tar_path) as tar:
        tar.extractall(tmp, filter="data")
        homes = {"reports": REPORT, ".mlflow-pending": ROOT / ".mlflow-pending", "params.yaml": REPORT / "params.yaml"}
        for name, dest in homes.items():
            src = Path(tmp) / name
            if src.is_dir():
                shutil.copytree(src, dest, dirs_exist_ok=True)
                placed += [dest / f.relative_to(src) for f in src.rglob("*") if f.is_file()]
            elif src.is_file():
                dest.parent.mkdir(parents=True, exist_ok=True)
                placed.append(Path(shutil.copyfile(src, dest)))
    return placed


def collect(src: Path) -> list[tuple[Path, Path]]:
    tag = gpu_tag(src)
    moves = []
    for f in sorted(p for p in src.iterdir() if p.is_file()):
        if f.name == "gpu.txt":
            continue
        if f.suffix == ".json":
            dest = RESULTS / f.name
        elif f.suffix == ".log":
            dest = RESULTS / f"{f.stem}_{tag}.log"
        elif f.suffix == ".png":
            dest = REPORT / f.name
        elif f.name == "report_gpu.tar.gz":
            n = len(extract_report(f))
            print(f"{f.name}: {n} files under {REPORT.relative_to(ROOT)}/ and .mlflow-pending/")
            continue
        elif re.search(r"\.part\d\d$", f.name) or f.suffix == ".sha256" or f.name == "warp_cache.tgz":
            dest = CARRIED / f.name
        else:
            print(f"left alone: {f.name}", file=sys.stderr)
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(f, dest)
        moves.append((f, dest))
        print(f"{f.name} -> {dest.relative_to(ROOT)}")
    return moves


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files_at", type=Path, help="the folder a device call's files were copied to")
    collect(ap.parse_args().files_at)


if __name__ == "__main__":
    main()
