"""Stage 1 on the device: a human policy's rollouts recorded and the exoskeleton predictor fitted to them.

From one human policy checkpoint (`--human`, rl.checkpoint format, e.g. a fine-tuned or expert actor),
the code of the `record_rollouts` and `train_predictor` stages on the given motion tables instead of the
DVC artifacts:

1. Rollouts: the stage's `pipeline.record_rollouts.record` (the policy deterministic from frame 0,
   termination at 0.3 m, episodes up to min(longest clip, `--max-seconds`), the hip signals and gait phase)
   on the clips of the four skills in `--train` (split `train`) and `--heldout` (split `test`),
   `--episodes-per-clip` each.
2. Predictor: targets (6 Hz zero-phase low-pass of each leg's moment over its skill's training peak),
   the per-leg controller fitted on the training rollouts (`predictor.train.fit`, the profile's
   `predictor` params, `--epochs` overriding) and scored on the held-out ones (clean and randomized).

Writes the checkpoint (`policies.exo_controller.save_checkpoint`, what `pipeline.coadapt.load_actors`
and `benchmarks/coadapt.py --predictor` read) to `--predictor-out`, and `--out`/stage1.json: device,
code_commit, profile, envs, rollout count and frames, rollout and fit seconds, final loss, the stage's
held-out score keys (`val/...`) and the rollouts' summary (`peak_moment_nm/<skill>`, ...).

  python benchmarks/stage1_gpu.py --device cuda:0 --human human.pt --train cmu/train.parquet syn/train.parquet \
      --heldout cmu/test.parquet syn/test.parquet --num-envs 512 --max-seconds 6 --out results/ \
      --predictor-out predictor.pt
  python benchmarks/stage1_gpu.py --device cpu --smoke --human artifacts/finetune/model.pt \
      --train artifacts/retarget/train.parquet --heldout artifacts/retarget/test.parquet --num-envs 4 \
      --max-seconds 2 --epochs 2 --out /tmp/stage1 --predictor-out /tmp/stage1/predictor.pt
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from machine import code_commit, device_name, sync  # noqa: E402


def four_skill_clips(paths):
    """The clips of the four skills in the motion tables (as `record_rollouts.rollout_items` keeps them)."""
    from uniexo.artifacts import SKILLS
    from uniexo.motion.schema import read_motion

    return [c for p in paths for c in read_motion(p) if set(c.skill.tolist()) <= set(SKILLS)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0", help="env, policy and predictor training device")
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--smoke", action="store_true", help="the smoke profile's sizes (CPU check of the code path)")
    ap.add_argument("--human", required=True, help="human policy checkpoint (rl.checkpoint format)")
    ap.add_argument("--train", nargs="+", required=True, help="motion tables rolled out as split train")
    ap.add_argument("--heldout", nargs="+", required=True, help="motion tables rolled out as split test")
    ap.add_argument("--num-envs", type=int, default=None, help="default: record_rollouts.num_envs")
    ap.add_argument("--max-seconds", type=float, default=None, help="default: record_rollouts.max_seconds")
    ap.add_argument("--episodes-per-clip", type=int, default=1,
                    help="episodes per clip (the policy and the start are deterministic: repeats differ only by "
                         "the device's float nondeterminism)")  # fmt: skip
    ap.add_argument("--epochs", type=int, default=None, help="default: predictor.epochs")
    ap.add_argument("--out", default="results")
    ap.add_argument("--predictor-out", required=True, help="where the predictor checkpoint goes")
    args = ap.parse_args()

    from uniexo.config import load_config
    from uniexo.errors import InputError
    from uniexo.eval.rollout import summarize
    from uniexo.pipeline.record_rollouts import record, summary
    from uniexo.pipeline.train_predictor import fit_predictor
    from uniexo.policies.exo_controller import save_checkpoint

    profile = "smoke" if args.smoke else args.profile
    cfg = load_config(ROOT / "params.yaml", overrides={"profile": profile})
    dev = args.device
    rec = cfg.record_rollouts
    rec = replace(rec, num_envs=args.num_envs or rec.num_envs,
                  max_seconds=args.max_seconds if args.max_seconds is not None else rec.max_seconds)  # fmt: skip
    sec = replace(cfg.predictor, epochs=args.epochs or cfg.predictor.epochs, device=dev)
    env_cfg = replace(cfg.env, device=dev)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    items = [(c, "clip", "train") for c in four_skill_clips(args.train)]
    items += [(c, "clip", "test") for c in four_skill_clips(args.heldout)]
    if not any(s == "train" for _, _, s in items):
        raise InputError(args.train[0], "no clips of the four skills to roll out", field="skill")
    echo = lambda line: print(f"[stage1] {line}", flush=True)  # noqa: E731
    recording = record(items, rec, env_cfg, cfg.seed, args.human, echo, episodes_per_clip=args.episodes_per_clip)
    rollouts, results, state = recording.rollouts, recording.results, recording.policy_state
    num_envs, limit, build_s, rollout_s = recording.num_envs, recording.limit_s, recording.build_s, recording.rollout_s
    rec_summary = summary(rollouts)
    tracking = {f"tracking/{k}": v for k, v in summarize(results).items()}
    print(f"[stage1] {rec_summary['rows']} frames from {len(rollouts)} rollouts in {rollout_s:.1f} s "
          f"({rec_summary['rows'] / rollout_s:,.0f} frames/s); track rate {tracking['tracking/track_rate']:.3f}; "
          "peak |moment| " + ", ".join(f"{k.split('/')[-1]} {v:.1f}" for k, v in rec_summary.items()
                                        if k.startswith("peak_moment_nm/")) + " N*m", flush=True)  # fmt: skip

    # the train_predictor stage's fit, on these rollouts
    train = [r for r in rollouts if r.split == "train"]
    held = [r for r in rollouts if r.split == "test"]
    print(f"[stage1] predictor: {sec.epochs} epochs on {dev}", flush=True)
    t_fit = time.perf_counter()
    fitted = fit_predictor(train, held, sec, cfg.seed, where=str(args.train[0]), profile=profile,
                           log=lambda line: print(f"[stage1] {line}", flush=True))  # fmt: skip
    sync(dev)
    fit_s = time.perf_counter() - t_fit
    model, divisor = fitted.model, fitted.divisor
    scores = {k: v for k, v in fitted.metrics.items() if k.startswith(("train/clean", "val/"))}
    rows = sum(r.steps for r in train)
    meta = {**fitted.meta, "benchmark": "stage1_gpu", "human": str(args.human)}
    save_checkpoint(args.predictor_out, model, meta=meta)  # atomic (uniexo.io.atomic_path)

    report = {
        "device": device_name(dev),
        "code_commit": code_commit(),
        "profile": profile,
        "human": str(args.human),
        "human_start_round": int(state.get("start_round", -1)),
        "num_envs": num_envs,
        "episodes_per_clip": args.episodes_per_clip,
        "episode_limit_s": limit,
        "env_build_s": build_s,
        "rollout_s": rollout_s,
        "rollout_frames_per_s": rec_summary["rows"] / rollout_s,
        "predictor_fit_s": fit_s,
        "epochs": sec.epochs,
        "batch_size": sec.batch_size,
        "final_loss": fitted.metrics["final_loss"],
        "train/rollouts": len(train),
        "train/windows": 2 * rows,
        "val/rollouts": len(held),
        "domain_randomization": float(sec.domain_randomization),
        "predictor_checkpoint": str(args.predictor_out),
        **{f"skill_peak_nm/{k}": float(v) for k, v in sorted(divisor.items())},  # the normalisers
        **{f"rollouts_summary/{k}": v for k, v in rec_summary.items()},
        **tracking,
        **scores,
        "loss_history": [row["loss"] for row in fitted.history],
    }
    (out / "stage1.json").write_text(json.dumps(report, indent=2))
    val = {k.split("/")[2]: v for k, v in scores.items() if k.startswith("val/clean/") and k.endswith("/r2")}
    print(f"[stage1] rollouts {rollout_s:.1f} s, fit {fit_s:.1f} s, final loss {report['final_loss']:.4f}; "
          f"held-out clean R^2 " + (", ".join(f"{k} {v:.3f}" for k, v in val.items()) or "n/a")
          + f"; {args.predictor_out}, {out / 'stage1.json'}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
