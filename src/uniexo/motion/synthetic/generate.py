"""Draw per-clip parameters from a SyntheticConfig and build the SourceClips."""

from __future__ import annotations

import numpy as np

from uniexo.motion.clip import SourceClip
from uniexo.motion.skills import ALL_LABELS, SKILL_ID
from uniexo.motion.synthetic.body import Body
from uniexo.motion.synthetic.config import SyntheticConfig
from uniexo.motion.synthetic.locomotion import GaitSpec, generate_gait
from uniexo.motion.synthetic.normative import RUN, WALK, run_step_frequency, walk_step_frequency
from uniexo.motion.synthetic.path import straight_path, turn_path
from uniexo.motion.synthetic.standing import StandSpec, generate_stand

GENERATOR_VERSION = 1
RUN_CONTACT_LENGTH_PER_HEIGHT = 0.50
# Walking stance shortens as speed rises (Perry & Burnfield 2010; Hebenstreit et al., Hum. Mov. Sci.
# 43:118, 2015): a linear approximation about the free speed at which `duty_factor` is given, in
# dynamically similar speed (scaled by sqrt(0.90 m / leg length), as `run_step_frequency`).
WALK_DUTY_PER_SPEED = -0.06  # fraction of the cycle per m/s
WALK_DUTY_REF_SPEED = 1.3  # m/s for a 0.90 m leg


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(lo_hi[0], lo_hi[1]))


def clip_rng(seed: int, skill: str, index: int) -> np.random.Generator:
    """Each clip's own stream, so clip `syn_walk_003` does not change when other counts change."""
    return np.random.default_rng([int(seed), SKILL_ID[skill], int(index), GENERATOR_VERSION])


def generate_clips(cfg: SyntheticConfig, seed: int) -> list[SourceClip]:
    """The synthetic motion set: clips of every skill in `cfg.clips_per_skill`, deterministic in `seed`."""
    cfg.validate()
    clips = []
    for skill in ALL_LABELS:
        for i in range(cfg.clips_per_skill.get(skill, 0)):
            clips.append(generate_clip(cfg, skill, i, seed))
    return clips


def generate_clip(cfg: SyntheticConfig, skill: str, index: int, seed: int) -> SourceClip:
    """One clip; its parameters are recorded in `meta`."""
    rng = clip_rng(seed, skill, index)
    body = Body(height=_u(rng, cfg.height), leg_scale=_u(rng, cfg.leg_scale))
    r = cfg.start_radius * np.sqrt(rng.uniform())
    a = rng.uniform(0, 2 * np.pi)
    start_xy = np.array([r * np.cos(a), r * np.sin(a)])
    heading = float(rng.uniform(-np.pi, np.pi))
    toe_out = np.deg2rad(_u(rng, cfg.toe_out_deg))
    meta: dict = {
        "generator": f"uniexo.motion.synthetic v{GENERATOR_VERSION}",
        "seed": int(seed),
        "height": body.height,
        "leg_scale": body.leg_scale,
    }
    if skill == "stand":
        duration = _u(rng, cfg.seconds_range(skill))
        spec = StandSpec(
            body,
            start_xy,
            heading,
            duration,
            cfg.fps,
            _u(rng, cfg.stance_width),
            toe_out,
            cfg.stand_sway * rng.uniform(0.6, 1.4),
            np.deg2rad(rng.uniform(2.0, 6.0)),
        )
        joints = generate_stand(spec, rng)
        meta.update(speed=0.0, heading_start_deg=float(np.rad2deg(heading)), stance_width=spec.stance_width)
    else:
        joints, extra = _locomotion(cfg, skill, rng, body, start_xy, heading, toe_out)
        meta.update(extra)
    meta = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in meta.items()}
    name = f"{skill}_{index:03d}"
    return SourceClip(
        clip_id=f"syn_{name}",
        skill=skill,
        fps=float(cfg.fps),
        source="synthetic",
        path=f"synthetic://{name}",
        joints=joints,
        meta=meta,
    )


def _locomotion(
    cfg: SyntheticConfig,
    skill: str,
    rng: np.random.Generator,
    body: Body,
    start_xy: np.ndarray,
    heading: float,
    toe_out: float,
):
    run = skill == "run"
    backward = skill == "backward"
    speed = _u(
        rng,
        {"walk": cfg.walk_speed, "turn": cfg.turn_speed, "backward": cfg.backward_speed, "run": cfg.run_speed}[skill],
    )
    if run:
        freq = run_step_frequency(speed, body.leg_length + body.ankle_height)
    else:
        freq = walk_step_frequency(speed, body.height, backward=backward)
    freq *= 1 + rng.uniform(-cfg.cadence_jitter, cfg.cadence_jitter)
    duty = cfg.duty_factor[skill] + rng.uniform(-cfg.duty_jitter, cfg.duty_jitter)
    if skill in ("walk", "turn"):
        similar = speed * np.sqrt(0.90 / (body.leg_length + body.ankle_height))
        duty += WALK_DUTY_PER_SPEED * (similar - WALK_DUTY_REF_SPEED)
    duty = min(duty, 0.49) if run else max(duty, 0.505)  # running keeps a flight phase, walking double support
    if run:
        # The ground contact length (speed x contact time) stays near one leg length, so at faster
        # running the stance fraction falls (Novacheck 1998: 39 % at 3.2 m/s).
        duty = min(duty, freq * RUN_CONTACT_LENGTH_PER_HEIGHT * body.height / (2 * speed))
    width = _u(rng, cfg.step_width) * (0.6 if run else 1.0)
    extra: dict = {"speed": speed, "step_frequency": freq, "cadence_spm": 60 * freq, "duty": duty, "step_width": width}
    duration = _u(rng, cfg.seconds_range(skill))
    margin = 4.0 * speed + 3.0
    if skill == "turn":
        angle = np.deg2rad(_u(rng, cfg.turn_angle_deg))
        sign = 1.0 if rng.uniform() < cfg.turn_left_fraction else -1.0
        lead_in_t, lead_out_t = rng.uniform(1.2, 2.0), rng.uniform(1.2, 2.0)
        radius = _u(rng, cfg.turn_radius)
        room = duration - lead_in_t - lead_out_t
        radius = min(radius, speed * room / angle) if room > 0 else cfg.turn_radius[0]
        radius = max(radius, cfg.turn_radius[0])
        duration = max(duration, lead_in_t + lead_out_t + radius * angle / speed)
        path = turn_path(start_xy, heading, lead_in_t * speed, radius, sign * angle, duration * speed, margin)
        extra.update(
            turn_angle_deg=float(np.rad2deg(sign * angle)),
            turn_radius=radius,
            direction="left" if sign > 0 else "right",
        )
    else:
        drift = np.deg2rad(rng.uniform(-cfg.path_drift_deg_per_m, cfg.path_drift_deg_per_m))
        path = straight_path(start_xy, heading, duration * speed, drift, margin)
        extra.update(path_curvature=float(drift))
    pattern = RUN if run else WALK
    spec = GaitSpec(
        body=body,
        pattern=pattern,
        path=path,
        speed=speed,
        step_frequency=freq,
        duty=duty,
        step_width=width,
        toe_out=toe_out,
        duration=duration,
        fps=cfg.fps,
        phase0=float(rng.uniform()),
        pelvis_tilt=np.deg2rad(rng.uniform(4.0, 8.0) if run else rng.uniform(1.0, 4.0)),
        trunk_lean=np.deg2rad(rng.uniform(7.0, 12.0) if run else rng.uniform(2.0, 5.0)),
        arm_swing=np.deg2rad((30.0 * (speed / 3.2) ** 0.5) if run else 16.0 * min(speed / 1.3, 1.4) ** 0.8)
        * rng.uniform(0.8, 1.2),
        arm_offset=np.deg2rad(8.0 if run else 3.0),
        elbow_mean=np.deg2rad(rng.uniform(75.0, 95.0) if run else rng.uniform(12.0, 25.0)),
        elbow_swing=np.deg2rad(15.0 if run else 8.0),
    )
    joints = generate_gait(spec)
    if backward:
        # Backward walking ~ forward walking reversed in time (Thorstensson 1986; Grasso et al. 1998):
        # the forward clip along the path, played backwards, faces the same way and moves backwards.
        joints = joints[::-1].copy()
    extra.update(heading_start_deg=float(np.rad2deg(heading)), duration=duration)
    return joints, extra
