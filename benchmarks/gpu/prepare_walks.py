"""The walk clips the GPU learning run carries (`artifacts/gpu/`, git-ignored; about 8 MB).

`cmu/{train,test}.parquet`: the real CMU walks of `../shared/mocap/cmu_more`, split ~9:1 as the data
stage splits; `syn/{train,test}.parquet`: synthetic walks of the embedded generator (`--synthetic`
clips, the splits capped at `--max-synthetic-train` / `--max-synthetic-test` to keep the transfer small). Both are
retargeted with the stage's own IK settings (params.yaml `retarget.ik`). On 2 cores: about 2 minutes.

  python benchmarks/gpu/prepare_walks.py [--source ../shared/mocap/cmu_more] [--synthetic 40]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src"))


def walks(source: str, cfg, seed: int, workers: int, synthetic_cfg=None, test_fraction: float | None = None):
    from uniexo.motion.kinematics import model_heading, net_heading_change, smpl_heading
    from uniexo.motion.retarget import retarget_clips
    from uniexo.motion.sources import collect_clips
    from uniexo.motion.split import split_clips

    clips, _ = collect_clips(source, cfg.data.manifest, synthetic_cfg or cfg.data.synthetic, "error", seed)
    clips = [c for c in clips if c.skill == "walk"]
    heading = [
        float(net_heading_change(smpl_heading(c.joints) if c.joints is not None else model_heading(c.root_quat)))
        for c in clips
    ]
    fraction = cfg.data.test_fraction if test_fraction is None else test_fraction
    split = split_clips(["walk"] * len(clips), heading, [c.duration for c in clips], fraction, seed)
    motions, _, _ = retarget_clips(clips, cfg.retarget.ik, workers=workers)
    by_id = dict(zip([c.clip_id for c in clips], split, strict=True))
    return {s: [m for m in motions if by_id[m.clip_id] == s] for s in ("train", "test")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", default=str(ROOT.parent / "shared" / "mocap" / "cmu_more"))
    ap.add_argument("--synthetic", type=int, default=40, help="synthetic walk clips generated")
    ap.add_argument(
        "--max-synthetic-train",
        type=int,
        default=5,
        help="5 and no test split: the walks, the repo "
        "and the last two bundle chunks fit the 64 MiB one device call carries",
    )
    ap.add_argument("--max-synthetic-test", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--real-test-fraction",
        type=float,
        default=0.25,
        help="of the real walks (8 in cmu_more: 0.25 holds out 2, the data stage's 0.1 only 1)",
    )
    ap.add_argument("--out", default=str(ROOT / "artifacts" / "gpu"))
    args = ap.parse_args()

    from uniexo.config import load_config
    from uniexo.motion.schema import write_motion

    cfg = load_config(ROOT / "params.yaml")
    syn = dataclasses.replace(cfg.data.synthetic, clips_per_skill={"walk": args.synthetic})
    sets = {
        "cmu": walks(args.source, cfg, cfg.seed, args.workers, test_fraction=args.real_test_fraction),
        "syn": walks("synthetic", cfg, cfg.seed, args.workers, syn),
    }
    sets["syn"]["train"] = sets["syn"]["train"][: args.max_synthetic_train]
    sets["syn"]["test"] = sets["syn"]["test"][: args.max_synthetic_test]
    for name, splits in sets.items():
        for split, motions in splits.items():
            if not motions:
                continue
            path = Path(args.out) / name / f"{split}.parquet"
            path.parent.mkdir(parents=True, exist_ok=True)
            write_motion(path, motions)
            print(f"{path}: {len(motions)} walk clips, {sum(m.num_frames for m in motions) / 6000:.2f} min")
    # The device bundle lacks qpsolvers, which params validation imports (pure Python; train.sh adds pylib/).
    import shutil

    import qpsolvers

    pylib = Path(args.out) / "pylib" / "qpsolvers"
    shutil.rmtree(pylib, ignore_errors=True)
    shutil.copytree(Path(qpsolvers.__file__).parent, pylib, ignore=shutil.ignore_patterns("__pycache__"))
    print(f"{pylib}: copied for the device")


if __name__ == "__main__":
    main()
