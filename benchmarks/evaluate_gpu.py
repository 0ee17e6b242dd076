"""The `evaluate` stage on the device, from the checkpoints the GPU calls left: a real report at paper sizes.

Lays out a scratch pipeline workspace (`--workdir`, never the checkout) with what the earlier calls wrote on the
same warm machine: the walk expert (`train_learning.py`), the last DAgger student and the fine-tuned policy
(`dagger_gpu.py --save-student/--save-human`), the Stage-1 predictor (`stage1_gpu.py`) and the co-adapted
controllers (`coadapt.py --save-dir`); the held-out motion tables as the test split and transition sequences
stitched from the training tables (`pipeline.stitch.stitch_and_write`). Then it runs the stage itself
(`pipeline.evaluate.run_evaluate` under `stage_main`, params.yaml with `profile: paper` and the `--set` overrides),
so the report shows the GPU, the profile and the training behind each checkpoint. Without MLflow on the device
the stage's run is journalled to `.mlflow-pending/` (`uniexo relog` replays it). `reports/` and the journal are
packed as one `--out`/report_gpu.tar.gz.

  python benchmarks/evaluate_gpu.py --expert walk_actor.pt --student student.pt --human human.pt \
      --predictor predictor.pt --coadapt coadapt/ --test cmu/test.parquet syn/test.parquet \
      --train cmu/train.parquet syn/train.parquet --out results/
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import sys
import tarfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def parse_set(items: list[str]) -> dict:
    """`key=value` overrides (dvc exp run -S style), values parsed as YAML."""
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected key=value")
        out[key] = yaml.safe_load(value)
    return out


def lay_out(args, overrides: dict) -> Path:
    """The scratch workspace: params.yaml, the checkpoints at the stage paths, the test split and sequences."""
    import yaml

    from uniexo import artifacts
    from uniexo.config import load_config, set_dotted
    from uniexo.io import write_parquet
    from uniexo.motion.schema import read_motion, to_table
    from uniexo.pipeline.stitch import stitch_and_write
    from uniexo.rl.checkpoint import read_policy

    work = Path(args.workdir).resolve()
    if work == ROOT or ROOT in work.parents:
        raise SystemExit(f"--workdir {work}: must lie outside the checkout (its artifacts/ would be replaced)")
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    raw = yaml.safe_load((ROOT / "params.yaml").read_text())
    raw["profile"] = args.profile
    for key, value in overrides.items():
        set_dotted(raw, key, value)
    (work / "params.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    os.chdir(work)  # stage paths are relative to the pipeline root
    cfg = load_config("params.yaml")

    human = read_policy(args.human)
    start_round = int(human.get("start_round", 0))
    skill = args.skill
    for src, dst in ((args.expert, artifacts.expert_checkpoint(skill)), (args.human, artifacts.finetune_checkpoint()),
                     (args.student, artifacts.dagger_round_dir(start_round) / "student.pt"),
                     (args.predictor, artifacts.predictor_checkpoint())):  # fmt: skip
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    if args.coadapt:
        shutil.copytree(args.coadapt, artifacts.coadapt_dir())
    test = [c for p in args.test for c in read_motion(p)]
    train = [c for p in args.train for c in read_motion(p)]
    artifacts.retarget_dir().mkdir(parents=True)
    write_parquet(artifacts.retarget_test(), to_table(test))
    artifacts.stitch_dir().mkdir(parents=True)
    stitch = dataclasses.replace(cfg.stitch, num_sequences=args.sequences)
    seqs, _ = stitch_and_write(train, stitch, cfg.seed, artifacts.stitch_dir())
    print(f"[evaluate_gpu] workspace {work}: {len(test)} test clips, {len(seqs)} sequences, profile {cfg.profile}, "
          f"the distilled policy is DAgger round {start_round}", flush=True)  # fmt: skip
    return work


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--skill", default="walk", help="the skill of --expert (the only expert evaluated)")
    ap.add_argument("--expert", required=True)
    ap.add_argument("--student", required=True)
    ap.add_argument("--human", required=True, help="the fine-tuned policy (its start_round names the student's round)")
    ap.add_argument("--predictor", required=True)
    ap.add_argument("--coadapt", default=None, help="coadapt.py --save-dir folder (omit: Table III has Stage 1 only)")
    ap.add_argument("--test", nargs="+", required=True, help="motion tables evaluated as the test split")
    ap.add_argument("--train", nargs="+", required=True, help="tables the sequences are stitched from")
    ap.add_argument("--sequences", type=int, default=8, help="stitched sequences evaluated")
    ap.add_argument("--set", nargs="*", default=[], help="param overrides, e.g. evaluate.push_episodes_per_clip=2")
    ap.add_argument("--workdir", default="/tmp/uniexo_gpu/pipeline")
    ap.add_argument("--out", default="results")
    args = ap.parse_args()
    for name in ("expert", "student", "human", "predictor", "test", "train", "coadapt", "out"):
        value = getattr(args, name)
        if value is not None:  # absolute, before the chdir into the workspace
            setattr(args, name, [str(Path(v).resolve()) for v in value] if isinstance(value, list)
                    else str(Path(value).resolve()))  # fmt: skip

    from uniexo.pipeline.common import stage_main
    from uniexo.pipeline.evaluate import run_evaluate

    t0 = time.perf_counter()
    work = lay_out(args, parse_set(args.set))
    sys.argv = sys.argv[:1]  # stage_main reads a foreach item from argv[1]; evaluate has none
    try:
        stage_main("evaluate", run_evaluate, params=work / "params.yaml")
    finally:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with tarfile.open(out / "report_gpu.tar.gz", "w:gz") as tar:
            for name in ("reports", ".mlflow-pending", "params.yaml"):
                if (work / name).exists():
                    tar.add(work / name, arcname=name)
        print(f"[evaluate_gpu] {time.perf_counter() - t0:.0f} s; {out / 'report_gpu.tar.gz'}", flush=True)


if __name__ == "__main__":
    main()
