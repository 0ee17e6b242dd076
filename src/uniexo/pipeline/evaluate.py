"""Stage `evaluate`: every table and figure of the paper's simulation results from the pipeline's checkpoints.

1. One batched rollout (`eval.human`) on the test clips of the four skills and the stitched sequences:
   the experts (each on its own skill), the distilled policy (the DAgger round fine-tuning started from)
   and the unified policy, push-free from frame 0 (Table II) and under pelvis pushes at every impulse.
2. From the unified policy's push-free episodes: gait cycles against the reference, muscle activation
   over the walking cycle, the LDA of its latent, rendered key frames and an animation.
3. Table III: the exoskeleton controllers of Stage 1 (`train_predictor`) and Stage 2 (`coadapt`) on the
   hip kinematics of the same episodes (`eval.exo`), with torque/power over the gait cycle and work loops.
4. Outputs: reports/metrics/*.json (DVC metrics), reports/plots/*.csv (DVC plots: the data behind every
   figure), reports/figures/evaluate/ (PNG, key frames, GIF/MP4), reports/index.html; the same numbers on
   the stage's MLflow run, tagged with the runs it evaluated.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uniexo import artifacts
from uniexo.config import resolved_params
from uniexo.envs.imitation_env_cfg import make_imitation_env
from uniexo.errors import InputError
from uniexo.eval import analysis, emg, exo, figures, keyframes, paper
from uniexo.eval.metrics import gait_cycles
from uniexo.io import atomic_path, write_json
from uniexo.motion.schema import FPS, read_motion
from uniexo.pipeline.context import StageContext
from uniexo.training.task import build_task

GAIT_FIGURE_SKILLS = ("walk", "run", "backward")  # paper Fig. "gait cycle" (a)
EVALUATED_STAGES = (*(f"train_expert@{s}" for s in artifacts.SKILLS), "finetune")


def clean(value):
    """NaN -> None through nested dicts/lists (JSON null: `dvc metrics show` prints '-')."""
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return None if not math.isfinite(float(value)) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def flat(prefix: str, value) -> dict[str, float]:
    """Nested numbers as MLflow metrics `prefix/a/b` (non-numbers and None dropped)."""
    if isinstance(value, dict):
        out: dict[str, float] = {}
        for k, v in value.items():
            out.update(flat(f"{prefix}/{k}" if prefix else str(k), v))
        return out
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        return {}
    return {prefix: float(value)}


def load_policies(device: str, skills=artifacts.SKILLS):
    """{route key: actor} of the experts of `skills` (those with test clips), the distilled student fine-tuning
    started from and the unified policy; that student's DAgger round; and what each actor was trained for
    (`checkpoint_row`, for the report)."""
    from uniexo.rl.checkpoint import load_actor  # slow import (torch)

    for path in [*(artifacts.expert_checkpoint(s) for s in skills), artifacts.finetune_checkpoint()]:
        if not Path(path).exists():
            raise InputError(path, "missing: run the training stages first (dvc repro)")
    paths = {f"experts/{s}": artifacts.expert_checkpoint(s) for s in skills}
    loaded = {k: load_actor(p, device) for k, p in paths.items()}
    unified, state = load_actor(artifacts.finetune_checkpoint(), device)
    r = state.get("start_round")
    if r is None:
        raise InputError(artifacts.finetune_checkpoint(), "no start_round: re-run finetune", field="start_round")
    paths["distilled"] = artifacts.dagger_round_dir(r) / "student.pt"
    loaded["distilled"] = load_actor(paths["distilled"], device)
    paths["unified"], loaded["unified"] = artifacts.finetune_checkpoint(), (unified, state)
    policies = {k: actor for k, (actor, _) in loaded.items()}
    rows = [checkpoint_row(k, paths[k], st) for k, (_, st) in loaded.items()]
    return policies, int(r), rows


def checkpoint_row(name: str, path, counters: dict) -> dict:
    """One report row: which file acted as `name` and the training behind it, from its checkpoint's counters (a
    policy checkpoint's top level, a controller's meta): PPO iterations and env steps of its own stage, a student's
    DAgger round, a controller's epochs."""
    row = {"policy": name, "file": str(path)}
    for key in ("iteration", "total_steps", "round", "start_round", "epochs", "expert_total_steps"):
        if isinstance(counters.get(key), (int, float)) and not isinstance(counters.get(key), bool):
            row[key] = int(counters[key])
    return row


def device_label(device: str) -> str:
    """The accelerator's name for the report (a CUDA device), or the device string."""
    if device.startswith("cuda"):
        import torch  # slow import

        return f"{device}: {torch.cuda.get_device_name(torch.device(device))}"
    return device


def _csv(path: Path, columns: dict[str, np.ndarray | list]) -> Path:
    import pandas as pd  # slow import

    pd.DataFrame(columns).to_csv(path, index=False, float_format="%.6g")
    return path


@dataclass
class Rollout:
    """The batched evaluation rollout: the test clips, every job and its episode, what acted as the distilled policy."""

    test: list  # MotionClip of the four skills (library indices); the sequence jobs index the held-out sequences
    skills: list[str]  # skills with test clips
    jobs: list
    results: list
    distilled_round: int
    muscle_names: list[str]  # the activation columns' muscles
    seconds: float
    checkpoints: list[dict]  # `checkpoint_row` of every acting policy

    def traced(self):
        return [(j, r) for j, r in zip(self.jobs, self.results) if j.traced]

    def episodes(self) -> list[dict]:
        """The unified policy's traced push-free episodes on the test clips: skill, clip and per-frame signals."""
        return [{"skill": j.skill, "clip": j.clip, **r.traces} for j, r in self.traced() if j.skill != "sequence"]


def heldout_sequences(ctx: StageContext, test: list) -> list:
    """Transition sequences stitched from the *test* clips (`evaluate.heldout_sequences` of them, the stitch stage's
    rules): the no-fall rate is measured on motion no training stage saw. Empty when there are fewer test clips than
    `stitch.clips_min` (or `heldout_sequences` is 0)."""
    from uniexo.motion.stitch import stitch_sequences  # slow import (scipy)

    n, clips_min, clips_max = ctx.section.heldout_sequences, ctx.cfg.stitch.clips_min, ctx.cfg.stitch.clips_max
    if len(test) < clips_min or n == 0:
        ctx.log(f"{len(test)} test clips: too few to stitch held-out sequences; no no-fall rate")
        return []
    seqs, _, worst = stitch_sequences(
        test,
        n,
        clips_min,
        min(clips_max, len(test)),
        ctx.cfg.stitch.stand_seconds,
        ctx.cfg.stitch.blend_seconds,
        ctx.cfg.seed + 7,
    )
    ctx.log(
        f"{len(seqs)} held-out sequences stitched from the test clips "
        f"(worst junction jump {1000 * worst['max_junction_jump_m']:.1f} mm)"
    )
    return seqs


def rollout(ctx: StageContext) -> Rollout:
    """Every stage, push level, test clip and stitched sequence in one batched rollout (`eval.human`)."""
    import torch  # slow import

    from uniexo.envs.state import TrackingState  # slow import (mjlab, torch)
    from uniexo.eval import human  # slow import (torch)

    t0 = time.perf_counter()
    sec, env_cfg = ctx.section, ctx.cfg.env
    test = [c for c in read_motion(artifacts.retarget_test()) if set(c.skill.tolist()) <= set(artifacts.SKILLS)]
    if not test:
        raise InputError(artifacts.retarget_test(), "no test clip of the four skills to evaluate on")
    sequences = heldout_sequences(ctx, test)
    library = test
    skill_clips = {s: [i for i, c in enumerate(test) if str(c.skill[0]) == s] for s in artifacts.SKILLS}
    skill_clips = {s: v for s, v in skill_clips.items() if v}
    policies, distilled_round, checkpoints = load_policies(env_cfg.device, list(skill_clips))
    jobs = human.make_jobs(
        skill_clips, [], distilled_round, sec.push_impulses_ns, sec.episodes_per_clip, sec.push_episodes_per_clip
    )
    episodes = library + sequences  # both envs' episodes fit the longest test clip or held-out sequence
    push = max(max(sec.push_impulses_ns), 1.0)
    task = build_task(env_cfg, episodes, ctx.cfg.seed, num_envs=min(sec.num_envs, len(jobs)), push_impulse_ns=push)
    ctx.log(
        f"{len(jobs)} episodes: {len(test)} test clips x 3 stages x {len(sec.push_impulses_ns)} push levels and "
        f"{len(sequences)} stitched sequences, {task.num_envs} envs on {env_cfg.device}; the distilled policy is "
        f"DAgger round {distilled_round}"
    )
    env = make_imitation_env(task, library)
    mj = env.sim.mj_model
    muscles = [mj.actuator(int(i)).name.split("/")[-1] for i in TrackingState.of(env).muscle_ids.tolist()]
    torch.manual_seed(ctx.cfg.seed)
    results = human.run_jobs(env, human.RoutedPolicy(policies), jobs, log=ctx.log)
    env.close()
    if sequences:  # falls are counted, not deviations: the sequences run without the 0.3 m termination
        seq_jobs = human.make_jobs({}, range(len(sequences)), None, [], 1, 1)
        seq_task = build_task(
            env_cfg,
            episodes,
            ctx.cfg.seed,
            num_envs=min(sec.num_envs, len(seq_jobs)),
            push_impulse_ns=push,
            termination_threshold_m=1e9,
        )
        seq_env = make_imitation_env(seq_task, sequences)
        results += human.run_jobs(seq_env, human.RoutedPolicy(policies), seq_jobs, log=ctx.log)
        seq_env.close()
        jobs += seq_jobs
    return Rollout(
        test, list(skill_clips), jobs, results, distilled_round, muscles, time.perf_counter() - t0, checkpoints
    )


def human_figures(sec, ev: Rollout, gait: dict, muscles: tuple, push: dict, lda, fig_dir: Path, plot_dir: Path) -> None:
    """The gait-cycle, muscle, push and latent figures (PNG) and the data behind each (CSV)."""
    from uniexo.eval import human  # slow import (torch)

    x = np.linspace(0, 100, 101)
    nan = np.full(101, np.nan)
    shown = {s: gait[s] for s in GAIT_FIGURE_SKILLS if s in gait}
    figures.plot_gait_cycles(shown, fig_dir / "gait_cycle.png")
    for skill, g in shown.items():
        cols = {"phase_pct": x}
        for who in ("policy", "reference"):
            for k, joint in enumerate(analysis.GAIT_JOINTS):
                cols[f"{joint}_{who}_deg"] = np.rad2deg(g[who][0][:, k]) if g[who] is not None else nan
        _csv(plot_dir / f"gait_cycle_{skill}.csv", cols)
    profiles, cycles, stance = muscles
    figures.plot_muscles(
        profiles, emg.EMG_PEAKS, stance, fig_dir / "muscle_activation.png", cycles, note=emg.source_note()
    )
    normalised = {g: p / max(float(p.max()), 1e-9) if p is not None else nan for g, p in profiles.items()}
    _csv(plot_dir / "muscle_activation_walk.csv", {"phase_pct": x, **normalised})
    figures.plot_push(push, paper.PUSH_UPRIGHT, fig_dir / "push_robustness.png", human.STAGE_LABELS)
    levels = [f"{float(p):g}" for p in sec.push_impulses_ns]
    curves = {stage: [100 * c.get(p, np.nan) for p in levels] for stage, c in push.items()}
    _csv(plot_dir / "push_robustness.csv", {"impulse_ns": [float(p) for p in levels], **curves})
    if lda is None:
        figures.plot_latent(np.zeros((0, 0)), [], None, fig_dir / "latent_lda.png")
        return
    points, labels, seq, accuracy = lda
    figures.plot_latent(points, labels, seq, fig_dir / "latent_lda.png", accuracy)
    _csv(
        plot_dir / "latent_lda.csv",
        {"skill": list(labels), **{f"ld{k + 1}": points[:, k] for k in range(points.shape[1])}},
    )


def run_evaluate(ctx: StageContext) -> None:
    from uniexo.eval import human  # slow import (torch)
    from uniexo.eval.report import write_report  # slow import (torch)
    from uniexo.policies.exo_controller import load_checkpoint  # slow import (torch)

    sec = ctx.section
    ev = rollout(ctx)
    jobs, results = ev.jobs, ev.results
    table = human.stage_table(jobs, results, ev.skills, sec.episodes_per_clip)
    push = human.push_curves(jobs, results, sec.push_impulses_ns, sec.push_episodes_per_clip)
    stitched = human.sequence_summary(jobs, results)
    episodes = ev.episodes()
    references = [{"skill": str(c.skill[0]), "q": c.q, "body_pos": c.body_pos} for c in ev.test]
    gait = analysis.gait_summary(episodes, references, ev.skills)
    muscles = analysis.muscle_profiles(episodes, ev.muscle_names)
    sequence = next((r.traces["latent"][1:] for j, r in ev.traced() if j.skill == "sequence"), None)
    latents = [e["latent"][1:] for e in episodes]  # frame 0's latent precedes the first step
    lda = analysis.latent_projection(latents, [e["skill"] for e in episodes], sequence, sec.lda_directions)
    exo_metrics, exo_figs = evaluate_exo(ctx, episodes)

    with atomic_path(artifacts.eval_figures_dir()) as fig_dir, atomic_path(artifacts.eval_plots_dir()) as plot_dir:
        fig_dir.mkdir()
        plot_dir.mkdir()
        human_figures(sec, ev, gait, muscles, push, lda, fig_dir, plot_dir)
        for draw in exo_figs.values():
            draw(fig_dir, plot_dir)
        _, render_note = render_motion(ctx, ev.test, ev.traced(), fig_dir)
        ctx.log(f"figures written; key frames: {render_note}")

    gait_rows = {s: {k: v for k, v in g.items() if k not in ("policy", "reference")} for s, g in gait.items()}
    if "walk" in gait_rows:
        gait_rows["walk"]["muscle_cycles"] = muscles[1]
    metrics = {
        "human": clean({**table, "distilled_round": ev.distilled_round}),
        "robustness": clean({"push_upright_rate": push, "stitched": stitched}),
        "gait": clean(gait_rows),
        "latent": clean(
            {
                "lda_accuracy": lda[3] if lda else None,
                "frames": sum(len(z) for z in latents),
                "directions": int(lda[0].shape[1]) if lda else 0,
            }
        ),
    }
    metrics["exo"] = clean(exo_metrics)
    for name, value in metrics.items():
        write_json(artifacts.eval_metrics(name), value)
    exo_rows = [
        checkpoint_row(f"exo/{k}", p, load_checkpoint(p).meta) for k, p in exo_checkpoints().items() if p.exists()
    ]
    html = write_report(
        artifacts.report_html(),
        ctx.cfg,
        metrics,
        artifacts.eval_figures_dir(),
        render_note,
        checkpoints=ev.checkpoints + exo_rows,
        device=device_label(ctx.cfg.env.device),
        params=resolved_params(),  # the whole file: the stage itself loads only the sections it reads
    )

    linked = ctx.run.link_runs([*EVALUATED_STAGES, f"dagger@{ev.distilled_round}", *exo_stages(exo_metrics)])
    ctx.run.log_metrics({k: v for name, value in metrics.items() for k, v in flat(name, value).items()})
    ctx.run.log_metrics({"rollout_s": ev.seconds, "episodes": len(jobs)})
    for p in sorted(artifacts.eval_figures_dir().iterdir()):
        ctx.run.log_artifact(p, "figures")
    ctx.run.log_artifact(html, "report")
    unified = table.get("unified", {}).get("mean", {})
    track, upright = (unified.get(k, math.nan) for k in ("track_rate", "upright_rate"))
    ctx.log(
        f"{len(jobs)} episodes in {ev.seconds:.1f} s; unified: track {track:.3f}, upright {upright:.3f}; "
        f"runs evaluated {sorted(linked)}; {html}"
    )


def exo_checkpoints() -> dict[str, Path]:
    """The controllers of Table III: Stage 1 (the predictor, `train_predictor`) and Stage 2 (`coadapt`)."""
    return {"stage1": artifacts.predictor_checkpoint(), "stage2": artifacts.coadapt_exo_checkpoint()}


def exo_stages(exo_metrics) -> list[str]:
    """The DVC stages whose checkpoints Table III evaluated."""
    return ["train_predictor", "coadapt"] if exo_metrics is not None else []


def evaluate_exo(ctx: StageContext, episodes: list[dict]):
    """Table III and its figures (torque/power over the gait cycle, work loops) on the episodes' hip kinematics."""
    return exo_tables_and_figures(exo_checkpoints(), episodes, ctx.log)


def exo_tables_and_figures(paths: dict[str, Path], episodes: list[dict], log=print):
    """(metrics {controller: {skill: P+/P-/eta+}}, {figure name: draw(fig_dir, plot_dir)}) for `paths`
    {"stage1"|"stage2": ExoController checkpoint}."""
    from uniexo.policies.exo_controller import load_checkpoint  # slow import (torch)

    controllers = {name: load_checkpoint(p) for name, p in paths.items()}
    metrics, traces = exo.evaluate_controllers(controllers, episodes, dt=1.0 / FPS)
    cycles = [gait_cycles(e["body_pos"], FPS)[0] for e in episodes]
    stance = {}
    for e in episodes:
        stance.setdefault(e["skill"], []).extend(gait_cycles(e["body_pos"], FPS)[2])
    profiles = {}
    for skill in dict.fromkeys(e["skill"] for e in episodes):
        mine = [i for i, e in enumerate(episodes) if e["skill"] == skill]
        profiles[skill] = {"stance": float(np.mean(stance[skill])) if stance.get(skill) else float("nan")}
        for name, ck in controllers.items():
            parts = [
                (traces[name][i]["tau"], traces[name][i]["angle"], traces[name][i]["vel"], cycles[i]) for i in mine
            ]
            profiles[skill][name] = exo.cycle_profiles(parts, ck.config.window_samples - 1)
    for name, per_skill in metrics.items():
        log(
            f"{name}: "
            + ", ".join(
                f"{s} P+ {m['p_plus_w']:.2f} W, P- {m['p_minus_w']:.2f} W, eta+ {m['eta_plus']:.3f}"
                for s, m in per_skill.items()
            )
        )
    x = np.linspace(0, 100, 101)

    def cycle_figure(fig_dir: Path, plot_dir: Path) -> None:
        shown = {s: profiles[s] for s in ("walk", "run") if s in profiles}
        figures.plot_exo_cycles(shown, fig_dir / "exo_cycle.png")
        for s, prof in shown.items():
            cols = {"phase_pct": x}
            for name in controllers:
                for key in ("torque", "power", "angle"):
                    cols[f"{key}_{name}"] = prof[name][key] if prof.get(name) else np.full(101, np.nan)
            _csv(plot_dir / f"exo_cycle_{s}.csv", cols)

    def loop_figure(fig_dir: Path, plot_dir: Path) -> None:
        loops = {
            name: {s: (p[name]["angle"], p[name]["torque"]) if p.get(name) else None for s, p in profiles.items()}
            for name in controllers
        }
        figures.plot_work_loops(loops, fig_dir / "work_loops.png")
        rows = {"controller": [], "skill": [], "phase_pct": [], "hip_angle_deg": [], "torque_nm": []}
        for name, per_skill in loops.items():
            for s, loop in per_skill.items():
                if loop is not None:
                    rows["controller"] += [name] * 101
                    rows["skill"] += [s] * 101
                    rows["phase_pct"] += list(x)
                    rows["hip_angle_deg"] += list(np.rad2deg(loop[0]))
                    rows["torque_nm"] += list(loop[1])
        _csv(plot_dir / "work_loops.csv", rows)

    return metrics, {"exo_cycle": cycle_figure, "work_loops": loop_figure}


def render_motion(ctx: StageContext, test, traced, fig_dir: Path) -> tuple[list[Path], str]:
    """Key frames of the unified policy on the first test clip of each skill beside its reference, and the walk
    clip animated; rendered in a child process (`eval.keyframes`). Returns (files, backend or why none)."""
    sec = ctx.section
    kf, animation = {}, None
    for j, r in traced:
        if j.skill == "sequence" or j.skill in kf:
            continue
        clip = test[j.clip]
        pose = r.traces["qpos"]
        ref = np.concatenate([clip.root_pos, clip.root_quat, clip.q], 1)[: len(pose)]
        idx = np.unique(np.linspace(0, len(pose) - 1, sec.keyframes_per_clip).round().astype(int))
        kf[j.skill] = {"policy": pose[idx], "reference": ref[idx], "times": idx / 100.0}
        if j.skill == "walk" and sec.animation_seconds > 0:
            step = 100 // keyframes.ANIMATION_FPS
            end = min(len(pose), int(round(sec.animation_seconds * 100)))
            animation = {"name": "walk", "policy": pose[:end:step], "reference": ref[:end:step]}
    with tempfile.TemporaryDirectory() as tmp:
        request = keyframes.write_request(Path(tmp) / "request.npz", kf, animation, sec.render_size)
        return keyframes.render_in_subprocess(request, fig_dir)
