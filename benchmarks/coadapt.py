"""Co-adaptation on the device: one iteration timed at --num-envs (paper: 2048), and a short run's eta+.

Builds the stage's env and trainer (`uniexo.pipeline.coadapt.build_coadapt`, the `coadapt` params of
--profile) from a fine-tuned human policy (--human) and a Stage-1 predictor (--predictor) on the motion
tables --motions, then runs --iterations co-adaptation iterations. Writes JSON (rewritten after every
iteration, so a cut-off run keeps what it measured): one record per iteration with `iteration`,
`eta_plus` (Eq. 10 on that iteration's rollouts; iteration 1 is the Stage-1 controller acting),
`mean_exo_reward`, `mean_human_reward` (per-step means of the Eq. 9 and Eq. 4 terms), each Eq. 9 term and
the exo's exploration std, the surrogate loss, the update's KL and its replay check (`replay_log_ratio`, max
|log pi/pi_old| at the first mini-batch: 0 when the update replays the rollout exactly); and one timing record
with `device`, `num_envs`, `iteration_s` (the median iteration after the first, which includes warm-up), its
rollout / update split and steps/s.

  python benchmarks/coadapt.py --device cuda:0 --num-envs 2048 --iterations 60 --out benchmarks/results
  python benchmarks/coadapt.py --device cpu --smoke --out /tmp/coadapt   # tiny sizes, the smoke artifacts
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from machine import code_commit, device_name  # noqa: E402

MOTIONS = ("artifacts/retarget/train.parquet", "artifacts/stitch/sequences.parquet")


def unified_motions(paths):
    """The four skills' clips (standing-only clips left out) and every stitched sequence, as the stage trains on."""
    from uniexo.artifacts import SKILLS
    from uniexo.motion.schema import read_motion

    out = []
    for p in paths:
        clips = read_motion(ROOT / p if not Path(p).is_absolute() else p)
        out += [c for c in clips if "sequences" in str(p) or set(c.skill.tolist()) <= set(SKILLS)]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--smoke", action="store_true", help="smoke profile, 2 envs, 3 iterations (CPU check)")
    ap.add_argument("--num-envs", type=int, default=None, help="default: coadapt.num_envs of the profile (paper 2048)")
    ap.add_argument("--iterations", type=int, default=None, help="default: 60 (smoke: 3)")
    ap.add_argument("--critic-warmup", type=int, default=None,
                    help="critic-only iterations first (default: 5, smoke 1; the stage's paper value 50 is for its "
                         "full run, a short run would never move the actors)")  # fmt: skip
    ap.add_argument("--num-steps", type=int, default=None, help="steps per env per iteration (default: the profile's)")
    ap.add_argument("--human", default="artifacts/finetune/model.pt", help="fine-tuned human policy checkpoint")
    ap.add_argument("--predictor", default="artifacts/predictor/model.pt", help="Stage-1 predictor checkpoint")
    ap.add_argument("--motions", nargs="+", default=list(MOTIONS), help="motion tables (clips and sequences)")
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument("--save-dir", default=None, help="write the stage's outputs here (human.pt, exo.pt, critic.pt)")
    args = ap.parse_args()

    from uniexo.config import load_config
    from uniexo.envs.exo.rewards import TERMS
    from uniexo.pipeline.coadapt import build_coadapt, iteration_summary, load_actors

    profile = "smoke" if args.smoke else args.profile
    cfg = load_config(ROOT / "params.yaml", overrides={"profile": profile})
    iterations = args.iterations or (3 if args.smoke else 60)
    warmup = args.critic_warmup if args.critic_warmup is not None else (1 if args.smoke else 5)
    sec = replace(cfg.coadapt, iterations=iterations, save_interval=iterations,
                  num_steps_per_env=args.num_steps or cfg.coadapt.num_steps_per_env)  # fmt: skip
    n = args.num_envs or (2 if args.smoke else sec.num_envs)
    env_cfg = replace(cfg.env, device=args.device)
    out = ROOT / args.out if not Path(args.out).is_absolute() else Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    human, predictor = load_actors(ROOT / args.human, ROOT / args.predictor)
    motions = unified_motions(args.motions)
    print(f"[coadapt] {len(motions)} clips and sequences; {n} envs on {args.device}, profile {profile}", flush=True)
    t = time.perf_counter()
    echo = lambda line: print(line, flush=True)  # noqa: E731
    venv, trainer = build_coadapt(sec, env_cfg, cfg.seed, human, predictor, motions, num_envs=n,
                                  critic_warmup_iterations=warmup, echo=echo)  # fmt: skip
    build_s = time.perf_counter() - t
    print(f"[coadapt] env and trainer built in {build_s:.0f} s", flush=True)
    meta = {"device": device_name(args.device), "code_commit": code_commit(), "profile": profile, "num_envs": n}
    records: list[dict] = []
    for it in range(1, iterations + 1):
        trainer.learn(it)
        m = trainer.history[-1]
        records.append({"iteration": it, **iteration_summary(m), "exo_action_std": trainer.alg.actor.exo_std,
                        "critic_only": it <= warmup, **{t: m.get(f"reward/{t}") for t in TERMS},
                        "tracking_error_m": m.get("tracking_error_m"), "loss_surrogate": m.get("loss/surrogate"),
                        "replay_log_ratio": m.get("replay_log_ratio"), "kl": m.get("kl")})  # fmt: skip
        later = trainer.history[1:] or trainer.history
        timing = {
            **meta,
            "iteration_s": statistics.median(h["rollout_s"] + h["update_s"] for h in later),
            "first_iteration_s": trainer.history[0]["rollout_s"] + trainer.history[0]["update_s"],
            "rollout_s": statistics.median(h["rollout_s"] for h in later),
            "update_s": statistics.median(h["update_s"] for h in later),
            "steps_per_s": statistics.median(h["steps_per_s"] for h in later),
            "num_steps_per_env": sec.num_steps_per_env,
            "build_s": build_s,
            "iterations_timed": len(later),
        }
        (out / "coadapt.json").write_text(json.dumps([*({**meta, **r} for r in records), timing], indent=2))
    venv.close()
    if args.save_dir:
        from uniexo.coadapt.export import save_outputs

        save_outputs(args.save_dir, trainer, human, predictor, tau_max=sec.exo.tau_max)
    first, last = records[0], records[-1]
    print(f"[coadapt] eta+ {first['eta_plus']:.3f} (it 1) -> {last['eta_plus']:.3f} (it {last['iteration']}); "
          f"one iteration {timing['iteration_s']:.2f} s at {n} envs; {out / 'coadapt.json'}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
