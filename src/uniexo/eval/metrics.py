"""The metrics of the paper's Tables II-III as pure functions of plain arrays (paper Sec. "Results").

Each takes what one could measure on any simulator or recording, so its definition can be checked
against the paper without an env:

- Episode metrics (Table II): `episode_metrics` over the world positions of the seven tracked bodies
  (pelvis first), the pelvis height and whether the deviation termination fired.
  Track. (the paper's): the world-frame error averaged over the seven bodies stays below 0.5 m on every
  frame the episode ran; the 0.3 m pelvis-referenced deviation termination does not enter it (the paper's
  Table II has Track. above Upright, e.g. run experts 100.0 vs 93.8, which a Track. that excluded terminated
  episodes could not give); `track_full` is the stricter rate we report beside it: Track. and the episode
  ran to the clip's end (no deviation termination); Upright: no deviation termination and the pelvis above
  0.80 m throughout; Cov.: the fraction of the clip's frames done before that world error first exceeds
  0.3 m; MPJPE: the per-joint position error after pelvis alignment, |(p_i - p_1) - (p_ref_i - p_ref_1)|,
  averaged over the six non-pelvis bodies and the frames (the pelvis row is zero by construction after the
  alignment; averaging it in would scale every MPJPE by 6/7).
- Exoskeleton power (Table III): P+ / P- of one leg and eta+ = sum max(W_t, 0) / sum |W_t|,
  W_t = tau_t * omega_t * dt summed over both legs (paper Eq. "positive-work fraction"); tau is the delivered
  torque, the command after its 6 Hz low-pass (`uniexo.eval.exo` says why).
- Gait cycles (Fig. "gait cycle"): cycles segmented at each initial contact of the right foot
  (`uniexo.motion.gait_events`: the first foot joint down, so backward walking starts at forefoot
  contact), resampled to 101 points; stance fraction and joint-angle peaks.

Torch tensors work wherever the docstring says "array": the per-frame errors use only operators
both libraries share, so `eval.rollout` computes the same numbers on the device.
"""

from __future__ import annotations

import numpy as np

from uniexo.errors import InputError
from uniexo.model.myoleg import TRACKED_BODIES
from uniexo.motion.gait_events import foot_down, gait_events
from uniexo.motion.skeleton import NUM_SMPL_JOINTS, SMPL_INDEX

TRACK_THRESHOLD_M = 0.5  # paper, Table II note (Track.): global tracked-body error
COVERAGE_THRESHOLD_M = 0.3  # paper, Table II note (Cov.)
UPRIGHT_PELVIS_HEIGHT_M = 0.80  # paper, Table II note (Upright)
NUM_TRACKED = 7  # the tracked bodies of Sec. II-C, pelvis first
CYCLE_POINTS = 101  # 0..100 % of the gait cycle
STRIDE_S = (0.3, 2.5)  # a right-foot strike-to-strike interval outside this is not one stride (a stop, a miss)


# -- tracking errors ---------------------------------------------------------------------------


def _norm(x):
    """Euclidean norm over the last axis, for numpy arrays and torch tensors alike."""
    return (x * x).sum(-1) ** 0.5


def frame_errors(offsets):
    """(world, pelvis-aligned) tracked-body errors (m) of each frame from `offsets` = ref_pos - body_pos.

    `offsets`: (..., 7, 3), pelvis first. world = mean over the 7 bodies of |p_ref_i - p_i|; aligned = mean over
    the 6 non-pelvis bodies of the same after removing the pelvis offset (the pelvis's own is 0 by construction).
    Returns two arrays of shape (...).
    """
    aligned = offsets[..., 1:, :] - offsets[..., :1, :]
    return _norm(offsets).mean(-1), _norm(aligned).mean(-1)


def episode_metrics_from_errors(
    world_error: np.ndarray,
    aligned_error: np.ndarray,
    pelvis_height: np.ndarray,
    terminated: bool,
    clip_frames: int | None = None,
) -> dict[str, float | bool]:
    """Table II's metrics of one episode from its per-frame errors (m) and pelvis heights (m).

    The arrays hold the T frames the episode was observed on, from frame 0. `clip_frames` is the
    number of frames a complete episode is observed on (default T): coverage is the frames before the
    first world error above COVERAGE_THRESHOLD_M over it, so a terminated episode covers what it ran.
    """
    world = np.asarray(world_error, dtype=np.float64)
    aligned = np.asarray(aligned_error, dtype=np.float64)
    height = np.asarray(pelvis_height, dtype=np.float64)
    if world.ndim != 1 or world.shape != aligned.shape or world.shape != height.shape or len(world) == 0:
        shapes = f"{world.shape}, {aligned.shape}, {height.shape}"
        raise InputError("episode", f"per-frame arrays of one length >= 1 expected, got {shapes}")
    frames = len(world) if clip_frames is None else int(clip_frames)
    if frames < 1:
        raise InputError("episode", f"clip_frames must be >= 1, got {clip_frames}", field="clip_frames")
    over = np.flatnonzero(~(world <= COVERAGE_THRESHOLD_M))  # NaN (a diverged sim) counts as over
    covered = int(over[0]) if len(over) else len(world)
    finite = np.isfinite(world).all() and np.isfinite(aligned).all()
    return {
        "track": bool(finite and world.max() < TRACK_THRESHOLD_M),
        "track_full": bool(not terminated and finite and world.max() < TRACK_THRESHOLD_M),
        "upright": bool(not terminated and np.isfinite(height).all() and height.min() > UPRIGHT_PELVIS_HEIGHT_M),
        "coverage": min(covered / frames, 1.0),
        "mpjpe_mm": 1000.0 * float(aligned.mean()),
        "world_mpjpe_mm": 1000.0 * float(world.mean()),
        "max_world_error_m": float(world.max()),
        "min_pelvis_height_m": float(height.min()),
        "terminated": bool(terminated),
        "frames": len(world),
    }


def episode_metrics(
    body_pos: np.ndarray,
    ref_pos: np.ndarray,
    pelvis_height: np.ndarray,
    terminated: bool,
    clip_frames: int | None = None,
) -> dict[str, float | bool]:
    """Table II's metrics of one episode: `body_pos`, `ref_pos` (T, 7, 3) world positions of the tracked
    bodies (pelvis first), `pelvis_height` (T,), `terminated` the deviation termination fired.

    Returns track, track_full, upright (bools), coverage (in [0, 1]), mpjpe_mm (pelvis-aligned), world_mpjpe_mm,
    max_world_error_m, min_pelvis_height_m; see `episode_metrics_from_errors` for `clip_frames`.
    """
    body = np.asarray(body_pos, dtype=np.float64)
    ref = np.asarray(ref_pos, dtype=np.float64)
    if body.shape != ref.shape or body.ndim != 3 or body.shape[1:] != (NUM_TRACKED, 3):
        raise InputError("episode", f"body_pos and ref_pos must both be (T, 7, 3), got {body.shape} and {ref.shape}")
    world, aligned = frame_errors(ref - body)
    return episode_metrics_from_errors(world, aligned, pelvis_height, terminated, clip_frames)


def rate(flags) -> float:
    """Fraction of true values (NaN for none): Track., Upright and the no-fall rate are rates over episodes."""
    flags = list(flags)
    return float(np.mean(flags)) if flags else float("nan")


# -- exoskeleton power -------------------------------------------------------------------------


def exo_power_metrics(tau: np.ndarray, omega: np.ndarray, dt: float, leg: int = 1) -> dict[str, float]:
    """P+ / P- (W) of leg `leg` and eta+ over both legs, from torque (T, 2) N m and hip velocity (T, 2) rad/s.

    P+ = mean_t max(P_t, 0) and P- = mean_t max(-P_t, 0) with P_t = tau_t * omega_t of that leg (P- is
    positive: the mean power the device absorbs); eta+ = sum max(W_t, 0) / sum |W_t| with
    W_t = tau_t * omega_t * dt summed over both legs at each step (NaN when no work is done). Legs in
    (l, r) order, so the default leg 1 is the right leg of Table III.
    """
    tau = np.asarray(tau, dtype=np.float64)
    omega = np.asarray(omega, dtype=np.float64)
    if tau.shape != omega.shape or tau.ndim != 2 or tau.shape[1] != 2 or len(tau) == 0:
        raise InputError("exo power", f"tau and omega must both be (T, 2), got {tau.shape} and {omega.shape}")
    if not dt > 0:
        raise InputError("exo power", f"dt must be > 0, got {dt}", field="dt")
    power = tau * omega
    work = power.sum(1) * dt
    total = np.abs(work).sum()
    return {
        "p_plus_w": float(np.maximum(power[:, leg], 0.0).mean()),
        "p_minus_w": float(np.maximum(-power[:, leg], 0.0).mean()),
        "eta_plus": float(np.maximum(work, 0.0).sum() / total) if total > 0 else float("nan"),
    }


# -- gait cycles -------------------------------------------------------------------------------


def foot_joints(body_pos: np.ndarray) -> np.ndarray:
    """An SMPL-layout (T, 24, 3) array holding only the foot joints (talus as ankle, toes as foot) of
    tracked-body positions (T, 7, 3), the input `uniexo.motion.gait_events` reads."""
    body = np.asarray(body_pos, dtype=np.float64)
    joints = np.zeros((body.shape[0], NUM_SMPL_JOINTS, 3))
    for side, s in (("left", "l"), ("right", "r")):
        joints[:, SMPL_INDEX[f"{side}_ankle"]] = body[:, TRACKED_BODIES.index(f"talus_{s}")]
        joints[:, SMPL_INDEX[f"{side}_foot"]] = body[:, TRACKED_BODIES.index(f"toes_{s}")]
    return joints


def gait_cycles(body_pos: np.ndarray, fps: float) -> tuple[list[tuple[int, int]], np.ndarray, list[float]]:
    """Right-foot cycles of a motion: (start, end) frames of each stride, the right foot's contact mask (T,),
    and each stride's stance fraction (first frame of the stride up to the right foot's toe-off)."""
    joints = foot_joints(body_pos)
    if len(joints) < 3:
        return [], np.zeros(len(joints), bool), []
    events = gait_events(joints, fps)
    down = foot_down(joints, fps)["right"]
    strikes, offs = events["right"]["heel_strike"], events["right"]["toe_off"]
    cycles, stance = [], []
    for a, b in zip(strikes[:-1], strikes[1:]):
        if not STRIDE_S[0] * fps <= b - a <= STRIDE_S[1] * fps:
            continue
        cycles.append((int(a), int(b)))
        off = offs[(offs > a) & (offs < b)]
        if len(off) == 1:
            stance.append(float((off[0] - a) / (b - a)))
    return cycles, down, stance


def resample_cycle(x: np.ndarray, start: int, end: int, points: int = CYCLE_POINTS) -> np.ndarray:
    """Frames start..end (inclusive) of `x` (T, ...) resampled to `points` samples over 0..100 % of the cycle."""
    x = np.asarray(x, dtype=np.float64)
    seg = x[start : end + 1].reshape(end + 1 - start, -1)
    t = np.linspace(0.0, 1.0, len(seg))
    phase = np.linspace(0.0, 1.0, points)
    out = np.stack([np.interp(phase, t, seg[:, k]) for k in range(seg.shape[1])], axis=1)
    return out.reshape(points, *x.shape[1:])


def cycle_average(x: np.ndarray, cycles: list[tuple[int, int]], points: int = CYCLE_POINTS):
    """Mean and std over `cycles` of `x` (T, ...) resampled to the cycle; (None, None) for no cycle."""
    if not cycles:
        return None, None
    arr = np.stack([resample_cycle(x, a, b, points) for a, b in cycles])
    return arr.mean(0), arr.std(0)


def peak(profile: np.ndarray) -> tuple[float, float]:
    """(value, phase in % of the cycle) of a cycle profile's maximum."""
    profile = np.asarray(profile, dtype=np.float64)
    i = int(np.argmax(profile))
    return float(profile[i]), 100.0 * i / (len(profile) - 1)
