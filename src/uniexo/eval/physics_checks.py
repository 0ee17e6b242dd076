"""Pure helpers of the learnability diagnosis (`benchmarks/learning_diagnosis.py`): is the imitation task physically
consistent with MyoLeg, its muscles and the floor?

Every function takes plain numpy arrays (what MuJoCo's `MjData` fields hold), so the tests feed hand-made values:
muscle moment ranges and needed/available ratios (the capacity check), the knee-coupling projection (MyoLeg's knee
is one flexion coordinate plus 7 coordinates that follow it by polynomials), a mass-scaled PD law (the root-held
replay), the termination's pelvis-referenced deviation, and first-episode statistics of a rollout's done flags.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def muscle_moment_range(moment: np.ndarray, force_min_act: np.ndarray, force_max_act: np.ndarray):
    """The generalized-force range (lo, hi), each (nv,), the muscles can produce at one pose.

    `moment` (nu, nv) is MuJoCo's `actuator_moment` (dense), `force_min_act` / `force_max_act` (nu,) the muscle
    forces (`actuator_force`, negative: muscles pull) at activation 0 (passive) and 1. Each muscle's force lies
    between the two, so its contribution `moment[i] * force` to each dof lies between the two products; the range
    sums, per dof, the smaller (lo) and the larger (hi) of them over the muscles.
    """
    c0 = moment * np.asarray(force_min_act)[:, None]
    c1 = moment * np.asarray(force_max_act)[:, None]
    return np.minimum(c0, c1).sum(axis=0), np.maximum(c0, c1).sum(axis=0)


def capacity_ratio(needed: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """needed / available in the needed direction: needed / hi where needed >= 0, needed / lo where needed < 0 (so
    1 is the muscles' limit, > 1 beyond it); inf where no muscle can push that way (hi <= 0, resp. lo >= 0)."""
    needed, lo, hi = (np.asarray(x, dtype=float) for x in (needed, lo, hi))
    limit = np.where(needed >= 0, hi, lo)
    feasible = np.where(needed >= 0, hi > 0, lo < 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(feasible, needed / np.where(feasible, limit, 1.0), np.inf)
    return np.where(needed == 0, 0.0, ratio)


def coupling_projection(nv: int, driver_dof: int, coupled: Sequence[tuple[int, np.ndarray]], q_driver: float):
    """(nv,) the derivative of every dof along the one-coordinate manifold of `driver_dof`: 1 at the driver, and at
    each coupled dof (dof, coefficients c0..c4 of MuJoCo's joint equality q = sum c_k q_driver^k) the polynomial's
    derivative at `q_driver`. A generalized force f does the work `projection @ f` per unit of the driver's motion,
    so this is the joint moment about the driver (MyoLeg's knee: knee_angle and the 7 coordinates that follow it)."""
    p = np.zeros(nv)
    p[driver_dof] = 1.0
    for dof, coeffs in coupled:
        c = np.asarray(coeffs, dtype=float)
        p[dof] = float(np.polynomial.polynomial.polyval(q_driver, np.polynomial.polynomial.polyder(c)))
    return p


def pd_torque(q_err: np.ndarray, qd_err: np.ndarray, inertia: np.ndarray, omega: float, zeta: float = 1.0):
    """tau = I (omega^2 e + 2 zeta omega e_dot): a PD law whose gains scale with each dof's inertia `I` (the mass
    matrix diagonal), so every joint tracks with the natural frequency `omega` (rad/s) and damping ratio `zeta`.
    With an explicit step h it is stable for 2 zeta omega h < 2."""
    inertia = np.asarray(inertia, dtype=float)
    return inertia * (omega * omega * np.asarray(q_err) + 2.0 * zeta * omega * np.asarray(qd_err))


def body_deviation(body_pos: np.ndarray, ref_pos: np.ndarray) -> np.ndarray:
    """The termination's deviation (Sec. II-C; `envs.terminations.mean_body_deviation`): the mean over the tracked
    bodies, pelvis (row 0, error 0) included, of |(p_ref_i - p_ref_0) - (p_i - p_0)|. (..., B, 3) -> (...)."""
    d = np.asarray(ref_pos) - np.asarray(body_pos)
    return np.linalg.norm(d - d[..., :1, :], axis=-1).mean(axis=-1)


def first_episodes(done: np.ndarray, terminated: np.ndarray) -> dict[str, np.ndarray]:
    """Each env's first episode in a rollout's flags, (T, N) each (row t: the flags of step t + 1): `steps` (N,),
    the steps it ran, the one that ended it included (T where it did not end), `ended` (N,) whether it ended,
    `terminated` (N,) whether by a termination (not a time-out)."""
    done = np.asarray(done, dtype=bool)
    terminated = np.asarray(terminated, dtype=bool)
    t, n = done.shape
    ended = done.any(axis=0)
    first = np.where(ended, done.argmax(axis=0), t - 1)
    steps = np.where(ended, first + 1, t)
    return {"steps": steps, "ended": ended, "terminated": ended & terminated[first, np.arange(n)]}


def first_episode_mask(done: np.ndarray) -> np.ndarray:
    """(T, N) True on the steps of each env's first episode (its ending step included)."""
    done = np.asarray(done, dtype=bool)
    before = np.cumsum(done, axis=0) - done  # dones strictly before step t
    return before == 0


def stats(values, percentiles: Sequence[float] = (50, 95)) -> dict[str, float]:
    """mean, min, max and percentiles of the finite values (NaN where none); `n` the count, `nonfinite` how many
    were dropped."""
    v = np.asarray(values, dtype=float).ravel()
    finite = v[np.isfinite(v)]
    out: dict[str, float] = {"n": int(finite.size), "nonfinite": int(v.size - finite.size)}
    if finite.size == 0:
        out.update({"mean": float("nan"), "min": float("nan"), "max": float("nan")})
        out.update({f"p{p:g}": float("nan") for p in percentiles})
        return out
    out.update({"mean": float(finite.mean()), "min": float(finite.min()), "max": float(finite.max())})
    out.update({f"p{p:g}": float(np.percentile(finite, p)) for p in percentiles})
    return out


def friction_pyramid(mu: float, edges: int = 4) -> np.ndarray:
    """(edges, 3) the edges of a linearised friction cone on a z-up floor: (mu cos t, mu sin t, 1) for `edges`
    angles t. A non-negative combination of them is a contact force inside the pyramid."""
    t = 2 * np.pi * np.arange(edges) / edges
    return np.stack([mu * np.cos(t), mu * np.sin(t), np.ones(edges)], axis=1)


def fit_contact_forces(jac: np.ndarray, target: np.ndarray, mu: float, edges: int = 4, ridge=0.0):
    """The floor forces at candidate contact points that best supply `target` (6,), the generalized force the free
    root needs (`mj_inverse`'s `qfrc_inverse[0:6]` without contacts): a non-negative least-squares fit over the
    friction pyramid's edges at each point. `jac` (P, 6, 3) maps a world force at point p to the root's 6 dofs
    (`mj_jac`'s translational Jacobian, root columns, transposed). `ridge` (scalar or (P,)) adds
    ridge[p]^2 |beta|^2 per point: the fit is otherwise not unique (many points, 6 equations) and loads a few points
    arbitrarily; a small ridge spreads the load, a larger one on farther points keeps it on the nearest.
    Returns (forces (P, 3), the unexplained rest target - sum_p jac[p] @ forces[p], (6,))."""
    from scipy.optimize import nnls  # lazy: scipy is slow to import, and only this fit needs it

    target = np.asarray(target, dtype=float)
    jac = np.asarray(jac, dtype=float).reshape(-1, 6, 3)
    points = jac.shape[0]
    if points == 0:
        return np.zeros((0, 3)), target.copy()
    dirs = friction_pyramid(mu, edges)
    columns = np.einsum("pij,ej->ipe", jac, dirs).reshape(6, -1)  # (6, P * edges)
    weights = np.repeat(np.broadcast_to(np.asarray(ridge, dtype=float), (points,)), edges)
    beta, _ = nnls(np.vstack([columns, np.diag(weights)]), np.concatenate([target, np.zeros(points * edges)]))
    forces = beta.reshape(-1, edges) @ dirs
    return forces, target - columns @ beta
