"""Smoke-scale learning curves of the walk expert under fp32 and bf16 autocast (issue 10's fairness check).

The paper profile trains with bf16 autocast of the MLPs (heads, ratios and losses in fp32) for speed;
that is fair only if learning is unchanged. This trains the same expert from the same seed on the same
clips once per `--precision`, for `--iterations` PPO iterations, and writes per-iteration mean reward,
episode length and KL for each, plus a PNG with both curves. bf16 autocast runs on the CPU as well,
so the check needs no GPU (the GPU adds TF32 matmuls, a smaller change than bf16).

  python benchmarks/precision_curves.py --device cpu --num-envs 16 --iterations 60 \
      --motion artifacts/retarget/train.parquet --out benchmarks/results/
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from machine import code_commit, device_name  # noqa: E402

CURVES = ("mean_reward", "mean_episode_length", "kl")


def train_curve(cfg, clips, precision: str, num_envs: int, device: str, seed: int) -> list[dict]:
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.envs.metrics import tracking_metrics
    from uniexo.rl.trainer import PpoTrainer
    from uniexo.rl.vecenv import TrainingVecEnv

    longest = max(c.num_frames for c in clips) / 100.0
    env = make_imitation_env(ImitationTaskConfig(num_envs=num_envs, device=device, episode_length_s=longest), clips)
    run_cfg = dataclasses.replace(cfg, precision=precision)
    trainer = PpoTrainer(TrainingVecEnv(env, metrics_fn=tracking_metrics), run_cfg, device, seed=seed, name=precision)
    history = trainer.learn()
    env.close()
    return [{"precision": precision, **{k: h.get(k) for k in ("iteration", "total_steps", *CURVES)}} for h in history]


def plot(records: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(CURVES), figsize=(13, 3.6))
    for ax, key in zip(axes, CURVES):
        for precision in dict.fromkeys(r["precision"] for r in records):
            pts = [(r["total_steps"], r[key]) for r in records if r["precision"] == precision and r[key] == r[key]]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], label=precision)
        ax.set_xlabel("env steps")
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--profile", default="smoke")
    ap.add_argument("--motion", default=str(ROOT / "artifacts/retarget/train.parquet"))
    ap.add_argument("--skill", default="walk")
    ap.add_argument("--num-envs", type=int, default=16)
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--precision", nargs="+", default=["fp32", "bf16"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results"))
    ap.add_argument("--figure", default=str(ROOT / "reports/figures/precision_learning_curves.png"))
    args = ap.parse_args()

    from uniexo.config import load_config
    from uniexo.motion.schema import read_motion

    cfg = load_config(ROOT / "params.yaml", overrides={"profile": args.profile}).train_expert
    cfg = dataclasses.replace(cfg, iterations=args.iterations, save_interval=args.iterations, fused_optimizer=False)
    clips = [c for c in read_motion(args.motion) if set(c.skill.tolist()) == {args.skill}]
    if not clips:
        raise SystemExit(f"{args.motion}: no clips of skill {args.skill!r}")
    records, seconds = [], {}
    for precision in args.precision:
        t = time.perf_counter()
        records += train_curve(cfg, clips, precision, args.num_envs, args.device, args.seed)
        seconds[precision] = time.perf_counter() - t
    meta = {
        "device": device_name(args.device),
        "code_commit": code_commit(),
        "profile": args.profile,
        "num_envs": args.num_envs,
        "skill": args.skill,
        "clips": len(clips),
        "hidden_dims": list(cfg.actor.hidden_dims),
        "seconds": seconds,
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "precision_curves.json").write_text(json.dumps({**meta, "records": records}, indent=2))
    tail = max(1, args.iterations // 4)
    print(f"{meta['device']}: {args.num_envs} envs, {args.iterations} iterations, actor {meta['hidden_dims']}")
    print(f"{'precision':>9} {'reward (last 25%)':>18} {'ep len (last 25%)':>18} {'seconds':>8}")
    for precision in args.precision:
        last = [r for r in records if r["precision"] == precision][-tail:]
        rew = sum(r["mean_reward"] for r in last if r["mean_reward"] == r["mean_reward"]) / len(last)
        eplen = sum(r["mean_episode_length"] for r in last if r["mean_episode_length"] == r["mean_episode_length"])
        print(f"{precision:>9} {rew:>18.3f} {eplen / len(last):>18.1f} {seconds[precision]:>8.0f}")
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    plot(records, Path(args.figure), f"walk expert, {args.profile} sizes, {meta['device']}: fp32 vs bf16 autocast")


if __name__ == "__main__":
    main()
