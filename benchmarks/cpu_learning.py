"""The CPU learnability ladder: the `train_expert` stage itself on rungs of increasing difficulty (issue 33).

Each rung is a set of `dvc exp run -S` settings (`RUNGS`) applied to a scratch checkout of this commit (a git
worktree under `--root`, with `../shared` beside it), where `dvc repro train_expert@walk` runs the data, retarget
and train_expert stages exactly as the pipeline does. `max_minutes` bounds each call: the stage saves its state and
stops (exit 3), and the next `run` resumes it (`train_expert.resume=true`), so a rung climbs in the background over
several calls. `collect` reads every rung's training history (the stage's own resumable state) and writes
`benchmarks/results/cpu_learning.json` and `.png`: steps, CPU-minutes, mean episode length, return, each reward
term, the termination share, held-out coverage (the stage's periodic check, `train_expert.eval_every`), the action
std, KL, learning rate, explained variance and the share of clamped excitations.

  python -m benchmarks.cpu_learning run stand --minutes 60        # background; resumable
  python -m benchmarks.cpu_learning run walk --minutes 120
  python -m benchmarks.cpu_learning collect

The same settings as plain DVC (what a lab would type): `dvc exp run -S 'train_expert.train_on=stand' ...`, the
lines `python -m benchmarks.cpu_learning show stand` prints.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
# Shared by both rungs: the C engine on one thread (the two rungs run side by side on the 2 cores), 64 envs,
# 64-64 networks (the CPU probe's, issue 33), 24 steps x 64 envs per iteration, 5 epochs of 4 mini-batches, and a
# fixed learning rate of 5e-4 (the probe's learner). The paper's schedule (5e-5 adapted to a KL of 0.01) sat at
# rsl_rl's 1e-5 floor for all of 540 iterations even with the normalisers deferred: at 1e-5 one update's mean KL
# over 80 excitations was 0.021-0.028, above the 0.02 at which the rate falls
# (benchmarks/results/cpu_learning_adaptive.json, docs/learning.md).
COMMON = [
    "profile=smoke",
    "env.device=cpu",
    "env.num_envs=64",
    "env.cpu_engine=mujoco",
    "env.cpu_threads=1",
    "train_expert.num_steps_per_env=24",
    "train_expert.iterations=1000000",
    "train_expert.save_interval=20",
    "train_expert.eval_every=50",
    "train_expert.actor.hidden_dims=[64,64]",
    "train_expert.critic.hidden_dims=[64,64]",
    "train_expert.ppo.num_learning_epochs=5",
    "train_expert.ppo.num_mini_batches=4",
    "train_expert.ppo.schedule=fixed",
    "train_expert.ppo.learning_rate=5.0e-4",
]
RUNGS: dict[str, dict] = {
    # 1. stand: synthetic standing clips of 12-20 s (episodes start at a random frame, so short clips would end
    #    them by time-out), trained on by the walk item (`train_on: stand`); a few clips of the other skills keep
    #    the data stage's split as it is
    "stand": {
        "settings": [
            "data.source=synthetic",
            "data.synthetic.clips_per_skill={walk: 1, turn: 1, backward: 1, run: 1, stand: 12}",
            "data.synthetic.clip_seconds_by_skill.stand=[12.0, 20.0]",
            "train_expert.train_on=stand",
        ],
        "target": "termination share <= 0.2 within 60 CPU-minutes",
    },
    # 2. walk: the real CMU walks (cmu_more: 6 training, 1 validation, 1 test), held-out coverage on the validation
    #    walk by the evaluation code
    "walk": {
        "settings": ["data.source=../shared/mocap/cmu_more"],
        "target": "held-out coverage >= 0.25 and mean episode length >= 3x the untrained one within 120 CPU-minutes",
    },
    # 2b. the walk rung with an entropy bonus: does keeping the std up (it fell 0.30 -> 0.15 on `walk` while three
    #     quarters of the episodes still ended by the termination) move the plateau? 0.002 x 80 excitations puts the
    #     pull on the log-std that rsl_rl's legged-robot default (0.01 x 12 joints) puts on it
    "walk_entropy": {
        "settings": ["data.source=../shared/mocap/cmu_more", "train_expert.ppo.entropy_coef=0.002"],
        "target": "as walk; compared with walk at the same CPU-minutes",
    },
}
STATE = "artifacts/training-state/train_expert-walk/last.pt"


def workspace(root: Path, rung: str) -> Path:
    """A scratch checkout of this commit for `rung` (made once), with `../shared` beside it."""
    path = root / rung
    if not path.exists():
        root.mkdir(parents=True, exist_ok=True)
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), "HEAD"], check=True)
    shared = root / "shared"
    if not shared.exists():
        shared.symlink_to(SHARED)
    return path


def settings(rung: str, minutes: float, resume: bool) -> list[str]:
    return [
        *COMMON,
        *RUNGS[rung]["settings"],
        f"train_expert.max_minutes={minutes:g}",
        f"train_expert.resume={str(resume).lower()}",
    ]


def run(rung: str, minutes: float, root: Path) -> int:
    """One call of the stage on the rung: resumes where the last call stopped."""
    ws = workspace(root, rung)
    resume = (ws / STATE).exists()
    if not resume:
        subprocess.run(["git", "checkout", "--", "params.yaml"], cwd=ws, check=True)
    bin_dir = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "MUJOCO_GL": "disable", "OMP_NUM_THREADS": "1"}
    env["PYTHONPATH"] = f"{ws / 'src'}"
    subprocess.run(
        [sys.executable, "benchmarks/gpu/set_params.py", *settings(rung, minutes, resume)], cwd=ws, check=True, env=env
    )
    t0 = time.time()
    rc = subprocess.run([str(bin_dir / "dvc"), "repro", "train_expert@walk"], cwd=ws, env=env).returncode
    print(f"[ladder] {rung}: dvc repro exited {rc} after {(time.time() - t0) / 60:.1f} min", flush=True)
    return rc


def history(ws: Path) -> list[dict]:
    import torch

    state = torch.load(ws / STATE, map_location="cpu", weights_only=True)
    return list(state["history"])


def collect(root: Path, out: Path) -> None:
    sys.path.insert(0, str(ROOT))
    from benchmarks.machine import code_commit, device_name

    records = {}
    for rung in RUNGS:
        ws = root / rung
        if not (ws / STATE).exists():
            continue
        hist = history(ws)
        cpu_s = 0.0
        curve = []
        for h in hist:
            cpu_s += h.get("rollout_s", 0.0) + h.get("update_s", 0.0)
            keep = {k: v for k, v in h.items() if isinstance(v, (int, float))}
            keep["cpu_minutes"] = cpu_s / 60.0
            curve.append(keep)
        ran_at = subprocess.run(["git", "-C", str(ws), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
        records[rung] = {
            "code_commit": ran_at.stdout.strip(),  # the scratch checkout's commit: the code the rung ran
            "engine": "C MuJoCo (env.cpu_engine: mujoco), one thread",
            "settings": [*COMMON, *RUNGS[rung]["settings"]],
            "target": RUNGS[rung]["target"],
            "iterations": len(hist),
            "curve": curve,
        }
    payload = {"device": device_name("cpu"), "collected_at": code_commit(), "rungs": records}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(payload, indent=1))
    plot(records, out.with_suffix(".png"), payload["device"])
    done = ", ".join(f"{k} {v['iterations']} iterations" for k, v in records.items())
    print(f"[ladder] {out}: {done}")


def _smooth(xs: list[float], k: int = 10) -> list[float]:
    out, window = [], []
    for x in xs:
        window = ([*window, x])[-k:]
        finite = [v for v in window if v == v]
        out.append(sum(finite) / len(finite) if finite else float("nan"))
    return out


def plot(records: dict, path: Path, device: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("mean_episode_length", "mean episode length (steps)"),
        ("termination_rate", "terminated share of episodes"),
        ("heldout/coverage", "held-out coverage"),
        ("mean_reward", "return (per episode)"),
        ("action_std", "action std"),
        ("excitation_below_0", "excitations clamped at 0"),
        ("learning_rate", "learning rate"),
        ("explained_variance", "explained variance"),
    ]
    fig, axes = plt.subplots(2, 4, figsize=(16, 6.5))
    for ax, (key, label) in zip(axes.flat, panels):
        for rung, rec in records.items():
            pts = [(c["cpu_minutes"], c[key]) for c in rec["curve"] if key in c and c[key] == c[key]]
            if not pts:
                continue
            ys = [p[1] for p in pts] if key.startswith("heldout") else _smooth([p[1] for p in pts])
            ax.plot([p[0] for p in pts], ys, marker="." if key.startswith("heldout") else None, label=rung)
        ax.set_xlabel("CPU-minutes (rollout + update)")
        ax.set_ylabel(label)
        if key == "learning_rate":
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes.flat[0].legend()
    fig.suptitle(
        f"CPU learnability ladder: the train_expert stage, C MuJoCo engine, one core per rung "
        f"({device.split(' (')[0]}, 2 cores); paper: 2.9-4.9e9 steps per expert",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("rung", choices=list(RUNGS))
    r.add_argument("--minutes", type=float, required=True)
    s = sub.add_parser("show")
    s.add_argument("rung", choices=list(RUNGS))
    c = sub.add_parser("collect")
    c.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/cpu_learning.json")
    for p in (r, c):
        p.add_argument("--root", type=Path, default=Path("/tmp/uniexo-ladder"))
    args = ap.parse_args()
    if args.cmd == "run":
        raise SystemExit(run(args.rung, args.minutes, args.root))
    if args.cmd == "show":
        print(
            "dvc exp run "
            + " ".join(f"-S '{x}'" for x in [*COMMON, *RUNGS[args.rung]["settings"]])
            + " train_expert@walk"
        )
    else:
        collect(args.root, args.out)


if __name__ == "__main__":
    main()
