"""Learning run of the walk expert (paper networks and PPO) for a wall-clock budget, with held-out checks.

Trains `uniexo.rl.trainer.PpoTrainer` with the `train_expert` params of `--profile` on the walk
clips of `--train` motion tables, and every `--eval-every` iterations rolls the deterministic
policy out on the walk clips of `--heldout` tables from frame 0 (`uniexo.eval.rollout`). Writes
records (steps, mean_episode_length, mean_reward, heldout_coverage, ...) as JSON and the learning
curve as a PNG.

  python benchmarks/train_learning.py --train cmu/train.parquet syn/train.parquet \
      --heldout cmu/test.parquet syn/test.parquet --minutes 12 --out results/
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from machine import code_commit, device_name  # noqa: E402


def walk_clips(paths):
    from uniexo.motion.schema import read_motion

    return [c for p in paths for c in read_motion(p) if set(c.skill.tolist()) == {"walk"}]


def plot(records, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["steps"] / 1e6 for r in records]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    for ax, key, label in zip(
        axes,
        ("mean_episode_length", "mean_reward", "heldout_coverage"),
        ("mean episode length (steps)", "mean episode return", "held-out coverage"),
    ):
        pts = [(s, r[key]) for s, r in zip(steps, records) if r.get(key) is not None and r[key] == r[key]]
        ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o" if key == "heldout_coverage" else None)
        ax.set_xlabel("env steps (millions)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--num-envs", type=int, default=None, help="default: env.num_envs of the profile")
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--heldout", nargs="+", required=True)
    ap.add_argument("--minutes", type=float, default=12.0, help="training wall-clock budget")
    ap.add_argument("--eval-every", type=int, default=10)
    ap.add_argument("--eval-envs", type=int, default=256)
    ap.add_argument("--eval-episodes", type=int, default=4)
    ap.add_argument("--out", default="results")
    ap.add_argument("--save-actor", default="walk_actor.pt", help="actor checkpoint, written in parts under --out")
    args = ap.parse_args()

    from uniexo.config import load_config
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.envs.metrics import tracking_metrics
    from uniexo.eval.rollout import evaluate_policy, summarize
    from uniexo.rl.trainer import PpoTrainer
    from uniexo.rl.vecenv import TrainingVecEnv

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_config(ROOT / "params.yaml", overrides={"profile": args.profile})
    train, heldout = walk_clips(args.train), walk_clips(args.heldout)
    n = args.num_envs or cfg.env.num_envs
    longest = max(c.num_frames for c in train + heldout) / 100.0
    print(
        f"[learn] {len(train)} training walks ({sum(c.num_frames for c in train) / 6000:.2f} min), "
        f"{len(heldout)} held-out walks; {n} envs",
        flush=True,
    )
    t = time.perf_counter()
    env = make_imitation_env(ImitationTaskConfig(num_envs=n, device=args.device, episode_length_s=longest), train)
    eval_env = make_imitation_env(
        ImitationTaskConfig(
            num_envs=min(args.eval_envs, len(heldout) * args.eval_episodes),
            device=args.device,
            episode_length_s=longest,
        ),
        heldout,
    )
    print(f"[learn] envs built in {time.perf_counter() - t:.0f} s", flush=True)
    trainer = PpoTrainer(
        TrainingVecEnv(env, metrics_fn=tracking_metrics), cfg.train_expert, args.device, seed=cfg.seed, name="walk"
    )
    records = []

    def heldout_eval() -> dict:
        policy = trainer.alg.get_policy()
        policy.eval()
        res = summarize(evaluate_policy(eval_env, policy, episodes_per_clip=args.eval_episodes))
        policy.train()
        return res

    def save_actor_parts() -> None:
        """The actor alone (a later DAgger call loads it), in parts the device host can send back; after every
        check, so a run cut off by the call's time limit still hands on its latest actor."""
        if not args.save_actor:
            return
        import tempfile

        sys.path.insert(0, str(ROOT / "benchmarks" / "gpu"))
        from parts import split

        from uniexo.rl.checkpoint import EXPERT_CLASS, expert_model_kwargs, save_actor

        with tempfile.TemporaryDirectory() as tmp:
            path = save_actor(
                Path(tmp) / args.save_actor, trainer.alg.get_policy(), model_class=EXPERT_CLASS,
                model_kwargs=expert_model_kwargs(trainer.cfg), obs_groups=trainer.train_cfg["obs_groups"],
                obs_dims={k: int(v.shape[-1]) for k, v in trainer.obs.items()}, num_actions=trainer.env.num_actions,
                iteration=trainer.iteration, total_steps=trainer.total_steps, skill="walk",
            )  # fmt: skip
            print(f"[learn] actor (iteration {trainer.iteration}) saved in {len(split(path, out))} parts", flush=True)

    h0 = heldout_eval()
    records.append(
        {
            "iteration": 0,
            "steps": 0,
            "mean_episode_length": None,
            "mean_reward": None,
            "heldout_coverage": h0["coverage"],
            "heldout_termination_rate": h0["termination_rate"],
            "heldout_world_error_m": h0["world_error_m"],
        }
    )
    t_start = time.perf_counter()
    while time.perf_counter() - t_start < args.minutes * 60:
        trainer.learn(trainer.iteration + args.eval_every)
        h = trainer.history
        window = [x for x in h[-args.eval_every :] if x["mean_reward"] == x["mean_reward"]]
        ev = heldout_eval()
        rec = {
            "iteration": trainer.iteration,
            "steps": trainer.total_steps,
            "mean_episode_length": sum(x["mean_episode_length"] for x in window) / max(len(window), 1)
            if window
            else None,
            "mean_reward": sum(x["mean_reward"] for x in window) / max(len(window), 1) if window else None,
            "mean_step_reward": sum(
                sum(v for k, v in x.items() if k.startswith("reward/")) for x in h[-args.eval_every :]
            )
            / args.eval_every,
            "tracking_error_m": h[-1].get("tracking_error_m"),
            "steps_per_s": h[-1]["steps_per_s"],
            "heldout_coverage": ev["coverage"],
            "heldout_termination_rate": ev["termination_rate"],
            "heldout_world_error_m": ev["world_error_m"],
            "elapsed_s": time.perf_counter() - t_start,
        }
        records.append(rec)
        print(
            f"[learn] it {rec['iteration']} steps {rec['steps']:,}: ep len {rec['mean_episode_length']}, "
            f"held-out coverage {rec['heldout_coverage']:.3f}",
            flush=True,
        )
        meta = {
            "device": device_name(args.device),
            "code_commit": code_commit(),
            "profile": args.profile,
            "num_envs": n,
            "train_clips": len(train),
            "heldout_clips": len(heldout),
        }
        (out / "train_learning.json").write_text(json.dumps([{**meta, **r} for r in records], indent=2))
        plot(
            records,
            out / "walk_expert_learning.png",  # after every check, so a cut-off run keeps its curve
            f"walk expert, {meta['device']}, {n} envs, {trainer.total_steps / 1e6:.3g} M steps "
            f"(paper: 2.9-4.9e9 per expert)",
        )
        save_actor_parts()


if __name__ == "__main__":
    main()
