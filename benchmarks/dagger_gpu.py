"""DAgger distillation rounds and one fine-tuning iteration of the unified policy, measured (issue 12).

From one trained expert checkpoint (`--expert`, e.g. the walk actor `train_learning.py` saved in
parts), on that expert's skill clips:

1. Rounds 0..`--rounds`-1 of the `dagger@r` stage's loop (`pipeline.dagger.collect`,
   `learning.aggregate.append_round`, `learning.distill.train_student`; round 0 the expert acts,
   later rounds the student): labelled pairs/s of the collection, student updates/s and pairs/s of
   the retraining over the whole aggregate set, and after each round the retrained student's
   on-policy action MSE to the expert's labels (the student acting, `--sequence-length` steps from a
   reset) and its tracking success (Track. rate) on the held-out clips from frame 0.
2. One PPO fine-tuning iteration at `--finetune-envs` x `num_steps_per_env` (paper profile
   `finetune` params: 8192 x 50) from the last round's student, with the rollout and update timed
   apart (after one warm-up iteration).

Records go to `--out`/dagger_rounds.json (round, action_mse, tracking_success, ...) and
`--out`/dagger_throughput.json (device, distillation pairs/s and updates/s, fine-tuning iteration).

  python benchmarks/dagger_gpu.py --expert walk_actor.pt --train cmu/train.parquet syn/train.parquet \
      --heldout cmu/test.parquet syn/test.parquet --out results/
  python benchmarks/dagger_gpu.py --device cpu --smoke --expert expert.pt --train ... --heldout ...
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from machine import code_commit, device_name, sync  # noqa: E402


def skill_clips(paths, skill: str):
    from uniexo.motion.schema import read_motion

    return [c for p in paths for c in read_motion(p) if set(c.skill.tolist()) == {skill}]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--smoke", action="store_true", help="the smoke profile's sizes (CPU check of the code path)")
    ap.add_argument("--expert", required=True, help="policy checkpoint of a trained expert (rl.checkpoint format)")
    ap.add_argument("--skill", default="walk")
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--heldout", nargs="+", required=True)
    ap.add_argument("--envs", type=int, default=4096, help="envs per round (paper: 8192 per skill)")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--epochs", type=int, default=None, help="default: dagger.epochs_per_round")
    ap.add_argument("--finetune-envs", type=int, default=None, help="default: env.num_envs; 0 skips fine-tuning")
    ap.add_argument("--eval-episodes", type=int, default=2)
    ap.add_argument("--max-seconds", type=float, default=None,
                    help="start no round that would end past this many seconds from the start (the last round's "
                         "time as the estimate); fine-tuning still runs, from the last round done")  # fmt: skip
    ap.add_argument("--out", default="results")
    ap.add_argument(
        "--save-human",
        default=None,
        help="write the fine-tuned policy here, in the finetune stage's format (coadapt's human)",
    )
    ap.add_argument(
        "--save-student", default=None, help="write the last round's student here (what evaluation calls distilled)"
    )
    args = ap.parse_args()
    started = time.perf_counter()

    import torch

    from uniexo.config import load_config
    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig, make_imitation_env
    from uniexo.envs.metrics import tracking_metrics
    from uniexo.eval.rollout import evaluate_policy, summarize
    from uniexo.learning.aggregate import AggregateSet, append_round
    from uniexo.learning.dagger import beta
    from uniexo.learning.distill import make_optimizer, train_student
    from uniexo.motion.skills import SKILL_ID
    from uniexo.pipeline.dagger import CLASS, collect, student_kwargs
    from uniexo.rl.checkpoint import build_actor, load_actor
    from uniexo.rl.trainer import PpoTrainer
    from uniexo.rl.vecenv import TrainingVecEnv

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = load_config(ROOT / "params.yaml", overrides={"profile": "smoke" if args.smoke else args.profile})
    sec, dev = cfg.dagger, args.device
    epochs = args.epochs or sec.epochs_per_round
    train, heldout = skill_clips(args.train, args.skill), skill_clips(args.heldout, args.skill)
    longest = max(c.num_frames for c in train + heldout) / 100.0
    expert, expert_state = load_actor(args.expert, dev)
    experts = {SKILL_ID[args.skill]: expert}
    print(
        f"[dagger] expert {args.expert} ({expert_state.get('total_steps', '?')} training steps); "
        f"{len(train)} training / {len(heldout)} held-out {args.skill} clips; {args.envs} envs",
        flush=True,
    )
    t = time.perf_counter()
    env = make_imitation_env(ImitationTaskConfig(num_envs=args.envs, device=dev, episode_length_s=longest), train)
    eval_env = make_imitation_env(
        ImitationTaskConfig(num_envs=len(heldout) * args.eval_episodes, device=dev, episode_length_s=longest), heldout
    )
    print(f"[dagger] envs built in {time.perf_counter() - t:.0f} s", flush=True)
    kwargs = student_kwargs(sec, expert_state["model_kwargs"]["distribution_cfg"]["init_std"])
    state = {
        "model_class": CLASS,
        "model_kwargs": kwargs,
        "obs_dims": expert_state["obs_dims"],
        "obs_groups": {"actor": ["reference", "proprio", "scan"]},
        "num_actions": expert_state["num_actions"],
    }
    torch.manual_seed(cfg.seed)
    student = build_actor(state, dev)
    optimizer = make_optimizer(sec.optimizer, student.parameters(), sec.learning_rate)

    def tracking_success() -> dict:
        student.eval()
        student.reset()
        res = summarize(evaluate_policy(eval_env, student, episodes_per_clip=args.eval_episodes))
        return res

    meta = {
        "device": device_name(dev),
        "code_commit": code_commit(),
        "profile": "smoke" if args.smoke else args.profile,
        "skill": args.skill,
        "envs": args.envs,
        "sequence_length": sec.sequence_length,
        "epochs_per_round": epochs,
        "batch_size": sec.batch_size,
        "expert_total_steps": expert_state.get("total_steps"),
    }
    student.eval()
    _, mse0 = collect(env, experts, student, 0.0, sec.sequence_length)
    ev0 = tracking_success()
    records = [
        {
            "round": -1,
            "note": "untrained student",
            "action_mse": mse0,
            "tracking_success": ev0["track_rate"],
            "coverage": ev0["coverage"],
        }
    ]
    _, mse_e = collect(env, experts, None, 1.0, sec.sequence_length)
    expert_ev = summarize(evaluate_policy(eval_env, expert, episodes_per_clip=args.eval_episodes))
    print(
        f"[dagger] expert on held-out: track {expert_ev['track_rate']:.3f}, coverage {expert_ev['coverage']:.3f}; "
        f"untrained student: action MSE {mse0:.4f}, track {ev0['track_rate']:.3f}",
        flush=True,
    )
    timing = []
    with tempfile.TemporaryDirectory() as tmp:
        previous, done, round_s = None, -1, 0.0
        for r in range(args.rounds):
            if args.max_seconds and time.perf_counter() - started + round_s > args.max_seconds:
                print(f"[dagger] --max-seconds {args.max_seconds:.0f}: round {r} would end past it; rounds 0-{done} "
                      "done, on to fine-tuning", flush=True)  # fmt: skip
                break
            p = beta(r)
            sync(dev)
            t0 = time.perf_counter()
            round_start = t0
            seqs, acting = collect(env, experts, None if p == 1.0 else student.eval(), p, sec.sequence_length)
            sync(dev)
            collect_s = time.perf_counter() - t0
            pairs = int(seqs["teacher_actions"].shape[0]) * sec.sequence_length
            t0 = time.perf_counter()
            agg_dir = Path(tmp) / f"round{r}"
            manifest = append_round(
                agg_dir,
                r,
                seqs,
                previous=previous,
                shard_sequences=sec.shard_sequences,
                obs_dtype=sec.obs_dtype,
                seed=cfg.seed + r,
            )
            append_s = time.perf_counter() - t0
            previous = agg_dir
            history = train_student(
                student,
                AggregateSet(agg_dir),
                epochs,
                sec.batch_size,
                sec.learning_rate,
                optimizer,
                lambda_kl=sec.lambda_kl,
                rho=sec.latent_rho,
                max_grad_norm=sec.max_grad_norm,
                seed=cfg.seed + r,
                device=dev,
            )
            train_s = sum(h["seconds"] for h in history)
            student.eval()
            _, on_policy = collect(env, experts, student, 0.0, sec.sequence_length)
            ev = tracking_success()
            rec = {
                "round": r,
                "beta": p,
                "action_mse": on_policy,
                "tracking_success": ev["track_rate"],
                "coverage": ev["coverage"],
                "acting_action_mse": acting,
                "pairs_this_round": pairs,
                "pairs_total": int(manifest["total_sequences"]) * sec.sequence_length,
                "final_loss": history[-1]["loss"],
                "final_kl": history[-1]["kl"],
                "train_action_mse": history[-1]["action_mse"],
            }
            records.append(rec)
            updates = sum(h["batches"] for h in history)
            timing.append(
                {
                    "round": r,
                    "collect_s": collect_s,
                    "labelled_pairs_per_s": pairs / collect_s,
                    "append_s": append_s,
                    "train_s": train_s,
                    "student_updates": updates,
                    "student_updates_per_s": updates / train_s,
                    "trained_pairs_per_s": sum(h["pairs"] for h in history) / train_s,
                }
            )
            print(
                f"[dagger] round {r}: {pairs:,} pairs in {collect_s:.1f} s ({pairs / collect_s:,.0f}/s), "
                f"{updates} updates in {train_s:.1f} s ({updates / train_s:.1f}/s); on-policy action MSE "
                f"{on_policy:.4f}, held-out track {ev['track_rate']:.3f}, coverage {ev['coverage']:.3f}",
                flush=True,
            )
            (out / "dagger_rounds.json").write_text(json.dumps([{**meta, **x} for x in records], indent=2))
            if args.save_student:  # after every round: a call cut off at its time limit still hands one on
                from uniexo.rl.checkpoint import save_actor

                save_actor(args.save_student, student, model_class=CLASS, model_kwargs=state["model_kwargs"],
                           obs_groups=state["obs_groups"], obs_dims=state["obs_dims"],
                           num_actions=state["num_actions"], round=r)  # fmt: skip
            done, round_s = r, time.perf_counter() - round_start
    env.close()
    eval_env.close()
    summary = {
        **meta,
        "expert_heldout_track_rate": expert_ev["track_rate"],
        "expert_heldout_coverage": expert_ev["coverage"],
        "expert_acting_action_mse": mse_e,
        "rounds": timing,
    }
    n_ft = cfg.env.num_envs if args.finetune_envs is None else args.finetune_envs
    if n_ft:
        ft = cfg.finetune
        start = {
            **state,
            "actor_state_dict": student.state_dict(),
            "model_kwargs": {**state["model_kwargs"], "sample_latent": False},
        }
        task = ImitationTaskConfig(
            num_envs=n_ft,
            device=dev,
            seed=cfg.seed,
            episode_length_s=longest,
            root_velocity_reward=True,
            termination_threshold_m=0.3,
        )
        venv = TrainingVecEnv(make_imitation_env(task, train), metrics_fn=tracking_metrics)
        trainer = PpoTrainer(venv, ft, dev, seed=cfg.seed, name="finetune", actor=start, critic_warmup_iterations=0)
        if dev.startswith("cuda"):
            torch.cuda.reset_peak_memory_stats()
        hist = trainer.learn(2)  # one warm-up iteration (graph capture, allocator), one timed
        last = hist[-1]
        summary["finetune_iteration"] = {
            "num_envs": n_ft,
            "num_steps_per_env": ft.num_steps_per_env,
            "rollout_s": last["rollout_s"],
            "update_s": last["update_s"],
            "iteration_s": last["rollout_s"] + last["update_s"],
            "policy_steps_per_s": last["steps_per_s"],
            "precision": ft.precision,
            "peak_gpu_mem_gib": torch.cuda.max_memory_allocated() / 2**30 if dev.startswith("cuda") else None,
        }
        print(
            f"[dagger] fine-tuning iteration at {n_ft} x {ft.num_steps_per_env}: rollout {last['rollout_s']:.2f} s, "
            f"update {last['update_s']:.2f} s ({last['steps_per_s']:,.0f} steps/s)",
            flush=True,
        )
        venv.close()
        if args.save_human:
            from uniexo.pipeline.finetune import save_finetuned

            save_finetuned(args.save_human, trainer, start, start_round=done,
                           expert_total_steps=expert_state.get("total_steps"))  # fmt: skip
            print(f"[dagger] fine-tuned policy saved to {args.save_human}", flush=True)
    (out / "dagger_throughput.json").write_text(json.dumps(summary, indent=2))
    print(f"[dagger] wrote {out / 'dagger_rounds.json'} and {out / 'dagger_throughput.json'}", flush=True)


if __name__ == "__main__":
    main()
