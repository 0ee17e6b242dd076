"""Imitation-env throughput vs number of envs, against raw MuJoCo Warp stepping of the same model.

Policy steps/s of the full task (physics + observations + rewards + terminations + resets, random
muscle excitations) and, in the same process, raw `mujoco_warp.step` of the env's own compiled
model (put_model/put_data, a CUDA graph of `--raw-graph-steps` steps, random activations), printed
with their ratio. Target (issue 3): one H100 at 8192 envs >= 330,000 policy steps/s and >= 60 % of
the raw rate (in policy steps, i.e. raw physics steps/s / decimation).

  python benchmarks/env_throughput.py --device cuda:0 --nworld 1024 4096 8192 --out results.json
  python benchmarks/env_throughput.py --device cpu --nworld 2 4 --steps 5 --warmup 2   # smoke
  python benchmarks/env_throughput.py --device cpu --nworld 32 64 --engines warp mujoco --threads 1 2 --no-raw \
      --out benchmarks/results/env_throughput_cpu_engines.json   # the CPU engines and the C engine's threads

Also writes a per-component profile at the largest size (physics substeps, post-step refresh,
observations, rewards, terminations) and the peak constraint/contact counts against njmax/nconmax.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


from machine import code_commit, device_name, sync  # noqa: E402


def benchmark_clips():
    from uniexo.motion.synthetic.reference import synthetic_clip

    specs = [
        ("walk", 1.0, 0.9, 6.0),
        ("walk", 1.3, 1.0, 5.0),
        ("run", 2.2, 1.4, 4.0),
        ("turn", 0.6, 0.8, 5.0),
        ("backward", 0.5, 0.8, 4.0),
        ("stand", 0.0, 0.5, 3.0),
    ]
    return [
        synthetic_clip(f"bench_{i}_{s}", seconds=T, speed=v, cadence_hz=c, skill=s)
        for i, (s, v, c, T) in enumerate(specs)
    ]


def timed(fn, reps: int, device: str) -> float:
    sync(device)
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    sync(device)
    return (time.perf_counter() - t0) / reps


# Task switches compared by --variants (all but "default" undo a throughput change of the env).
VARIANTS = {
    "default": {},
    "mjlab-resets": {"sync_free_resets": False},  # mjlab's managers: 11 more device syncs per step
    "eager-refresh": {"defer_refresh": False},  # refresh launched at sim.forward(), before a sync
    "before-sync-work": {"sync_free_resets": False, "defer_refresh": False},  # the env as first measured
}


def task_config(
    n: int,
    device: str,
    refresh: str = "kinematic",
    integrator: str | None = None,
    variant: str = "default",
    engine: tuple[str, int | None] = ("mujoco", None),
):
    """The task's defaults, optionally with another integrator, a `VARIANTS` entry or CPU engine (name, threads)."""
    import dataclasses

    from uniexo.envs.imitation_env_cfg import ImitationTaskConfig

    task = ImitationTaskConfig(
        num_envs=n, device=device, refresh=refresh, cpu_engine=engine[0], cpu_threads=engine[1], **VARIANTS[variant]
    )
    if integrator is not None:
        task.model = dataclasses.replace(task.model, integrator=integrator)
    return task


def bench_env(
    n: int,
    device: str,
    clips,
    refresh: str,
    steps: int,
    warmup: int,
    profile: bool,
    integrator: str | None = None,
    torch_profile: Path | None = None,
    trace_syncs: int = 0,
    variant: str = "default",
    engine: tuple[str, int | None] = ("mujoco", None),
) -> dict:
    import torch

    from uniexo.envs.imitation_env_cfg import make_imitation_env
    from uniexo.envs.physics import ensure_fresh

    t0 = time.perf_counter()
    task = task_config(n, device, refresh, integrator, variant, engine)
    env = make_imitation_env(task, clips)
    c_engine = getattr(env.sim, "cpu_engine", None)
    env.reset()
    build_s = time.perf_counter() - t0
    gen = torch.Generator(device=device).manual_seed(0)
    actions = [torch.rand(n, 80, device=device, generator=gen) for _ in range(8)]
    resets = torch.zeros((), device=device)
    t0 = time.perf_counter()
    for i in range(warmup):
        env.step(actions[i % 8])
    sync(device)
    first_steps_s = time.perf_counter() - t0
    syncs = None
    if trace_syncs and device.startswith("cuda"):
        try:
            trace = sync_trace(env, trace_syncs)
            syncs = sum(c for c, _ in trace)
        except Exception as exc:  # diagnostics only: never lose the timing run to it
            print(f"sync trace failed: {exc!r}", flush=True)
            trace = []
        print(f"device syncs per env.step at {n} envs, variant {variant}: {syncs}", flush=True)
        for c, where in trace:
            print(f"  {c:5.1f}  {where}", flush=True)
    sync(device)
    t0 = time.perf_counter()
    for i in range(steps):
        _, _, term, trunc, _ = env.step(actions[i % 8])
        resets += (term | trunc).sum()
    sync(device)
    dt = time.perf_counter() - t0
    rec = {
        "nworld": n,
        "variant": variant,
        "engine": "mujoco-warp" if device.startswith("cuda") else ("c-mujoco" if c_engine else "warp-cpu"),
        "cpu_threads": c_engine.threads if c_engine else None,
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),  # PASSIVE: torch's idle workers leave the cores alone
        "diverged_worlds": c_engine.diverged if c_engine else None,
        "defer_refresh": task.defer_refresh,
        "sync_free_resets": task.sync_free_resets,
        "refresh": refresh,
        "device_syncs_per_step": syncs,
        "policy_steps_per_s": n * steps / dt,
        "step_ms": 1e3 * dt / steps,
        "timed_steps": steps,
        "resets_per_step": float(resets) / steps,
        "build_s": build_s,
        "warmup_s": first_steps_s,
        "decimation": env.cfg.decimation,
        "physics_dt": env.physics_dt,
        "integrator": int(env.sim.mj_model.opt.integrator),
        "solver_iterations": int(env.sim.mj_model.opt.iterations),
    }
    d = env.sim.wp_data
    rec["max_nefc"] = int(d.nefc.numpy().max())
    rec["njmax"] = int(d.njmax)
    rec["nacon"] = int(d.nacon.numpy()[0])
    rec["naconmax"] = int(d.naconmax)
    if profile:
        reps = max(3, steps // 4)
        om, rm, tm = env.observation_manager, env.reward_manager, env.termination_manager
        prof = {
            "physics_substeps_ms": 1e3
            * timed(lambda: [env.sim.step() for _ in range(env.cfg.decimation)], reps, device),
            "refresh_ms": 1e3 * timed(lambda: (env.sim.forward(), ensure_fresh(env.sim)), reps, device),
            "observations_ms": 1e3 * timed(lambda: (_bump(env), om.compute(update_history=True)), reps, device),
            "rewards_ms": 1e3 * timed(lambda: (_bump(env), rm.compute(dt=env.step_dt)), reps, device),
            "terminations_ms": 1e3 * timed(lambda: (_bump(env), tm.compute()), reps, device),
            "full_step_ms": rec["step_ms"],
        }
        rec["profile"] = prof
        if refresh == "kinematic":
            rec["refresh_parts_ms"] = refresh_parts(env, reps, device)
    if torch_profile is not None:
        from torch.profiler import ProfilerActivity
        from torch.profiler import profile as tprofile

        acts = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if device.startswith("cuda") else [])
        with tprofile(activities=acts) as prof_t:
            for i in range(20):
                env.step(actions[i % 8])
            sync(device)
        key = "self_cpu_time_total"
        torch_profile.write_text(
            prof_t.key_averages().table(sort_by=key, row_limit=45)
            + "\n\n"
            + prof_t.key_averages(group_by_stack_n=0).table(sort_by="cpu_time_total", row_limit=45)
        )
    env = None  # frees the device memory before the next size
    return rec


def sync_trace(env, steps: int) -> list[tuple[int, str]]:
    """Where env.step synchronises the device: torch's sync debug mode, attributed to the innermost
    mjlab/uniexo frame of each warning's stack."""
    import collections
    import traceback
    import warnings

    import torch

    n = env.num_envs
    counts: collections.Counter = collections.Counter()

    def show(message, category, filename, lineno, file=None, line=None):
        for fr in reversed(traceback.extract_stack()[:-1]):
            f = fr.filename
            if ("/mjlab/" in f or "/uniexo/" in f) and "warnings" not in f:
                counts[f"{f.split('site-packages/')[-1].split('/src/')[-1]}:{fr.lineno} {fr.line}"] += 1
                break

    old = warnings.showwarning
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = show
        torch.cuda.set_sync_debug_mode("warn")
        try:
            for _ in range(steps):
                env.step(torch.rand(n, 80, device=env.device))
        finally:
            torch.cuda.set_sync_debug_mode("default")
            warnings.showwarning = old
    return [(c / steps, k) for k, c in counts.most_common()]


def refresh_parts(env, reps: int, device: str) -> dict[str, float]:
    """Each stage of `kinematic_refresh`, launched eagerly (so including launch overhead)."""
    import warp as wp

    from uniexo.envs.physics import kinematic_refresh_stages

    m, d = env.sim.wp_model, env.sim.wp_data
    out = {}
    with wp.ScopedDevice(env.sim.wp_device):
        for name, fn in kinematic_refresh_stages():
            out[name] = 1e3 * timed(lambda fn=fn: fn(m, d), reps, device)
    return out


def _bump(env) -> None:
    """Invalidate the shared TrackingState cache so each timed call does the full work."""
    env.command_manager.get_term("motion").version += 1


def bench_raw(n: int, device: str, clips, graph_steps: int, reps: int, integrator: str | None = None) -> dict:
    """Raw MuJoCo Warp stepping of the env's compiled model from a reference pose."""
    import mujoco
    import mujoco_warp as mjwarp
    import warp as wp

    from uniexo.envs.imitation_env_cfg import make_imitation_env_cfg
    from uniexo.model.assembly import build_model_spec, mjlab_mujoco_kwargs
    from uniexo.model.myoleg import joint_qpos_indices

    task = task_config(n, device, integrator=integrator)
    make_imitation_env_cfg(task, clips)  # validates the task exactly as the env does
    mjm = build_model_spec(task.model).compile()
    from mjlab.sim import MujocoCfg

    MujocoCfg(**mjlab_mujoco_kwargs(task.model)).apply(mjm)  # what mjlab applies to the env's model
    mjd = mujoco.MjData(mjm)
    c = clips[0]
    mjd.qpos[0:3], mjd.qpos[3:7] = c.root_pos[0], c.root_quat[0]
    mjd.qpos[joint_qpos_indices(mjm)] = c.q[0]
    mujoco.mj_forward(mjm, mjd)
    with wp.ScopedDevice(device):
        m = mjwarp.put_model(mjm)
        d = mjwarp.put_data(mjm, mjd, nworld=n, nconmax=task.nconmax, njmax=task.njmax)
        rng = np.random.default_rng(0)
        d.ctrl = wp.array(rng.random((n, mjm.nu)).astype(np.float32), dtype=float)
        t0 = time.perf_counter()
        mjwarp.step(m, d)
        wp.synchronize()
        first_s = time.perf_counter() - t0
        if wp.get_device(device).is_cuda:
            with wp.ScopedCapture() as cap:
                for _ in range(graph_steps):
                    mjwarp.step(m, d)
            run = lambda: wp.capture_launch(cap.graph)  # noqa: E731
        else:
            run = lambda: [mjwarp.step(m, d) for _ in range(graph_steps)]  # noqa: E731
        run()
        wp.synchronize()
        t0 = time.perf_counter()
        for _ in range(reps):
            run()
        wp.synchronize()
        dt = time.perf_counter() - t0
        max_nefc = int(d.nefc.numpy().max())
    return {
        "raw_physics_steps_per_s": n * graph_steps * reps / dt,
        "raw_first_step_s": first_s,
        "raw_max_nefc": max_nefc,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--nworld", type=int, nargs="+", default=[1024, 4096, 8192])
    ap.add_argument("--steps", type=int, default=200, help="timed policy steps per size")
    ap.add_argument("--warmup", type=int, default=30)
    ap.add_argument("--refresh", nargs="+", default=["kinematic"], help="post-step refresh modes to time")
    ap.add_argument("--compare-full-at-largest", action="store_true", help="also time refresh=full at the largest size")
    ap.add_argument(
        "--variants",
        nargs="+",
        default=[],
        choices=sorted(set(VARIANTS) - {"default"}),
        help="also time these task variants (see VARIANTS) at the largest size",
    )
    ap.add_argument(
        "--alt-integrator",
        default=None,
        help="also time raw + env with this integrator (e.g. implicitfast) at the largest size",
    )
    ap.add_argument(
        "--torch-profile", type=Path, default=None, help="write a torch.profiler table of 20 steps at the largest size"
    )
    ap.add_argument("--trace-syncs", type=int, default=0, help="at the smallest size, list device syncs over N steps")
    ap.add_argument("--raw-graph-steps", type=int, default=30)
    ap.add_argument("--raw-reps", type=int, default=10)
    ap.add_argument("--no-raw", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="results JSON (list of records), rewritten after each size")
    ap.add_argument("--engines", nargs="+", default=["mujoco"], help="CPU engines to time: mujoco (C) and/or warp")
    ap.add_argument("--threads", type=int, nargs="+", default=[0], help="the C engine's threads (0: the cores)")
    args = ap.parse_args(argv)
    engines = [
        (e, t or None) for e in args.engines for t in (args.threads if e == "mujoco" else [0])
    ]  # on CUDA the engine is MuJoCo Warp whatever is named

    import torch

    torch.backends.cuda.matmul.allow_tf32 = True
    name = device_name(args.device)
    print(f"device: {name}  ({args.device}); torch {torch.__version__}", flush=True)
    clips = benchmark_clips()
    commit = code_commit()
    records: list[dict] = []
    largest = max(args.nworld)
    for n in sorted(args.nworld):
        raw = {} if args.no_raw else bench_raw(n, args.device, clips, args.raw_graph_steps, args.raw_reps)
        modes = list(args.refresh) + (
            ["full"] if args.compare_full_at_largest and n == largest and "full" not in args.refresh else []
        )
        variants = [(mode, None, raw, "default", eng) for mode in modes for eng in engines]
        if args.alt_integrator and n == largest:
            raw_e = (
                {}
                if args.no_raw
                else bench_raw(n, args.device, clips, args.raw_graph_steps, args.raw_reps, args.alt_integrator)
            )
            variants.append(("kinematic", args.alt_integrator, raw_e, "default", engines[0]))
        if n == largest:
            variants += [("kinematic", None, raw, v, engines[0]) for v in args.variants]
        for mode, integ, raw, variant, eng in variants:
            base = mode == "kinematic" and integ is None and eng == engines[0]
            tp = args.torch_profile if (n == largest and base and variant == "default") else None
            first_default = n == min(args.nworld) and base and variant == "default"
            ts = args.trace_syncs if (first_default or variant != "default") else 0
            rec = {
                "device": name,
                "code_commit": commit,
                **bench_env(
                    n,
                    args.device,
                    clips,
                    mode,
                    args.steps,
                    args.warmup,
                    profile=(n == largest and variant == "default" and integ is None),
                    integrator=integ,
                    torch_profile=tp,
                    trace_syncs=ts,
                    variant=variant,
                    engine=eng,
                ),
                **raw,
            }
            if raw:
                rec["raw_policy_steps_per_s"] = raw["raw_physics_steps_per_s"] / rec["decimation"]
                rec["ratio_to_raw"] = rec["policy_steps_per_s"] / rec["raw_policy_steps_per_s"]
            records.append(rec)
            print(json.dumps(rec), flush=True)
            if args.out:
                args.out.parent.mkdir(parents=True, exist_ok=True)
                args.out.write_text(json.dumps(records, indent=2) + "\n")
    print(f"\n{name}")
    print(
        f"{'nworld':>7} {'engine':>9} {'thr':>3} {'variant':>16} {'refresh':>9} {'integ':>5} {'policy steps/s':>15} "
        f"{'raw physics/s':>14} {'raw policy/s':>13} {'ratio':>6} {'resets/step':>11}"
    )
    for r in records:
        print(
            f"{r['nworld']:>7} {r['engine']:>9} {r['cpu_threads'] or '-':>3} {r['variant']:>16} {r['refresh']:>9} "
            f"{r['integrator']:>5} "
            f"{r['policy_steps_per_s']:>15,.0f} {r.get('raw_physics_steps_per_s', float('nan')):>14,.0f} "
            f"{r.get('raw_policy_steps_per_s', float('nan')):>13,.0f} {r.get('ratio_to_raw', float('nan')):>6.2f} "
            f"{r['resets_per_step']:>11.1f}"
        )
    for r in records:
        if "profile" in r:
            print(
                f"profile at {r['nworld']} envs, {r['engine']} x{r['cpu_threads'] or '-'}, refresh={r['refresh']}: "
                + ", ".join(f"{k} {v:.2f}" for k, v in r["profile"].items())
            )
        if "refresh_parts_ms" in r:
            print("  refresh parts (ms, eager): " + ", ".join(f"{k} {v:.2f}" for k, v in r["refresh_parts_ms"].items()))
        if r["max_nefc"] >= r["njmax"] or r["nacon"] >= r["naconmax"]:
            print(
                f"WARNING: constraint/contact capacity reached at {r['nworld']} envs: "
                f"nefc {r['max_nefc']}/{r['njmax']}, "
                f"nacon {r['nacon']}/{r['naconmax']}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
