"""Walking and running along a ground path: footstep plan first, then pelvis, swing feet and legs.

Construction (why it keeps the stance foot still):
1. Footsteps. Heel strikes alternate every half stride. Each footprint is placed on the path where
   the normative leg (Winter / Novacheck angles at initial contact) puts the ankle ahead of the
   hip, offset sideways by half the step width and turned by the toe-out angle.
2. Stance foot. A footprint never moves. The foot rolls over it in three rockers (Perry 2010):
   about the fixed heel point until foot flat, flat, then about the fixed toe joint; at the end
   of push-off the toes bend and the toe joint rolls up about the toe tip.
3. Pelvis. It moves along the path at the clip speed with the normative within-step speed change,
   sways towards the stance foot and rotates/tilts with the stride. Its height is solved so that
   each stance leg, bent at the normative stance knee angle, reaches its planted ankle; with both
   feet down the lower solution wins, in flight (running) a cubic bridges the two stances, and
   the result is low-passed to the first step harmonics, kept at or below the standing height
   and lowered wherever a leg could not reach its foot.
4. Swing foot. The normative hip/knee/ankle curves give the ankle path relative to the hip; a
   smooth correction (matching position and velocity at toe-off, position at heel strike) joins
   it to the actual lift-off and landing poses; the last ~80 ms descend monotonically onto the
   landing pose and touch down with an impact; a smooth lift keeps the minimum clearance.
5. Legs. Knees come from the two-link chain hip -> ankle, bending towards the foot's heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.signal import butter, sosfiltfilt

from uniexo.motion.synthetic.body import Body, UpperBodyMotion, assemble, leg_length_for_knee, rotation, solve_knee
from uniexo.motion.synthetic.normative import GaitPattern
from uniexo.motion.synthetic.path import Path2D

G = 9.81
VEL_BLEND_S = 0.10
LANDING_S = 0.08
TOE_TIP_ROLL = np.deg2rad(16.0)  # toe-joint roll about the tip before toe-off
TOE_TIP_START = 0.6  # ... over the last 40 % of the forefoot rocker


@dataclass(frozen=True)
class GaitSpec:
    """Everything one locomotion clip needs (SI units, radians)."""

    body: Body
    pattern: GaitPattern
    path: Path2D
    speed: float  # mean progression speed along the path, m/s
    step_frequency: float  # steps per second
    duty: float  # stance fraction of the gait cycle
    step_width: float  # lateral distance between the ankle joints, m
    toe_out: float
    duration: float  # s
    fps: float
    phase0: float  # gait phase of the right leg at t = 0, cycles
    pelvis_tilt: float
    trunk_lean: float
    arm_swing: float  # shoulder flexion amplitude
    arm_offset: float
    elbow_mean: float
    elbow_swing: float


def _minjerk(w: np.ndarray) -> np.ndarray:
    return w * w * w * (10 - 15 * w + 6 * w * w)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _fill_gaps(z: np.ndarray) -> np.ndarray:
    """Bridge NaN runs with a cubic matching value and slope on both sides (flight phases)."""
    z = z.copy()
    bad = np.isnan(z)
    if not bad.any():
        return z
    good = np.flatnonzero(~bad)
    edges = np.flatnonzero(np.diff(bad.astype(int)))
    starts = [0] if bad[0] else []
    starts += [e + 1 for e in edges if bad[e + 1]]
    for a in starts:
        b = a
        while b < len(z) and bad[b]:
            b += 1
        if a == 0 or b >= len(z):  # run at an end of the grid: hold the nearest value
            z[a:b] = z[good[np.argmin(np.abs(good - (a if a > 0 else b)))]]
            continue
        p0, p1 = z[a - 1], z[b]
        m0 = z[a - 1] - z[a - 2] if a >= 2 and not bad[a - 2] else 0.0
        m1 = z[b + 1] - z[b] if b + 1 < len(z) and not bad[b + 1] else 0.0
        n = b - a + 1
        x = np.arange(1, n) / n
        m0, m1 = m0 * n, m1 * n
        h00, h10, h01, h11 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
        z[a:b] = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
    return z


def _below(z: np.ndarray, z_max: np.ndarray, margin: float = 1e-4) -> np.ndarray:
    """Lower `z` smoothly wherever it exceeds `z_max` (a stance leg could not reach its foot)."""
    for _ in range(6):
        over = z - z_max + margin
        if not (over > 0).any():
            return z
        z = z - gaussian_filter1d(maximum_filter1d(np.maximum(over, 0.0), size=9), 2.0, mode="nearest") * 1.2
    return np.minimum(z, z_max - margin)


def generate_gait(spec: GaitSpec) -> np.ndarray:
    """(T, 24, 3) SMPL joint positions of one walking or running clip."""
    body, pat = spec.body, spec.pattern
    stride = 2.0 / spec.step_frequency
    duty = spec.duty
    t_st = duty * stride
    fps = spec.fps
    n_out = int(round(spec.duration * fps)) + 1
    pad = int(np.ceil(1.5 * stride * fps))
    t = (np.arange(n_out + 2 * pad) - pad) / fps
    t_ref = -spec.phase0 * stride  # a right heel strike
    phase_r = (t - t_ref) / stride

    # --- pelvis progression along the path ---
    a = pat.speed_fluctuation

    def s_of(tt: np.ndarray) -> np.ndarray:
        ph = (tt - t_ref) / stride
        return spec.speed * tt - spec.speed * a * stride / (4 * np.pi) * (
            np.sin(4 * np.pi * (ph - duty / 2)) - np.sin(4 * np.pi * (-t_ref / stride - duty / 2))
        )

    s = s_of(t)
    c_xy, psi, kappa = spec.path.at(s)
    normal = np.stack([-np.sin(psi), np.cos(psi)], -1)
    sway = -pat.pelvis_sway * np.cos(2 * np.pi * (phase_r - duty / 2))
    pel_xy = c_xy + normal * sway[:, None]
    pel_yaw = psi + pat.pelvis_rotation * np.cos(2 * np.pi * phase_r)
    pel_roll = -pat.pelvis_obliquity * np.cos(2 * np.pi * (phase_r - max(duty / 2 - 0.1, 0.05)))
    pel_pitch = np.full_like(t, spec.pelvis_tilt)
    pel_rot = rotation(pel_yaw, pel_pitch, pel_roll)

    # --- normative foot pitch at the contact events ---
    def fk(phase: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        th, kn, an = pat.angles(phase, duty, spec.speed)
        x = body.thigh * np.sin(th) + body.shank * np.sin(th - kn)
        z = -body.thigh * np.cos(th) - body.shank * np.cos(th - kn)
        return x, z, th - kn + an, kn

    x_hs, _, pitch_hs, _ = fk(np.array(0.0))
    _, _, pitch_to, _ = fk(np.array(duty))
    theta_hs = float(np.clip(pitch_hs, 0.03, 0.45))
    theta_to = float(np.clip(-pitch_to, 0.30, 1.25))
    # heel rocker: at strike the ankle sits behind its foot-flat position by this much
    rocker_back = body.ankle_height * np.sin(theta_hs) - body.heel_back * (np.cos(theta_hs) - 1)

    legs: dict[int, dict[str, np.ndarray]] = {}
    plans = {}
    z_req, z_max = {}, {}
    reach = 0.999 * body.leg_length  # stance knee at least ~5 deg
    for side in (1, -1):
        offset = 0.5 if side == 1 else 0.0
        k_lo = int(np.floor((t[0] - t_ref) / stride - offset)) - 2
        k_hi = int(np.ceil((t[-1] - t_ref) / stride - offset)) + 2
        t_hs = t_ref + (np.arange(k_lo, k_hi + 1) + offset) * stride
        s_fp = s_of(t_hs) + float(x_hs) + rocker_back
        fp_xy, fp_psi, _ = spec.path.at(s_fp)
        fp_xy = fp_xy + np.stack([-np.sin(fp_psi), np.cos(fp_psi)], -1) * (side * spec.step_width / 2)
        fp_yaw = fp_psi + side * spec.toe_out
        ankle_fp = np.concatenate([fp_xy, np.full((len(t_hs), 1), body.ankle_height)], -1)
        flat = body.foot_points(ankle_fp, fp_yaw, np.zeros(len(t_hs)))
        plan = {"t_hs": t_hs, "ankle": ankle_fp, "yaw": fp_yaw, "heel": flat["heel"], "toe": flat["toe"]}
        plans[side] = plan

        k = np.searchsorted(t_hs, t, side="right") - 1
        tau = t - t_hs[k]
        stance = tau < t_st
        ankle, pitch = _stance_pose(body, pat, plan, k, tau / t_st, theta_hs, theta_to)
        phase = phase_r - offset
        hip_off = np.einsum("nij,j->ni", pel_rot, body.hip_offset(side))
        h = np.linalg.norm(pel_xy + hip_off[:, :2] - ankle[:, :2], axis=-1)
        _, _, _, knee_n = fk(phase)
        d = leg_length_for_knee(knee_n, body.thigh, body.shank)
        d = np.minimum(np.maximum(d, np.minimum(reach, np.hypot(h, 0.6 * body.leg_length))), reach)
        z_req[side] = np.where(stance, ankle[:, 2] + np.sqrt(np.maximum(d**2 - h**2, 0.0)) - hip_off[:, 2], np.nan)
        z_max[side] = np.where(stance, ankle[:, 2] + np.sqrt(np.maximum(reach**2 - h**2, 0.0)) - hip_off[:, 2], np.inf)
        legs[side] = {"stance": stance, "k": k, "ankle": ankle, "pitch": pitch, "hip_off": hip_off, "phase": phase}

    # --- pelvis height from the stance legs ---
    z = _fill_gaps(np.fmin(z_req[1], z_req[-1]))
    # the pelvis does not rise above its standing height (a heel rising on a straight knee would lift it)
    z = np.minimum(z, body.standing_pelvis_height + 0.005)
    # Keep the first three step harmonics: the lower-leg switch at heel strike is a kink, not a jump.
    sos = butter(2, min(3.0 * spec.step_frequency, 0.4 * fps), fs=fps, output="sos")
    z = sosfiltfilt(sos, z)
    z = _below(z, np.minimum(z_max[1], z_max[-1]))
    pelvis = np.concatenate([pel_xy, z[:, None]], -1)

    # --- swing feet; a second pass lowers the pelvis where a swing leg could not reach its foot
    # (just after toe-off the trailing leg is nearly straight and the hip keeps moving away) ---
    stance_ankle = {side: legs[side]["ankle"].copy() for side in (1, -1)}
    stance_pitch = {side: legs[side]["pitch"].copy() for side in (1, -1)}
    for second in (False, True):
        z_lim = np.minimum(z_max[1], z_max[-1])
        for side in (1, -1):
            leg, plan = legs[side], plans[side]
            leg["ankle"], leg["pitch"] = stance_ankle[side].copy(), stance_pitch[side].copy()
            _swing(
                body,
                pat,
                spec,
                t,
                t_ref,
                pelvis + leg["hip_off"],
                psi,
                leg,
                plan,
                fk,
                theta_hs,
                theta_to,
                0.5 if side == 1 else 0.0,
            )
            if not second:
                a = leg["ankle"]
                h = np.linalg.norm(pelvis[:, :2] + leg["hip_off"][:, :2] - a[:, :2], axis=-1)
                z_sw = a[:, 2] + np.sqrt(np.maximum(reach**2 - h**2, 0.0)) - leg["hip_off"][:, 2]
                z_lim = np.minimum(z_lim, np.where(leg["stance"], np.inf, z_sw))
        if not second:
            pelvis[:, 2] = _below(pelvis[:, 2], z_lim)
    for side in (1, -1):
        leg = legs[side]
        hip = pelvis + leg["hip_off"]
        leg["hip"] = hip
        fwd = np.stack([np.cos(leg["yaw"]), np.sin(leg["yaw"]), np.zeros_like(t)], -1)
        knee, ankle = solve_knee(hip, leg["ankle"], fwd, body.thigh, body.shank)
        leg.update(knee=knee, ankle=ankle, toe=body.foot_points(ankle, leg["yaw"], leg["pitch"])["toe"])

    # --- upper body ---
    th_r, _, _ = pat.angles(phase_r, duty, spec.speed)
    th_l, _, _ = pat.angles(phase_r - 0.5, duty, spec.speed)
    mid, half = 0.5 * (th_r.max() + th_r.min()), max(float(np.ptp(th_r)) / 2, 1e-3)
    g_r, g_l = (th_r - mid) / half, (th_l - mid) / half  # +1 leg forward
    # lean into a turn (left turn, kappa > 0: left side down), 80 % of the centripetal angle
    roll_turn = -0.8 * np.arctan(spec.speed**2 * kappa / G)
    upper = UpperBodyMotion(
        yaw=psi - 0.6 * pat.pelvis_rotation * np.cos(2 * np.pi * phase_r),
        lean=np.full_like(t, spec.trunk_lean) + 0.01 * np.cos(4 * np.pi * phase_r),
        roll=roll_turn,
        shoulder_flex=(spec.arm_offset + spec.arm_swing * g_r, spec.arm_offset + spec.arm_swing * g_l),
        elbow_flex=(spec.elbow_mean + spec.elbow_swing * g_r, spec.elbow_mean + spec.elbow_swing * g_l),
    )
    joints = assemble(body, pelvis, pel_rot, legs, upper)
    return joints[pad : pad + n_out]


def _stance_pose(
    body: Body, pat: GaitPattern, plan: dict, k: np.ndarray, u: np.ndarray, theta_hs: float, theta_to: float
) -> tuple[np.ndarray, np.ndarray]:
    """Ankle position and foot pitch of a planted foot at stance fraction u (heel, flat, toe rocker)."""
    ff, ho = pat.foot_flat, pat.heel_off
    yaw = plan["yaw"][k]
    u = np.clip(u, 0.0, 1.0)
    x = np.clip((u - ho) / (1 - ho), 0.0, 1.0)
    pitch = np.where(u < ff, theta_hs * (1 - u / ff) ** 2, np.where(u < ho, 0.0, -theta_to * x**2))
    on_heel = body.ankle_from_heel(plan["heel"][k], yaw, pitch)
    # Late in push-off the toes bend and the foot rolls about the toe tip, lifting the toe joint
    # (SMPL "foot") on an arc about the tip before the tip leaves the ground.
    beta = TOE_TIP_ROLL * np.clip((x - TOE_TIP_START) / (1 - TOE_TIP_START), 0.0, 1.0) ** 2
    r, beta0 = np.hypot(body.toe_tip, body.toe_height), np.arctan2(body.toe_height, body.toe_tip)
    fwd = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1)
    tip = plan["toe"][k] + body.toe_tip * fwd - np.array([0.0, 0.0, body.toe_height])
    toe = tip - (r * np.cos(beta0 + beta))[:, None] * fwd + np.stack([0 * beta, 0 * beta, r * np.sin(beta0 + beta)], -1)
    on_toe = body.ankle_from_toe(toe, yaw, pitch)
    ankle = np.where((u < ff)[:, None], on_heel, np.where((u < ho)[:, None], plan["ankle"][k], on_toe))
    return ankle, pitch


def _swing(body, pat, spec, t, t_ref, hip, psi, leg, plan, fk, theta_hs, theta_to, offset) -> None:
    """Fill leg['ankle'], leg['pitch'] in swing frames (in place); set leg['yaw'] everywhere."""
    stance, k = leg["stance"], leg["k"]
    t_hs, fp_yaw = plan["t_hs"], plan["yaw"]
    yaw = fp_yaw[k].copy()
    sw = ~stance
    leg["yaw"] = yaw
    if not sw.any():
        return
    eps = 1.0 / spec.fps
    stride = 2.0 / spec.step_frequency
    t_st = spec.duty * stride

    def fk_world(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ph = (tt - t_ref) / stride - offset
        x, zr, pitch, _ = fk(ph)
        h = np.stack([np.interp(tt, t, hip[:, i]) for i in range(3)], -1)
        ps = np.interp(tt, t, psi)
        return h + np.stack([x * np.cos(ps), x * np.sin(ps), zr], -1), pitch

    ks = k[sw]
    t_to = t_hs[ks] + t_st
    t_land = t_hs[ks + 1]
    dur = t_land - t_to
    ones = np.ones_like(t_to)
    # actual lift-off and landing poses and their velocities (stance rockers)
    to_a, to_p = _stance_pose(body, pat, plan, ks, ones, theta_hs, theta_to)
    to_a0, to_p0 = _stance_pose(body, pat, plan, ks, 1 - eps / t_st * ones, theta_hs, theta_to)
    hs_a, hs_p = _stance_pose(body, pat, plan, ks + 1, 0 * ones, theta_hs, theta_to)
    hs_a1, hs_p1 = _stance_pose(body, pat, plan, ks + 1, eps / t_st * ones, theta_hs, theta_to)
    f_to, fp_to = fk_world(t_to)
    f_to1, fp_to1 = fk_world(t_to + eps)
    f_hs, fp_hs = fk_world(t_land)
    f_hs0, fp_hs0 = fk_world(t_land - eps)
    dv0 = ((to_a - to_a0) - (f_to1 - f_to)) / eps
    dv1 = ((hs_a1 - hs_a) - (f_hs - f_hs0)) / eps
    dv1[:, 2] = 0.0  # the vertical landing is shaped below
    dp0 = ((to_p - to_p0) - (fp_to1 - fp_to)) / eps
    dp1 = ((hs_p1 - hs_p) - (fp_hs - fp_hs0)) / eps
    lc = np.minimum(VEL_BLEND_S, 0.3 * dur)

    def corrected(tt: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Normative swing joined to the actual lift-off and landing: position blend plus a velocity
        match that acts only within VEL_BLEND_S of each event (so it moves the foot < 1 cm)."""
        w = np.clip((tt - t_to) / dur, 0.0, 1.0)
        f, fp = fk_world(tt)
        b = _minjerk(w)
        x0 = np.clip(w * dur / lc, 0.0, 1.0)
        x1 = np.clip((1 - w) * dur / lc, 0.0, 1.0)
        g0, g1 = lc * x0 * (1 - x0) ** 2, lc * x1 * (1 - x1) ** 2
        ankle = (
            f + (1 - b)[:, None] * (to_a - f_to) + b[:, None] * (hs_a - f_hs) + dv0 * g0[:, None] - dv1 * g1[:, None]
        )
        pitch = fp + (1 - b) * (to_p - fp_to) + b * (hs_p - fp_hs) + dp0 * g0 - dp1 * g1
        return ankle, pitch, w

    ankle, pitch, w = corrected(t[sw])
    dyaw = (fp_yaw[ks + 1] - fp_yaw[ks] + np.pi) % (2 * np.pi) - np.pi
    yaw[sw] = fp_yaw[ks] + _minjerk(w) * dyaw
    # landing: over the last LANDING_S the ankle height follows a monotone cubic from its swing
    # height and speed down onto the landing pose, arriving `impact_speed` faster than the rocker.
    w_a = 1.0 - np.minimum(0.3, LANDING_S / dur)
    t_a = t_to + w_a * dur
    za = corrected(t_a)[0][:, 2]
    za1 = corrected(t_a + eps)[0][:, 2]
    span = (1.0 - w_a) * dur
    m0 = (za1 - za) / eps * span
    m1 = ((hs_a1 - hs_a)[:, 2] / eps - pat.impact_speed) * span
    z1 = hs_a[:, 2]
    delta = z1 - za
    falling = delta < 0
    a_, b_ = (
        np.where(falling, m0 / np.where(falling, delta, 1.0), 0.0),
        np.where(falling, m1 / np.where(falling, delta, 1.0), 0.0),
    )
    scale = np.where(falling & (a_ > 0) & (a_**2 + b_**2 > 9), 3 / np.sqrt(np.maximum(a_**2 + b_**2, 1e-12)), 1.0)
    m0 = np.where(a_ > 0, m0 * scale, m0)
    m1 = m1 * scale
    x = np.clip((w - w_a) / (1.0 - w_a), 0.0, 1.0)
    h00, h10, h01, h11 = 2 * x**3 - 3 * x**2 + 1, x**3 - 2 * x**2 + x, -2 * x**3 + 3 * x**2, x**3 - x**2
    land = w > w_a
    ankle[land, 2] = (h00 * za + h10 * m0 + h01 * z1 + h11 * m1)[land]

    # clearance: lift the foot smoothly wherever its lowest point is below the minimum clearance;
    # the requirement starts at 3/4 of it at toe-off (about where the toe-tip roll leaves the toe
    # joint) and ramps down over the last 15 % to landing.
    pts = body.foot_points(ankle, yaw[sw], pitch)
    # lowest sole point (the toes bend at the ball, so the tip is not lower) and the toe joint's
    # rise above its standing height
    low = np.minimum(np.minimum(pts["heel"][:, 2], pts["ball"][:, 2]), pts["toe"][:, 2] - body.toe_height)
    need = pat.min_toe_clearance * np.clip(np.minimum(0.75 + w / 0.1, (1 - w) / 0.15), 0.0, 1.0)
    deficit = np.zeros_like(t)
    deficit[sw] = np.maximum(need - low, 0.0)
    lift = gaussian_filter1d(maximum_filter1d(deficit, size=5), 1.0, mode="nearest")[sw] * 1.15
    lift *= _smoothstep(w / 0.02) * _smoothstep((1 - w) / 0.05)
    ankle[:, 2] += lift

    pts = body.foot_points(ankle, yaw[sw], pitch)
    low = np.minimum(pts["heel"][:, 2], pts["ball"][:, 2])
    ankle[:, 2] += np.maximum(-low, 0.0)  # never below the ground
    leg["ankle"][sw] = ankle
    leg["pitch"][sw] = pitch
