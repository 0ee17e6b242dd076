"""reports/index.html: the pipeline's results on one self-contained page (figures embedded as base64).

Tables II and III are laid out as in the paper, each of our rows followed by the paper's row in grey
and labelled, then the robustness numbers, the gait statistics, every figure of the evaluation, the
resolved params, the git commit and the profile. Nothing on the page depends on the clock, so a
rerun with the same inputs writes the same bytes.
"""

from __future__ import annotations

import base64
import dataclasses
import html
import json
from collections.abc import Mapping
from pathlib import Path

from uniexo.eval import emg, paper
from uniexo.eval.human import STAGE_LABELS, STAGES
from uniexo.io import atomic_path
from uniexo.provenance import describe

SKILL_ROWS = ("walk", "turn", "backward", "run")
FIGURES = {  # file -> caption, in the paper's order; anything else in the folder follows
    "gait_cycle.png": "Gait cycle of the unified policy, averaged over cycles segmented at heel strike (forefoot "
    "contact for backward walking): hip, knee and ankle angles, policy (red) and reference (black dashed), stance "
    "shaded.",
    "muscle_activation.png": "Muscle activation during walking, normalised per muscle; green dashed: "
    f"{emg.source_note()}.",
    "push_robustness.png": "Upright rate under pelvis pushes for the three training stages (ours: lines; the "
    "paper's values at 0 and 40 N·s: open squares).",
    "latent_lda.png": "The skill latent of the unified policy projected by LDA, coloured by skill; one stitched "
    "sequence coloured by time.",
    "exo_cycle.png": "Exoskeleton torque (the delivered torque, after the 6 Hz low-pass; normalised to its peak) and "
    "power over the gait cycle, right leg, before (Stage 1) and after (Stage 2) co-adaptation; triangles mark the "
    "peaks, stance shaded.",
    "work_loops.png": "Work loops: exoskeleton torque against hip angle over the mean gait cycle.",
}
STYLE = """
body{font-family:system-ui,sans-serif;margin:24px auto;max-width:1200px;color:#222}
h1{margin-bottom:4px} .meta{color:#555;font-size:13px}
.banner{background:#fff3cd;border:1px solid #e0c36a;padding:8px 12px;margin:12px 0;font-size:14px}
table{border-collapse:collapse;margin:8px 0 20px;font-size:13px}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:right} th{background:#f2f2f2} td.l,th.l{text-align:left}
tr.paper td{color:#888;font-style:italic} tr.mean td{font-weight:bold}
figure{margin:16px 0} figure img,figure video{max-width:100%;border:1px solid #ddd}
figcaption{font-size:13px;color:#444}
pre{background:#f7f7f7;padding:10px;font-size:12px;overflow:auto;max-height:480px}
"""


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.1f}"


def _num(v, fmt: str = "{:.1f}") -> str:
    return "–" if v is None else fmt.format(v)


TABLE_II_RATES = ("track_rate", "track_full_rate", "upright_rate", "coverage")  # our columns before MPJPE


def table_ii(human: Mapping) -> str:
    """Table II: per skill our row and the paper's (Track., Upright, Cov. in %, MPJPE in mm) for the three stages,
    with our stricter "Track. (full clip)" beside the paper's Track. (the paper has no such column: "–")."""
    head = "".join(f'<th colspan="5">{STAGE_LABELS[s]}</th>' for s in STAGES)
    sub = "<th>Track.</th><th>Track. (full clip)</th><th>Upright</th><th>Cov.</th><th>MPJPE</th>" * len(STAGES)
    rows = []
    for skill in (*SKILL_ROWS, "mean"):
        ours, theirs = [], []
        for stage in STAGES:
            r = human.get(stage, {}).get(skill)
            ours += [_pct(r and r.get(k)) for k in TABLE_II_RATES] if r else ["–"] * len(TABLE_II_RATES)
            ours.append(_num(r.get("mpjpe_mm")) if r else "–")
            track, upright, cov, mpjpe = paper.TABLE_II[stage][skill]
            theirs += [f"{v:.1f}" if v is not None else "–" for v in (track, None, upright, cov, mpjpe)]
        name = "Mean" if skill == "mean" else skill.capitalize()
        cls = ' class="mean"' if skill == "mean" else ""
        rows.append(f'<tr{cls}><td class="l">{name} (ours)</td>' + "".join(f"<td>{v}</td>" for v in ours) + "</tr>")
        rows.append(f'<tr class="paper"><td class="l">{name} (paper)</td>' + "".join(f"<td>{v}</td>" for v in theirs))
    return (
        f'<table><tr><th class="l" rowspan="2">Skill</th>{head}</tr><tr>{sub}</tr>{"".join(rows)}</table>'
        "<p class=meta>Track., Upright and Cov. in %, MPJPE in mm. Track. (the paper's): the world-frame error of "
        "the seven tracked bodies stays below 0.5 m on every frame the episode ran; an episode the 0.3 m deviation "
        "termination ended early counts if it stayed below. Track. (full clip), ours only: Track. and the episode "
        "ran to the clip's end (no deviation termination). Upright: no deviation termination and the pelvis above "
        "0.80 m throughout. Cov.: fraction of the clip completed before the world error exceeds 0.3 m. MPJPE: "
        "after pelvis alignment, averaged over the six non-pelvis bodies (the pelvis's is zero by construction). "
        "Distilled: DAgger round "
        f"{human.get('distilled_round', '?')} (the one fine-tuning started from).</p>"
    )


def world_errors(human: Mapping) -> str:
    """The pelvis-aligned against the world-frame error (mm) the paper discusses, per stage and skill."""
    head = "".join(f'<th colspan="2">{STAGE_LABELS[s]}</th>' for s in STAGES)
    sub = "<th>pelvis-aligned</th><th>world</th>" * len(STAGES)
    rows = []
    for skill in (*SKILL_ROWS, "mean"):
        cells = []
        for stage in STAGES:
            r = human.get(stage, {}).get(skill) or {}
            cells += [_num(r.get("mpjpe_mm")), _num(r.get("world_error_mm"))]
        rows.append(f'<tr><td class="l">{skill}</td>' + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return f'<table><tr><th class="l" rowspan="2">Skill</th>{head}</tr><tr>{sub}</tr>{"".join(rows)}</table>'


def table_iii(exo: Mapping | None) -> str:
    """Table III: P+/P- (W) of the right leg and eta+ (%) for Stage 1 and Stage 2, ours and the paper's."""
    if not exo:
        return (
            "<p><b>Not in this run:</b> the exoskeleton controller stages (train_predictor, coadapt) have "
            "not produced checkpoints, so Table III has no numbers of ours yet. The paper's values:</p>"
            + _table_iii_rows({})
        )
    return _table_iii_rows(exo)


def _table_iii_rows(exo: Mapping) -> str:
    head = "<tr><th class=l>Skill</th><th>P+/P-, S1</th><th>P+/P-, S2</th><th>η+, S1</th><th>η+, S2</th></tr>"
    rows = []
    for skill in SKILL_ROWS:
        if exo:
            cells = []
            for key in ("stage1", "stage2"):
                m = exo.get(key, {}).get(skill)
                cells.append(f"{_num(m['p_plus_w'])}/{_num(m['p_minus_w'])}" if m else "–")
            for key in ("stage1", "stage2"):
                m = exo.get(key, {}).get(skill)
                cells.append(_pct(m["eta_plus"]) if m else "–")
            rows.append(f"<tr><td class=l>{skill} (ours)</td>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        p = paper.TABLE_III[skill]
        cells = [
            f"{p['stage1'][0]}/{p['stage1'][1]}",
            f"{p['stage2'][0]}/{p['stage2'][1]}",
            p["stage1"][2],
            p["stage2"][2],
        ]
        rows.append(f'<tr class="paper"><td class=l>{skill} (paper)</td>' + "".join(f"<td>{c}</td>" for c in cells))
    note = (
        "<p class=meta>S1/S2: Stage 1 (predictor) / Stage 2 (co-adapted). P+/P- (W): mean positive/negative "
        "power of the right leg; η+ (%): positive-work fraction over both legs, W = τ ω Δt. τ is the delivered "
        "torque τ_cmd: the command τ_exo = 15 N·m clip(M, -1, 1) after its 6 Hz low-pass (Eq. 8), the torque that "
        "reaches the hip and that the device logs. On the unified policy's push-free test-clip episodes.</p>"
    )
    return f"<table>{head}{''.join(rows)}</table>{note}"


def robustness(rob: Mapping) -> str:
    stitched = rob.get("stitched", {})
    push = rob.get("push_upright_rate", {})
    levels = sorted({float(k) for c in [*push.values(), *paper.PUSH_UPRIGHT.values()] for k in c})
    head = "<tr><th class=l>Stage</th>" + "".join(f"<th>{p:g} N·s</th>" for p in levels) + "</tr>"
    rows = []
    for stage in STAGES:
        if stage in push:
            cells = [_pct(push[stage].get(f"{p:g}")) for p in levels]
            rows.append(f"<tr><td class=l>{STAGE_LABELS[stage]} (ours)</td>" + "".join(f"<td>{c}</td>" for c in cells))
        pts = paper.PUSH_UPRIGHT[stage]
        cells = [f"{pts[f'{p:g}']:.1f}" if f"{p:g}" in pts else "" for p in levels]
        rows.append(
            f'<tr class="paper"><td class=l>{STAGE_LABELS[stage]} (paper)</td>'
            + "".join(f"<td>{c}</td>" for c in cells)
        )
    return (
        f"<p>Stitched multi-skill sequences, unified policy: no fall in <b>{_pct(stitched.get('no_fall_rate'))} %"
        f"</b> of {stitched.get('episodes', 0)} episodes (paper: {paper.NO_FALL_STITCHED} %); track "
        f"{_pct(stitched.get('track_rate'))} %, coverage {_pct(stitched.get('coverage'))} %.</p>"
        f"<p>Upright rate (%) under pelvis pushes:</p><table>{head}{''.join(rows)}</table>"
    )


def gait_table(gait: Mapping) -> str:
    head = (
        "<tr><th class=l>Skill</th><th>cycles (policy)</th><th>cycles (reference)</th><th>stance, policy</th>"
        "<th>stance, reference</th><th>stance (paper)</th></tr>"
    )
    rows = []
    for skill, g in gait.items():
        ref_paper = paper.STANCE_FRACTION.get(skill)
        cells = [
            g.get("cycles_policy", 0),
            g.get("cycles_reference", 0),
            _pct(g.get("stance_policy")),
            _pct(g.get("stance_reference")),
            _pct(ref_paper),
        ]
        rows.append(f"<tr><td class=l>{skill}</td>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return f"<table>{head}{''.join(rows)}</table><p class=meta>Stance in % of the right-foot gait cycle.</p>"


def _data_uri(path: Path) -> str:
    mime = {".png": "image/png", ".gif": "image/gif", ".mp4": "video/mp4"}[path.suffix]
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode()


def figures_html(folder: Path, render_note: str) -> str:
    files = sorted(p for p in Path(folder).iterdir() if p.suffix in (".png", ".gif", ".mp4"))
    order = {name: i for i, name in enumerate(FIGURES)}
    files.sort(key=lambda p: (order.get(p.name, len(order)), p.name))
    out = []
    for p in files:
        caption = FIGURES.get(p.name)
        if caption is None and p.name.startswith("keyframes_"):
            caption = (
                f"Rendered key frames of the unified policy on a {p.stem.split('_', 1)[1]} test clip: policy "
                "(top) beside its reference pose (bottom)."
            )
        elif caption is None:
            caption = f"The unified policy beside its reference ({p.name})."
        body = (
            f'<video controls loop muted src="{_data_uri(p)}"></video>'
            if p.suffix == ".mp4"
            else f'<img alt="{html.escape(p.name)}" src="{_data_uri(p)}">'
        )
        out.append(
            f"<figure>{body}<figcaption><b>{html.escape(p.name)}</b>: {html.escape(caption)}</figcaption></figure>"
        )
    if render_note:
        out.append(f"<p class=meta>Key frames rendered with: {html.escape(render_note)}</p>")
    return "".join(out)


def checkpoints_table(rows: list[Mapping] | None) -> str:
    """Which checkpoint acted as each policy, and the training behind it."""
    if not rows:
        return "<p class=meta>Not recorded.</p>"
    cols = [
        ("iteration", "PPO iterations"),
        ("total_steps", "env steps"),
        ("round", "DAgger round"),
        ("start_round", "from DAgger round"),
        ("expert_total_steps", "expert's env steps"),
        ("epochs", "epochs"),
    ]
    cols = [(k, label) for k, label in cols if any(k in r for r in rows)]
    head = "<tr><th>policy</th><th>checkpoint</th>" + "".join(f"<th>{label}</th>" for _, label in cols) + "</tr>"
    body = "".join(
        f"<tr><td>{html.escape(str(r['policy']))}</td><td><code>{html.escape(str(r['file']))}</code></td>"
        + "".join(f"<td>{r[k]:,}</td>" if k in r else "<td>-</td>" for k, _ in cols)
        + "</tr>"
        for r in rows
    )
    return f"<table>{head}{body}</table>"


def build_report(
    cfg,
    metrics: Mapping,
    figures_dir: Path,
    render_note: str = "",
    commit: str = "unknown",
    checkpoints: list[Mapping] | None = None,
    device: str | None = None,
    params: Mapping | None = None,
) -> str:
    """The page as a string (see the module docstring); `params`: the resolved params shown (None: `cfg`'s)."""
    profile = cfg.profile
    banner = (
        f'<div class="banner">Profile <b>{profile}</b>: '
        + (
            "tiny training sizes for a CPU run in minutes; "
            "the numbers test the pipeline, not the method, and are not comparable to the paper's."
            if profile == "smoke"
            else "smaller networks and far fewer steps than the paper's, for one GPU in about "
            "two hours (params.yaml says how far each value is from the paper's)."
            if profile == "fast"
            else "the paper's sizes."
        )
        + "</div>"
    )
    shown = dataclasses.asdict(cfg) if params is None else params
    params = json.dumps(shown, indent=2, sort_keys=True, default=str)
    sections = [
        ("Table II: policy performance across the three training stages", table_ii(metrics.get("human", {}))),
        ("Tracking error: pelvis-aligned against world frame (mm)", world_errors(metrics.get("human", {}))),
        ("Robustness", robustness(metrics.get("robustness", {}))),
        ("Table III: exoskeleton controller before and after co-adaptation", table_iii(metrics.get("exo"))),
        ("Gait-cycle statistics", gait_table(metrics.get("gait", {}))),
        ("Figures", figures_html(figures_dir, render_note)),
        ("Checkpoints evaluated", checkpoints_table(checkpoints)),
        ("Params (resolved for this profile)", f"<pre>{html.escape(params)}</pre>"),
    ]
    body = "".join(f"<h2>{html.escape(t)}</h2>{c}" for t, c in sections)
    return (
        f"<!DOCTYPE html><html lang=en><head><meta charset=utf-8><title>uniexo pipeline report ({profile})</title>"
        f"<style>{STYLE}</style></head><body><h1>uniexo pipeline report</h1>"
        f"<p class=meta>profile <b>{profile}</b> · git commit <code>{html.escape(commit)}</code> · seed "
        f"{cfg.seed}"
        + (f" · device <b>{html.escape(device)}</b>" if device else "")
        + f"</p>{banner}{body}</body></html>\n"
    )


def write_report(
    path: Path,
    cfg,
    metrics: Mapping,
    figures_dir: Path,
    render_note: str = "",
    checkpoints: list[Mapping] | None = None,
    device: str | None = None,
    params: Mapping | None = None,
) -> Path:
    text = build_report(
        cfg, metrics, figures_dir, render_note, commit=describe(), checkpoints=checkpoints, device=device, params=params
    )
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)
