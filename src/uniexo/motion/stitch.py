"""Transition sequences: training clips chained through a standing pose (paper Sec. III-D).

Each sequence concatenates 2–4 clips sampled across skills. Every clip is rotated about the
vertical axis and translated in the ground plane so that its initial pelvis position and heading
coincide with the final ones of what precedes it; consecutive clips are joined by a standing
segment of `stand_seconds` that blends out of the previous clip (its pelvis velocity decaying to
zero) and into the next one (accelerating to that clip's initial velocity), so pelvis position,
velocity and the joint configuration are continuous at every junction.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
from scipy.spatial.transform import Rotation, Slerp

from uniexo.errors import InputError
from uniexo.model.myoleg import (
    FOOT_BODIES,
    JOINT_NAMES,
    TRACKED_BODIES,
    coupled_knee_values,
    knee_coupling_polynomials,
    myoleg_model,
)
from uniexo.motion.kinematics import (
    complete_motion,
    forward_kinematics,
    model_heading,
    rotation_to_wxyz,
    wxyz_to_rotation,
    yaw_rotation,
)
from uniexo.motion.schema import FPS, MotionClip
from uniexo.motion.skills import SKILLS

_J = {n: i for i, n in enumerate(JOINT_NAMES)}


@dataclass
class StandingPose:
    q: np.ndarray  # (28,)
    root_height: float
    # Orientation of the root relative to a frame facing +x (yaw removed), wxyz.
    root_tilt: np.ndarray


@dataclass
class Segment:
    """Where a piece of a sequence came from (one provenance row)."""

    sequence_id: str
    order: int
    kind: str  # "clip" or "stand"
    clip_id: str
    skill: str
    start_frame: int
    stop_frame: int
    yaw_offset_rad: float
    offset_x: float
    offset_y: float


def smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (s * (6 * s - 15) + 10)  # C2-continuous quintic


def enforce_knee_coupling(q: np.ndarray) -> np.ndarray:
    """Recompute the coupled knee coordinates from the knee flexion angles (model polynomials)."""
    q = np.array(q, copy=True)
    for coupled, (driver, coeffs) in knee_coupling_polynomials(myoleg_model()).items():
        if coupled in _J:
            q[..., _J[coupled]] = coupled_knee_values(q[..., _J[driver]], coeffs)
    return q


def standing_pose(clips: list[MotionClip]) -> StandingPose:
    """The standing pose: the median of `stand` frames if any, else MyoLeg's neutral pose on the ground."""
    stand_frames = [c for c in clips if np.any(c.skill == "stand")]
    if stand_frames:
        q = np.median(np.concatenate([c.q[c.skill == "stand"] for c in stand_frames]), axis=0)
        z = float(np.median(np.concatenate([c.root_pos[c.skill == "stand", 2] for c in stand_frames])))
        quats = np.concatenate([c.root_quat[c.skill == "stand"] for c in stand_frames])
        rot = wxyz_to_rotation(quats)
        tilt = (yaw_rotation(-model_heading(quats)) * rot).mean()
        return StandingPose(enforce_knee_coupling(q), z, rotation_to_wxyz(tilt))
    q = enforce_knee_coupling(np.zeros(len(JOINT_NAMES)))
    # Put the lowest foot body of the neutral pose at the clips' typical stance height.
    feet = [TRACKED_BODIES.index(b) for b in FOOT_BODIES]
    ground = (
        float(np.percentile(np.concatenate([c.body_pos[:, feet, 2].min(axis=1) for c in clips]), 5)) if clips else 0.0
    )
    tilt = rotation_to_wxyz(yaw_rotation(np.pi / 2))  # identity faces -y; this faces +x
    fk = forward_kinematics(np.array([[0.0, 0.0, 1.0]]), tilt[None], q[None])[0]
    z = 1.0 - fk[feet, 2].min() + ground
    return StandingPose(q, float(z), tilt)


def _transform(c: MotionClip, yaw: float, offset_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rot = yaw_rotation(yaw)
    pos = rot.apply(c.root_pos)
    pos[:, :2] += offset_xy
    quat = rotation_to_wxyz(rot * wxyz_to_rotation(c.root_quat))
    return pos, quat


def hermite(x0: np.ndarray, v0: np.ndarray, x1: np.ndarray, v1: np.ndarray, n: int, dt: float) -> np.ndarray:
    """`n + 1` samples of the cubic from (x0, v0) to (x1, v1) over n*dt: position and velocity continuous."""
    s = (np.arange(n + 1) / n)[:, None]
    duration = n * dt
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * x0 + h10 * duration * v0 + h01 * x1 + h11 * duration * v1


def _blend(pos0, vel0, quat0, q0, qd0, pos1_z, vel1, quat1, q1, qd1, n: int, dt: float):
    """`n + 1` frames from state 0 to state 1 (both included).

    Horizontal pelvis velocity blends from vel0 to vel1 (the end position follows from it, which is
    why the next clip is placed afterwards); height and joints follow cubic Hermite curves, so
    position and velocity are continuous at both ends.
    """
    s = smoothstep(np.arange(n + 1) / n)
    vel = (1 - s)[:, None] * vel0[:2] + s[:, None] * vel1[:2]
    xy = pos0[:2] + np.vstack([np.zeros(2), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)])
    z = hermite(np.array([pos0[2]]), np.array([vel0[2]]), np.array([pos1_z]), np.array([vel1[2]]), n, dt)[:, 0]
    slerp = Slerp([0.0, 1.0], Rotation.concatenate([wxyz_to_rotation(quat0), wxyz_to_rotation(quat1)]))
    quat = rotation_to_wxyz(slerp(s))
    q = enforce_knee_coupling(hermite(q0, qd0, q1, qd1, n, dt))
    return np.column_stack([xy, z]), quat, q


def build_sequence(
    sequence_id: str, members: list[MotionClip], stand: StandingPose, stand_seconds: float, blend_seconds: float
) -> tuple[MotionClip, list[Segment], dict]:
    """Chain `members` through standing segments; return the sequence, its provenance and junction stats."""
    dt = 1.0 / FPS
    nb = int(round(blend_seconds * FPS))
    total = int(round(stand_seconds * FPS))
    nh = total - 2 * nb
    if nb < 1 or nh < 0:
        raise InputError(
            "params.yaml",
            f"blend_seconds ({blend_seconds}) must be >= 0.01 s and at most half of stand_seconds ({stand_seconds})",
            field="stitch.blend_seconds",
        )
    roots, quats, qs, skills, segments, junctions = [], [], [], [], [], []
    first = members[0]
    roots.append(first.root_pos)
    quats.append(first.root_quat)
    qs.append(first.q)
    skills.append(first.skill)
    segments.append(
        Segment(sequence_id, 0, "clip", first.clip_id, str(first.skill[0]), 0, first.num_frames, 0.0, 0.0, 0.0)
    )
    frame = first.num_frames
    for order, nxt in enumerate(members[1:], start=1):
        pos_e, quat_e, q_e = roots[-1][-1], quats[-1][-1], qs[-1][-1]
        v_e = (roots[-1][-1] - roots[-1][-2]) / dt
        qd_e = (qs[-1][-1] - qs[-1][-2]) / dt
        heading = float(model_heading(quat_e[None])[0])
        stand_quat = rotation_to_wxyz(yaw_rotation(heading) * wxyz_to_rotation(stand.root_tilt))
        # Out of the previous clip into the standing pose (velocity decays to zero).
        zero = np.zeros(3)
        still = np.zeros_like(stand.q)
        p_out, r_out, q_out = _blend(
            pos_e, v_e, quat_e, q_e, qd_e, stand.root_height, zero, stand_quat, stand.q, still, nb, dt
        )
        hold_pos = np.repeat(p_out[-1:], nh, axis=0)
        # The next clip, rotated to continue the heading, then placed after the blend into it.
        yaw = heading - float(model_heading(nxt.root_quat[:1])[0])
        pos_n, quat_n = _transform(nxt, yaw, np.zeros(2))
        v_n = (pos_n[1] - pos_n[0]) / dt
        qd_n = (nxt.q[1] - nxt.q[0]) / dt
        p_in, r_in, q_in = _blend(
            p_out[-1], zero, stand_quat, stand.q, still, pos_n[0, 2], v_n, quat_n[0], nxt.q[0], qd_n, nb, dt
        )
        offset = p_in[-1, :2] - pos_n[0, :2]
        pos_n[:, :2] += offset
        conn_pos = np.vstack([p_out[1:], hold_pos, p_in[:-1]])
        conn_quat = np.vstack([r_out[1:], np.repeat(stand_quat[None], nh, axis=0), r_in[:-1]])
        conn_q = np.vstack([q_out[1:], np.repeat(stand.q[None], nh, axis=0), q_in[:-1]])
        segments.append(
            Segment(sequence_id, 2 * order - 1, "stand", "", "stand", frame, frame + len(conn_pos), 0.0, 0.0, 0.0)
        )
        frame += len(conn_pos)
        junctions.extend([frame - len(conn_pos), frame])
        segments.append(
            Segment(
                sequence_id,
                2 * order,
                "clip",
                nxt.clip_id,
                str(nxt.skill[0]),
                frame,
                frame + nxt.num_frames,
                yaw,
                float(offset[0]),
                float(offset[1]),
            )
        )
        frame += nxt.num_frames
        roots += [conn_pos, pos_n]
        quats += [conn_quat, quat_n]
        qs += [conn_q, nxt.q]
        skills += [np.full(len(conn_pos), "stand", dtype=object), nxt.skill]
    seq = complete_motion(sequence_id, np.concatenate(skills), np.vstack(roots), np.vstack(quats), np.vstack(qs))
    return seq, segments, junction_stats(seq, junctions)


def junction_stats(seq: MotionClip, junctions: list[int]) -> dict:
    """Pelvis discontinuity at each junction: deviation from a constant-velocity extrapolation (m)."""
    p = seq.body_pos[:, TRACKED_BODIES.index("pelvis")]
    jumps = [float(np.linalg.norm(p[j] - (2 * p[j - 1] - p[j - 2]))) for j in junctions if 2 <= j < len(p)]
    return {"max_junction_jump_m": max(jumps) if jumps else 0.0, "junctions": len(jumps)}


def sample_members(clips_by_skill: dict[str, list[MotionClip]], n: int, rng: np.random.Generator) -> list[MotionClip]:
    """`n` clips whose skills are drawn across the available skills, no skill twice in a row."""
    skills = [s for s in SKILLS if clips_by_skill.get(s)]
    if not skills:
        raise InputError("retarget train table", "no clips of any skill (walk/turn/backward/run) to stitch")
    chosen: list[str] = []
    for _ in range(n):
        options = [s for s in skills if not chosen or s != chosen[-1]] or skills
        chosen.append(str(rng.choice(options)))
    return [clips_by_skill[s][int(rng.integers(len(clips_by_skill[s])))] for s in chosen]


def stitch_sequences(
    clips: list[MotionClip],
    num_sequences: int,
    clips_min: int,
    clips_max: int,
    stand_seconds: float,
    blend_seconds: float,
    seed: int,
    progress=None,
) -> tuple[list[MotionClip], list[Segment], dict]:
    """Build `num_sequences` transition sequences from training clips."""
    if not 2 <= clips_min <= clips_max:
        raise InputError(
            "params.yaml", f"need 2 <= clips_min <= clips_max, got {clips_min}, {clips_max}", field="stitch.clips_min"
        )
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("seed", f"{seed!r}; expected an integer >= 0 (numpy's seeds are non-negative)", field="seed")
    rng = np.random.default_rng(seed)
    by_skill: dict[str, list[MotionClip]] = {}
    for c in clips:
        by_skill.setdefault(str(c.skill[0]), []).append(c)
    stand = standing_pose(clips)
    sequences, provenance, worst = [], [], {"max_junction_jump_m": 0.0, "junctions": 0}
    for i in range(num_sequences):
        n = int(rng.integers(clips_min, clips_max + 1))
        seq, segs, stats = build_sequence(
            f"seq_{i:04d}", sample_members(by_skill, n, rng), stand, stand_seconds, blend_seconds
        )
        sequences.append(seq)
        provenance.extend(segs)
        worst["junctions"] += stats["junctions"]
        if stats["max_junction_jump_m"] >= worst["max_junction_jump_m"]:
            worst.update(max_junction_jump_m=stats["max_junction_jump_m"], worst_sequence=seq.clip_id)
        if progress is not None:
            progress(i + 1, num_sequences)
    return sequences, provenance, worst


def provenance_table(provenance: list[Segment]):
    """Sequence-to-clip provenance as an Arrow table (one row per segment)."""
    return pa.Table.from_pylist([dataclasses.asdict(p) for p in provenance])
