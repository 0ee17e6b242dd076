"""PPO training throughput (policy steps/s including the update) of the expert, ours vs off-the-shelf rsl_rl.

For each env count: the imitation env on the walk clips, the paper's networks and PPO (8192 x 50
steps per iteration at the paper size, 10 epochs, 4 minibatches), timed over `--iterations`
iterations after `--warmup`. Variants, in the same process and on the same env:

- `ours`: `uniexo.rl.trainer.PpoTrainer` as the stage runs it (params `train_expert` of `--profile`: its
  precision, fused Adam, episode stats on device); `ours@fp32`, `ours@tf32`, `ours@bf16`: the same at another
  precision, so every record names what it timed;
- `rsl_rl`: rsl_rl's own `OnPolicyRunner.learn` as it comes (fp32, TF32 off), same model class, same env;
- `rsl_rl@tf32`: the same with TF32 matmuls on (the one line a user would add): the fair baseline for `ours`
  at TF32;
- `+compile` after an `ours` variant (`ours+compile`, `ours@bf16+compile`): the params' `compile` switched on
  (torch.compile of the layer stacks, `rl.trainer.compile_models`); its compile time falls in the warm-up.

`--profile-update FILE` also runs torch's profiler over one update of each `ours` variant at the first env count
and writes its operator table (device time first), so what the update spends its time on (matmuls, LayerNorm,
SiLU, Adam, copies) is on record beside the totals.

Each record also holds the update's FLOPs (forward + backward of actor and critic over every epoch's samples,
2 x in x out per linear layer and sample, backward = 2 x forward) and the card's dense peak at that precision,
so the update's achieved TFLOP/s stands beside its physical limit (`update_floor_s`: the FLOPs at the dense
peak). Targets (issue 28), one H100 at 8192 envs with the paper networks: >= 1.2e5 policy steps/s including the
update and >= 1.5x `rsl_rl@tf32` in the same run. Prints a table and writes records with device, num_envs,
variant, precision, policy_steps_per_s, rollout_s, update_s, update_tflops, peak_tflops, update_floor_s,
peak_gpu_mem_gib.

  python benchmarks/train_throughput.py --device cuda:0 --num-envs 2048 4096 8192 16384 --out results.json
  python benchmarks/train_throughput.py --device cpu --num-envs 4 --profile smoke --iterations 1   # CPU check
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from machine import code_commit, device_name, sync  # noqa: E402

from uniexo.config import load_config  # noqa: E402


def load_clips(motion: str | None, skill: str):
    if motion:
        from uniexo.motion.schema import read_motion

        clips = [c for c in read_motion(motion) if set(c.skill.tolist()) == {skill}]
        if clips:
            return clips
    from uniexo.motion.synthetic.reference import synthetic_clip

    return [synthetic_clip(f"walk_{i}", 4.0, speed=0.9 + 0.1 * i, skill="walk") for i in range(8)]


# dense tensor-core peaks (TFLOP/s) of the SXM cards by precision; fp32 = the CUDA cores (TF32 off)
HOPPER_PEAK = {"fp32": 67.0, "tf32": 494.7, "bf16": 989.4}
PEAK_TFLOPS = {"H100": HOPPER_PEAK, "H200": HOPPER_PEAK}  # the same chip; the H200 has more and faster memory


def update_flops(cfg, obs_dim: int, num_actions: int, samples: int) -> float:
    """FLOPs of one PPO update: every epoch passes every sample forward and backward through actor and critic."""

    def forward(dims: list[int]) -> float:
        return sum(2.0 * a * b for a, b in zip(dims[:-1], dims[1:]))

    actor = forward([obs_dim, *cfg.actor.hidden_dims, num_actions])
    critic = forward([obs_dim, *cfg.critic.hidden_dims, 1])
    return 3.0 * (actor + critic) * samples * cfg.ppo.num_learning_epochs


VARIANTS = [
    "ours",
    "ours@fp32",
    "ours@tf32",
    "ours@bf16",
    "ours+compile",
    "ours@tf32+compile",
    "ours@bf16+compile",
    "rsl_rl",
    "rsl_rl@tf32",
]


def variant_config(cfg, variant: str):
    """(config, precision) of a variant name: `ours` the params' precision, `<who>@<precision>` that one,
    `+compile` with the layer stacks compiled."""
    name, plus, _ = variant.partition("+compile")
    who, _, precision = name.partition("@")
    precision = precision or (cfg.precision if who == "ours" else "fp32")
    return dataclasses.replace(cfg, precision=precision, compile=bool(plus) or cfg.compile), precision


def peak_mem_gib(device: str) -> tuple[float, float]:
    import torch

    if not device.startswith("cuda"):
        return float("nan"), float("nan")
    free, total = torch.cuda.mem_get_info()
    return torch.cuda.max_memory_allocated() / 2**30, (total - free) / 2**30


def run_ours(venv, cfg, device, warmup, iterations, precision, profile_to: Path | None = None):
    import torch

    from uniexo.rl.trainer import PpoTrainer

    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()
    trainer = PpoTrainer(venv, copy.deepcopy(cfg), device, seed=0, name="ours", echo=lambda m: print("  " + m))
    trainer.learn(warmup + iterations)
    timed = trainer.history[warmup:]
    rollout = sum(h["rollout_s"] for h in timed) / len(timed)
    update = sum(h["update_s"] for h in timed) / len(timed)
    if profile_to is not None:
        profile_update(trainer, device, profile_to)
    return rollout, update


def profile_update(trainer, device: str, path: Path) -> None:
    """torch's profiler over one more update (on the last rollout): its operator table, device time first."""
    import torch
    from torch.profiler import ProfilerActivity, profile

    cuda = device.startswith("cuda")
    activities = [ProfilerActivity.CPU, *([ProfilerActivity.CUDA] if cuda else [])]
    with profile(activities=activities) as prof, trainer.autocast():
        trainer.alg.update()
        if cuda:
            torch.cuda.synchronize()
    key = "self_cuda_time_total" if cuda else "self_cpu_time_total"
    path.write_text(prof.key_averages().table(sort_by=key, row_limit=25))
    print(f"[bench] update profile -> {path}", flush=True)


def run_rsl_rl(venv, cfg, device, warmup, iterations, precision):
    """rsl_rl's OnPolicyRunner as it comes (fp32), or with TF32 matmuls on; its update timed by a wrapper (with a
    device sync)."""
    import torch
    from rsl_rl.runners import OnPolicyRunner

    from uniexo.rl.config import rsl_rl_train_cfg

    if precision not in ("fp32", "tf32"):
        raise SystemExit(f"rsl_rl runs in fp32 or with TF32 on, not {precision}")
    torch.backends.cuda.matmul.allow_tf32 = precision == "tf32"
    torch.backends.cudnn.allow_tf32 = precision == "tf32"
    if device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()
    train_cfg = rsl_rl_train_cfg(cfg, seed=0)
    train_cfg.update({"logger": "tensorboard", "upload_model": False})
    runner = OnPolicyRunner(venv, train_cfg, log_dir=None, device=device)
    update_times: list[float] = []
    update = runner.alg.update

    def timed_update():
        sync(device)
        t = time.perf_counter()
        out = update()
        sync(device)
        update_times.append(time.perf_counter() - t)
        return out

    runner.alg.update = timed_update
    runner.learn(warmup)
    sync(device)
    t0 = time.perf_counter()
    runner.learn(iterations)
    sync(device)
    per_it = (time.perf_counter() - t0) / iterations
    upd = sum(update_times[warmup:]) / iterations
    return per_it - upd, upd


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--num-envs", type=int, nargs="+", default=[2048, 4096, 8192, 16384])
    ap.add_argument(
        "--variants",
        nargs="+",
        default=["ours", "ours@bf16", "ours+compile", "rsl_rl", "rsl_rl@tf32"],
        choices=VARIANTS,
    )
    ap.add_argument("--profile", default="paper", choices=["smoke", "fast", "paper"], help="the params' sizes")
    ap.add_argument(
        "--baseline-envs", type=int, nargs="*", default=None, help="env counts that also time rsl_rl (default: all)"
    )
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--motion", default=None, help="a retargeted motion table (default: synthetic walks)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--profile-update", default=None, help="write each ours variant's update profile here (a prefix)")
    args = ap.parse_args()

    from uniexo.envs.metrics import tracking_metrics
    from uniexo.rl.vecenv import TrainingVecEnv
    from uniexo.training.task import build_env

    params = load_config(ROOT / "params.yaml", overrides={"profile": args.profile}, sections=["env", "train_expert"])
    cfg = params.train_expert
    env_cfg = dataclasses.replace(params.env, device=args.device, episode_length_s=20.0)
    clips = load_clips(args.motion, "walk")
    name, commit = device_name(args.device), code_commit()
    records = []
    for n in args.num_envs:
        t = time.perf_counter()
        env = build_env(env_cfg, clips, params.seed, num_envs=n)  # the stages' task builder, the params' env
        venv = TrainingVecEnv(env, metrics_fn=tracking_metrics)
        print(f"[bench] {n} envs built in {time.perf_counter() - t:.1f} s", flush=True)
        for variant in args.variants:
            if variant.startswith("rsl_rl") and args.baseline_envs is not None and n not in args.baseline_envs:
                continue
            vcfg, precision = variant_config(cfg, variant)
            if variant.startswith("ours"):
                profile_to = None
                if args.profile_update and n == args.num_envs[0]:
                    profile_to = Path(f"{args.profile_update}.{variant.replace('@', '_').replace('+', '_')}.txt")
                rollout, update = run_ours(venv, vcfg, args.device, args.warmup, args.iterations, precision, profile_to)
            else:
                rollout, update = run_rsl_rl(venv, vcfg, args.device, args.warmup, args.iterations, precision)
            steps = n * cfg.num_steps_per_env
            torch_peak, device_used = peak_mem_gib(args.device)
            obs_dim = sum(int(v.shape[-1]) for v in venv.get_observations().values())
            flops = update_flops(cfg, obs_dim, venv.num_actions, steps)
            card = next((k for k in PEAK_TFLOPS if k in name), None)
            rec = {
                "device": name,
                "code_commit": commit,
                "num_envs": n,
                "variant": variant,
                "precision": precision,
                # TF32 is a CUDA matmul mode: on a CPU a tf32 variant computes in fp32 (bf16 autocast works there)
                "precision_effective": "fp32"
                if precision == "tf32" and not args.device.startswith("cuda")
                else precision,
                "compiled": vcfg.compile,
                "profile": args.profile,
                "steps_per_iteration": steps,
                "policy_steps_per_s": steps / (rollout + update),
                "rollout_s": rollout,
                "update_s": update,
                "update_tflops": flops / update / 1e12,
                "peak_tflops": PEAK_TFLOPS[card][precision] if card else None,
                "update_floor_s": flops / (PEAK_TFLOPS[card][precision] * 1e12) if card else None,
                "peak_gpu_mem_gib": torch_peak,
                "device_mem_used_gib": device_used,
                "iterations_timed": args.iterations,
                "hidden_dims": list(cfg.actor.hidden_dims),
            }
            records.append(rec)
            print(
                f"[bench] {n} envs {variant}: {rec['policy_steps_per_s']:,.0f} steps/s (rollout {rollout:.2f} s, "
                f"update {update:.2f} s, torch peak {torch_peak:.1f} GiB)",
                flush=True,
            )
        venv.close()
        del env, venv
    print(f"\n{name} (code {commit})")
    print(
        f"{'envs':>6} {'variant':>18} {'steps/s':>10} {'rollout s':>10} {'update s':>9} {'floor s':>8} "
        f"{'upd TFLOP/s':>12} {'of peak':>8} {'peak GiB':>9}"
    )
    for r in records:
        share = f"{r['update_tflops'] / r['peak_tflops']:.0%}" if r["peak_tflops"] else "-"
        floor = f"{r['update_floor_s']:.2f}" if r["update_floor_s"] else "-"
        print(
            f"{r['num_envs']:>6} {r['variant']:>18} {r['policy_steps_per_s']:>10,.0f} {r['rollout_s']:>10.2f} "
            f"{r['update_s']:>9.2f} {floor:>8} {r['update_tflops']:>12.3f} {share:>8} {r['peak_gpu_mem_gib']:>9.1f}"
        )
    for n in args.num_envs:
        by = {r["variant"]: r for r in records if r["num_envs"] == n}
        for ours in [v for v in by if v.startswith("ours")]:
            for base in [v for v in by if v.startswith("rsl_rl")]:
                speedup = by[ours]["policy_steps_per_s"] / by[base]["policy_steps_per_s"]
                print(
                    f"{n} envs: {ours} ({by[ours]['precision_effective']}) / {base} "
                    f"({by[base]['precision_effective']}) = {speedup:.2f}x"
                )
    if args.out:
        Path(args.out).write_text(json.dumps(records, indent=2))


if __name__ == "__main__":
    main()
