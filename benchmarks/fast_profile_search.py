"""The `fast` profile search: the walk expert trained for the same GPU-minutes under candidate configurations.

Each candidate overrides the paper `train_expert` section (network sizes, steps per env, epochs, envs); the
walk expert trains on the walk clips of `--train` for `--minutes` of training time (held-out checks not
counted), and every `--eval-every-s` seconds the deterministic policy is rolled out from frame 0 on the walk
clips of `--heldout` by the evaluation code (`uniexo.eval.rollout.evaluate_policy`, the training env's
reset convention). Held-out coverage is reported for the real (`--real` files) and all held-out walks.

Records (`fast_profile_search.json`): config, gpu_minutes, steps, mean_episode_length, heldout_coverage
(real walks), heldout_coverage_all, device, ... one per check; `fast_profile_search.png` compares the
curves. Each candidate's trainer state is kept under `--state-dir`, so `--continue NAME --minutes M` goes on
with one candidate on the same machine (its records appended); `--save-actor` writes the last trained
candidate's actor in parts under `--out` (the device returns files of <= 16 MiB).

  python benchmarks/fast_profile_search.py --train cmu/train.parquet syn/train.parquet \
      --heldout cmu/test.parquet syn/test.parquet --real cmu/test.parquet --minutes 2 --out results/
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks" / "gpu"))

from machine import code_commit, device_name  # noqa: E402

PAPER_NET = (2048, 1536, 1024, 1024, 512, 512)
# name -> (hidden dims of actor and critic, envs, steps per env, epochs, mini-batches[, learning rate, schedule]);
# without the last two the params' PPO (paper: 5e-5 adapted to a KL of 0.01)
CANDIDATES: dict[str, tuple] = {
    "paper": (PAPER_NET, 8192, 50, 10, 4),
    "mlp1024_s24_e5": ((1024, 512, 256), 8192, 24, 5, 4),
    "mlp512_s24_e5": ((512, 256, 128), 8192, 24, 5, 4),
    "mlp512_s24_e5_16k": ((512, 256, 128), 16384, 24, 5, 4),
    "mlp512_s50_e10": ((512, 256, 128), 8192, 50, 10, 4),
    "mlp1024_s24_e5_16k": ((1024, 512, 256), 16384, 24, 5, 4),
    # the CPU probe's learner (issue 33: 64-64, 24 steps, 5 epochs, a fixed 5e-4 learned where the collapsed
    # adaptive rate did not), at GPU envs
    "mlp64_s24_e5_lr5e-4": ((64, 64), 8192, 24, 5, 4, 5e-4, "fixed"),
    "mlp512_s24_e5_lr5e-4": ((512, 256, 128), 8192, 24, 5, 4, 5e-4, "fixed"),
    "smoke": ((64, 64), 32, 8, 2, 2),  # the CPU dry run's
    # CPU-sized candidates (2 cores, ~240 steps/s): what the CPU can show while no GPU comes
    "cpu_mlp64_s24_e5": ((64, 64), 32, 24, 5, 4),
    "cpu_mlp256_s24_e5": ((256, 128, 64), 32, 24, 5, 4),
    "cpu_mlp64_s24_e5_64env": ((64, 64), 64, 24, 5, 4),
}
DEFAULT_CONFIGS = ["paper", "mlp512_s24_e5", "mlp512_s24_e5_lr5e-4", "mlp64_s24_e5_lr5e-4"]


def candidate_config(base, name: str):
    """The `train_expert` config with candidate `name`'s sizes; returns (config, num_envs)."""
    hidden, envs, steps, epochs, mb, *schedule = CANDIDATES[name]
    ppo = dataclasses.replace(base.ppo, num_learning_epochs=epochs, num_mini_batches=mb)
    if schedule:
        ppo = dataclasses.replace(ppo, learning_rate=schedule[0], schedule=schedule[1])
    cfg = dataclasses.replace(
        base,
        num_steps_per_env=steps,
        actor=dataclasses.replace(base.actor, hidden_dims=hidden),
        critic=dataclasses.replace(base.critic, hidden_dims=hidden),
        ppo=ppo,
    )
    return cfg, envs


def candidate_params(name: str) -> list[str]:
    """Candidate `name` as the `dvc exp run -S` settings of the train_expert stage (`benchmarks/gpu/set_params.py`)."""
    hidden, envs, steps, epochs, mb, *schedule = CANDIDATES[name]
    out = [
        f"env.num_envs={envs}",
        f"train_expert.num_steps_per_env={steps}",
        f"train_expert.actor.hidden_dims=[{','.join(map(str, hidden))}]",
        f"train_expert.critic.hidden_dims=[{','.join(map(str, hidden))}]",
        f"train_expert.ppo.num_learning_epochs={epochs}",
        f"train_expert.ppo.num_mini_batches={mb}",
    ]
    if schedule:
        out += [f"train_expert.ppo.learning_rate={schedule[0]}", f"train_expert.ppo.schedule={schedule[1]}"]
    return out


def walk_clips(paths):
    from uniexo.motion.schema import read_motion

    return [c for p in paths for c in read_motion(p) if set(c.skill.tolist()) == {"walk"}]


def plot(records: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    for name in dict.fromkeys(r["config"] for r in records):
        rs = [r for r in records if r["config"] == name]
        for ax, key in zip(axes, ("mean_episode_length", "heldout_coverage", "heldout_coverage_all")):
            pts = [(r["gpu_minutes"], r[key]) for r in rs if r.get(key) is not None and r[key] == r[key]]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=".", label=name)
    for ax, label in zip(
        axes, ("mean episode length (steps)", "held-out coverage, real CMU walks", "held-out coverage, all walks")
    ):
        ax.set_xlabel("minutes of training (on the device in the title)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--profile", default="paper", help="params profile the candidates override")
    ap.add_argument(
        "--configs", nargs="*", default=None, help="fresh candidates (default: the four below, or none with --continue)"
    )
    ap.add_argument(
        "--continue",
        dest="cont",
        default=None,
        help="go on with this candidate (or `best`) from --state-dir, after --configs if both are given",
    )
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--heldout", nargs="+", required=True)
    ap.add_argument("--real", nargs="+", default=None, help="the held-out files of real walks (default: the first)")
    ap.add_argument("--minutes", type=float, default=2.0, help="training time per candidate")
    ap.add_argument("--continue-minutes", type=float, default=None, help="for --continue (default --minutes)")
    ap.add_argument("--eval-every-s", type=float, default=30.0)
    ap.add_argument("--out", default="results")
    ap.add_argument("--state-dir", default="/tmp/uniexo_search")
    ap.add_argument("--save-actor", default="walk_actor.pt", help="the last candidate's actor, in parts under --out")
    args = ap.parse_args()

    import torch

    from uniexo.config import load_config
    from uniexo.envs.metrics import tracking_metrics
    from uniexo.eval.rollout import evaluate_policy
    from uniexo.motion.schema import read_motion
    from uniexo.rl.trainer import PpoTrainer
    from uniexo.rl.vecenv import TrainingVecEnv
    from uniexo.training.task import build_env

    out, state_dir = Path(args.out), Path(args.state_dir)
    out.mkdir(parents=True, exist_ok=True)
    state_dir.mkdir(parents=True, exist_ok=True)
    base = load_config(ROOT / "params.yaml", overrides={"profile": args.profile})
    train, heldout = walk_clips(args.train), walk_clips(args.heldout)
    real_ids = {c.clip_id for p in (args.real or args.heldout[:1]) for c in read_motion(p)}
    longest = max(c.num_frames for c in train + heldout) / 100.0
    # the stages' own task builder on the params' env section (rewards, termination), one episode length for both
    env_cfg = dataclasses.replace(base.env, device=args.device, episode_length_s=longest)
    device = device_name(args.device)
    records_path = out / "fast_profile_search.json"
    records: list[dict] = []
    if (state_dir / "fast_profile_search.json").exists():  # earlier calls' candidates on this machine
        records = json.loads((state_dir / "fast_profile_search.json").read_text())
    print(f"[search] {len(train)} training walks, {len(heldout)} held-out ({len(real_ids)} real); {device}", flush=True)
    t = time.perf_counter()
    eval_env = build_env(env_cfg, heldout, base.seed, num_envs=len(heldout))
    print(f"[search] eval env built in {time.perf_counter() - t:.0f} s", flush=True)

    def heldout_eval(trainer) -> dict:
        policy = trainer.alg.get_policy()
        policy.eval()
        res = evaluate_policy(eval_env, policy)
        policy.train()
        real = [r for r in res if r.clip in real_ids]
        mean = lambda rs, k: sum(getattr(r, k) for r in rs) / len(rs) if rs else None  # noqa: E731
        return {
            "heldout_coverage": mean(real, "coverage"),
            "heldout_coverage_all": mean(res, "coverage"),
            "heldout_track_rate": mean(real, "track"),
            "heldout_termination_rate": mean(real, "terminated"),
            "heldout_world_error_m": mean(real, "mean_world_error_m"),
        }

    def save_records() -> None:
        text = json.dumps(records, indent=1)
        records_path.write_text(text)
        (state_dir / "fast_profile_search.json").write_text(text)
        plot(
            records,
            out / "fast_profile_search.png",
            f"walk expert, fast-profile candidates, {device}; paper: 2.9-4.9e9 steps per expert",
        )

    fresh = args.configs if args.configs is not None else ([] if args.cont else DEFAULT_CONFIGS)
    plan = [(name, args.minutes, False) for name in fresh]
    if args.cont:
        plan.append((args.cont, args.continue_minutes or args.minutes, True))
    for name, minutes, resume in plan:
        if name == "best":  # the candidate ahead at its last check: real held-out coverage, then episode length
            last = {r["config"]: r for r in records}
            name = max(last, key=lambda k: (last[k]["heldout_coverage"] or 0, last[k]["mean_episode_length"] or 0))
            print(f"[search] best so far: {name}", flush=True)
        cfg, n = candidate_config(base.train_expert, name)
        t = time.perf_counter()
        env = build_env(env_cfg, train, base.seed, num_envs=n)
        trainer = PpoTrainer(
            TrainingVecEnv(env, metrics_fn=tracking_metrics), cfg, args.device, seed=base.seed, name=name
        )
        state = state_dir / f"{name}.pt"
        trained_s = 0.0
        if resume:
            trainer.load(state)
            trained_s = max((r["gpu_minutes"] * 60 for r in records if r["config"] == name), default=0.0)
            print(f"[search] {name}: resumed at iteration {trainer.iteration} ({trained_s / 60:.1f} min)", flush=True)
        print(
            f"[search] {name}: {n} envs, hidden {cfg.actor.hidden_dims}, {cfg.num_steps_per_env} steps, "
            f"{cfg.ppo.num_learning_epochs} epochs; built in {time.perf_counter() - t:.0f} s",
            flush=True,
        )
        meta = {
            "config": name,
            "device": device,
            "code_commit": code_commit(),
            "num_envs": n,
            "hidden_dims": list(cfg.actor.hidden_dims),
            "num_steps_per_env": cfg.num_steps_per_env,
            "num_learning_epochs": cfg.ppo.num_learning_epochs,
            "num_mini_batches": cfg.ppo.num_mini_batches,
            "schedule": cfg.ppo.schedule,
            "initial_learning_rate": cfg.ppo.learning_rate,
            "train_clips": len(train),
            "heldout_clips": len(heldout),
            "heldout_real_clips": len(real_ids),
        }
        if not resume:
            records = [r for r in records if r["config"] != name]  # a candidate run again starts its curve afresh
            records.append(
                {
                    **meta,
                    "gpu_minutes": 0.0,
                    "iteration": 0,
                    "steps": 0,
                    "mean_episode_length": None,
                    "mean_reward": None,
                    **heldout_eval(trainer),
                }
            )
        budget = trained_s + minutes * 60
        while trained_s < budget:
            start_it, t0 = trainer.iteration, time.perf_counter()
            while time.perf_counter() - t0 < args.eval_every_s and trained_s + time.perf_counter() - t0 < budget:
                trainer.learn(trainer.iteration + 1)
            trained_s += time.perf_counter() - t0
            window = [x for x in trainer.history[start_it:] if x["mean_episode_length"] == x["mean_episode_length"]]
            mean = lambda k: sum(x[k] for x in window) / len(window) if window else None  # noqa: E731
            rec = {
                **meta,
                "gpu_minutes": trained_s / 60,
                "iteration": trainer.iteration,
                "steps": trainer.total_steps,
                "mean_episode_length": mean("mean_episode_length"),
                "mean_reward": mean("mean_reward"),
                "termination_rate": mean("termination_rate"),
                "kl": sum(x["kl"] for x in trainer.history[start_it:]) / max(len(trainer.history[start_it:]), 1),
                "steps_per_s": trainer.history[-1]["steps_per_s"],
                "learning_rate": trainer.alg.learning_rate,
                "action_std": trainer.history[-1]["action_std"],
                **heldout_eval(trainer),
            }
            records.append(rec)
            print(
                f"[search] {name} {rec['gpu_minutes']:.2f} min it {rec['iteration']} steps {rec['steps']:,}: "
                f"ep len {rec['mean_episode_length']}, held-out coverage real {rec['heldout_coverage']:.3f} "
                f"all {rec['heldout_coverage_all']:.3f}",
                flush=True,
            )
            save_records()
        trainer.save(state)
        if args.save_actor:
            save_actor_parts(trainer, out / args.save_actor)
        del trainer, env
        gc.collect()
        if torch.cuda.is_available():
            torch.cuda.empty_cache()


def save_actor_parts(trainer, path: Path) -> None:
    """The policy checkpoint as the experts stage writes it (`rl.checkpoint.save_policy`), in parts of <= 15 MiB
    beside `path`."""
    import tempfile

    from parts import split

    from uniexo.rl.checkpoint import save_policy

    with tempfile.TemporaryDirectory() as tmp:
        full = save_policy(trainer, Path(tmp) / path.name, skill="walk")  # the experts stage's own format
        print(f"[search] actor (iteration {trainer.iteration}) in {len(split(full, path.parent))} parts", flush=True)


if __name__ == "__main__":
    main()
