"""Each stage's start line: what it will do, at what size, so a person watching `dvc repro` can follow it.

One function per stage, from the params the stage loads (only those: `stage_main` loads no other section),
e.g. `train_expert@walk: PPO from scratch on the walk training clips, 2 envs x 8 steps x 3 iterations,
actor 64-64 on cpu (smoke)`. Nothing here changes an output: the line only describes.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def _mlp(dims) -> str:
    return "-".join(str(d) for d in dims)


def _ppo(envs: int, section: Any, device: str) -> str:
    return (
        f"{envs} envs x {section.num_steps_per_env} steps x {section.iterations} iterations, "
        f"actor {_mlp(section.actor.hidden_dims)} on {device}"
    )


def _data(cfg: Any, item: str | None) -> str:
    d = cfg.data
    if d.source == "synthetic":
        counts = d.synthetic.clips_per_skill
        what = f"{sum(counts.values())} synthetic clips (" + ", ".join(f"{k} {n}" for k, n in counts.items()) + ")"
    else:
        what = f"the clips in {d.source} ({d.manifest})"
    return f"{what}, validated, split per skill (test {d.test_fraction:.0%}, validation {d.validation_fraction:.0%})"


def _retarget(cfg: Any, item: str | None) -> str:
    r = cfg.retarget
    return (
        f"every clip to MyoLeg references at {r.ik.fps:g} Hz (mink IK, {r.ik.iterations} iterations a frame, "
        f"{r.workers} workers)"
    )


def _stitch(cfg: Any, item: str | None) -> str:
    s = cfg.stitch
    return (
        f"{s.num_sequences} transition sequences of {s.clips_min}-{s.clips_max} training clips joined by a "
        f"{s.stand_seconds:g} s standing pose"
    )


def _train_expert(cfg: Any, item: str | None) -> str:
    return f"PPO from scratch on the {item} training clips, {_ppo(cfg.env.num_envs, cfg.train_expert, cfg.env.device)}"


def _dagger(cfg: Any, item: str | None) -> str:
    d, r = cfg.dagger, int(item or 0)
    acting = "the experts act" if r == 0 else "the student acts"
    return (
        f"DAgger round {r + 1} of {d.rounds}: {acting}, {d.envs_per_skill} envs per skill, the student "
        f"(latent {d.latent_dim}) trained {d.epochs_per_round} epochs on the aggregate set"
    )


def _finetune(cfg: Any, item: str | None) -> str:
    return (
        f"PPO from the best of {cfg.dagger.rounds} DAgger rounds, "
        f"{_ppo(cfg.env.num_envs, cfg.finetune, cfg.env.device)}"
    )


def _record_rollouts(cfg: Any, item: str | None) -> str:
    r = cfg.record_rollouts
    return (
        f"the fine-tuned policy, exo off, on every clip and sequence: {r.num_envs} envs, up to "
        f"{r.max_seconds:g} s each, hip kinematics and moments"
    )


def _train_predictor(cfg: Any, item: str | None) -> str:
    p = cfg.predictor
    dr = "with" if p.domain_randomization else "without"
    return (
        f"Stage-1 hip-moment MLP {_mlp(p.controller.hidden_dims)} on {p.controller.window_s * 1000:g} ms "
        f"windows, {p.epochs} epochs of {p.batch_size} {dr} input randomization on {p.device}"
    )


def _coadapt(cfg: Any, item: str | None) -> str:
    c = cfg.coadapt
    return f"Stage 2, human + exo multi-agent PPO, {_ppo(c.num_envs, c, cfg.env.device)}"


def _evaluate(cfg: Any, item: str | None) -> str:
    e = cfg.evaluate
    pushes = ", ".join(f"{i:g}" for i in e.push_impulses_ns)
    return (
        f"Tables II-III on the test clips: {e.num_envs} envs, {e.episodes_per_clip} episode(s) a clip, pushes "
        f"{pushes} N s, {e.heldout_sequences} sequences; figures, reports/index.html"
    )


def _export(cfg: Any, item: str | None) -> str:
    x = cfg.export
    registry = ", registered in MLflow" if x.register else ""
    return f"the {x.controller} controller as an ONNX bundle, parity on {x.parity_windows} windows{registry}"


def _deploy(cfg: Any, item: str | None) -> str:
    d = cfg.deploy
    where = f"flash {cfg.export.controller} bundle to {d.host}" if d.host else "flash plan only (no host: no network)"
    return f"pre-flash checks (hashes, ONNX self-test, {d.hil_seconds:g} s HIL replay); {where}"


PLANS: dict[str, Callable[[Any, str | None], str]] = {
    "data": _data,
    "retarget": _retarget,
    "stitch": _stitch,
    "train_expert": _train_expert,
    "dagger": _dagger,
    "finetune": _finetune,
    "record_rollouts": _record_rollouts,
    "train_predictor": _train_predictor,
    "coadapt": _coadapt,
    "evaluate": _evaluate,
    "export": _export,
    "deploy": _deploy,
}


def start_line(name: str, item: str | None, cfg: Any) -> str:
    """`<stage>: <what it will do, at what size> (<profile>)`; a stage without a plan says only its name."""
    stage = f"{name}@{item}" if item is not None else name
    plan = PLANS.get(name)
    return f"{stage}: {plan(cfg, item)} ({cfg.profile})" if plan else f"{stage}: starting ({cfg.profile})"
