"""mink IK on MyoLeg: the pelvis frame and the foot points (plus level soles) as tasks, foot
geoms above the floor as a QP inequality, knee coordinates set and frozen; warm-started across frames."""

from __future__ import annotations

from dataclasses import asdict
from functools import lru_cache

import numpy as np

from uniexo.model.myoleg import (
    COUPLED_KNEE_JOINTS,
    JOINT_NAMES,
    KNEE_FLEXION_JOINTS,
    knee_coupling_polynomials,
    load_myoleg_spec,
    myoleg_model,
)
from uniexo.motion.kinematics import lowest_geom_points
from uniexo.motion.retarget.config import RetargetConfig
from uniexo.motion.retarget.geometry import SIDES, myoleg_geometry, set_knee_coordinates
from uniexo.motion.retarget.targets import Targets
from uniexo.motion.transforms import continuous_quats, matrix_to_quat, normalize

IK_BODIES = ("pelvis", "talus_l", "talus_r", "toes_l", "toes_r")


@lru_cache(maxsize=4)
def ik_model(coupled_limit_margin: float, joint_limit_margin: float):
    """MyoLeg for IK: no equality constraints (the knee coordinates are set, not solved) and
    widened ranges for the frozen knee coordinates, whose own ranges are too tight for a QP."""
    spec = load_myoleg_spec()
    for eq in list(spec.equalities):
        spec.delete(eq)
    frozen = set(COUPLED_KNEE_JOINTS) | set(KNEE_FLEXION_JOINTS)
    for name in JOINT_NAMES:
        j = spec.joint(name)
        margin = coupled_limit_margin if name in frozen else joint_limit_margin
        if margin:
            j.range = [j.range[0] - margin, j.range[1] + margin]
    return spec.compile()


@lru_cache(maxsize=1)
def _ik_terms():
    """mink task/limit classes of this retargeter (defined lazily: mink takes ~1 s to import)."""
    import mink  # lazy: mink (and mujoco) are slow; the retarget section config imports this package
    import mujoco  # lazy: mujoco is slow; the retarget section config imports this package

    class PointsTask(mink.Task):
        """World positions of body origins plus, per foot, a level-sole row, in one task.

        One stacked task instead of a FrameTask per body: the position targets need no rotation
        (a FrameTask would leak rotation error unless its target followed the body's current
        rotation every iteration), and one Jacobian pass is cheaper in Python. A sole row is the
        world height of the foot's lateral axis: the talus and toes positions fix the foot's
        direction but not its roll about it, which otherwise drifts to the subtalar limits and
        digs one edge of the foot into the floor.
        """

        def __init__(self, model, bodies: tuple[str, ...], costs: np.ndarray, soles: dict, sole_cost: float):
            self.model = model
            self.ids = np.array([model.body(b).id for b in bodies])
            self.sole_ids = np.array([model.body(b).id for b in soles])
            self.sole_axes = np.array(list(soles.values()))  # lateral axis in each sole body's frame
            cost = np.concatenate([np.repeat(costs, 3), np.full(len(soles), sole_cost)])
            super().__init__(cost=cost)
            self.targets = np.zeros((len(bodies), 3))
            self._jp = np.zeros((3, model.nv))
            self._jr = np.zeros((3, model.nv))

        def compute_error(self, configuration) -> np.ndarray:
            d = configuration.data
            pos = (d.xpos[self.ids] - self.targets).ravel()
            axes = np.einsum("bij,bj->bi", d.xmat[self.sole_ids].reshape(-1, 3, 3), self.sole_axes)
            return np.concatenate([pos, axes[:, 2]])

        def compute_jacobian(self, configuration) -> np.ndarray:
            m, d = self.model, configuration.data
            n = len(self.ids)
            J = np.empty((3 * n + len(self.sole_ids), m.nv))
            for i, b in enumerate(self.ids):
                mujoco.mj_jacBody(m, d, J[3 * i : 3 * i + 3], None, b)
            for i, b in enumerate(self.sole_ids):
                mujoco.mj_jacBody(m, d, None, self._jr, b)
                axis = d.xmat[b].reshape(3, 3) @ self.sole_axes[i]
                # d(axis_z)/dt = (omega x axis)_z = omega . (axis x z) = a_y omega_x - a_x omega_y
                J[3 * n + i] = axis[1] * self._jr[0] - axis[0] * self._jr[1]
            return J

    class FloorLimit(mink.Limit):
        """Foot geoms stay above the floor: z_low + J_z dq >= margin for each geom's lowest point.

        Only geoms within `activation` of the floor enter the QP, so swing frames add no rows.
        """

        def __init__(self, model, geoms: list[int], margin: float, activation: float = 0.05):
            self.model, self.margin, self.activation = model, margin, activation
            self.geoms = np.array(geoms)
            self.bodies = model.geom_bodyid[self.geoms]
            self._jp = np.zeros((3, model.nv))

        def compute_qp_inequalities(self, configuration, dt):
            m, d = self.model, configuration.data
            points = lowest_geom_points(m, self.geoms, d.geom_xpos[self.geoms], d.geom_xmat[self.geoms])
            active = np.flatnonzero(points[:, 2] <= self.activation)
            if len(active) == 0:
                return mink.Constraint()
            G = np.empty((len(active), m.nv))
            for row, i in enumerate(active):
                mujoco.mj_jac(m, d, self._jp, None, points[i], self.bodies[i])
                G[row] = -self._jp[2]
            return mink.Constraint(G=G, h=points[active, 2] - self.margin)

        def lowest(self, configuration) -> float:
            """Lowest foot-geom height now (m)."""
            d = configuration.data
            return float(
                lowest_geom_points(self.model, self.geoms, d.geom_xpos[self.geoms], d.geom_xmat[self.geoms])[:, 2].min()
            )

    return PointsTask, FloorLimit


def sole_axes(model) -> dict:
    """Per foot, the calcn body's lateral axis (in its own frame) that is horizontal at qpos0's flat sole."""
    import mujoco  # lazy: mujoco is slow; the retarget section config imports this package

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    out = {}
    for s in SIDES:
        f = data.xpos[model.body(f"toes_{s}").id] - data.xpos[model.body(f"talus_{s}").id]
        lateral = normalize(np.cross([0.0, 0.0, 1.0], f))
        out[f"calcn_{s}"] = data.xmat[model.body(f"calcn_{s}").id].reshape(3, 3).T @ lateral
    return out


class _Solver:
    """mink IK state for one process: model, tasks and a warm start carried across frames."""

    POINT_BODIES = IK_BODIES[1:] + tuple(f"tibia_{s}" for s in SIDES)

    def __init__(self, cfg: RetargetConfig):
        import mink  # lazy: mink (and mujoco) are slow; the retarget section config imports this package

        self.mink, self.cfg = mink, cfg
        self.model = ik_model(cfg.coupled_limit_margin, cfg.joint_limit_margin)
        self.conf = mink.Configuration(self.model)
        m = self.model
        self.qadr = {n: int(m.jnt_qposadr[m.joint(n).id]) for n in JOINT_NAMES}
        self.polys = knee_coupling_polynomials(myoleg_model())
        frozen = [int(m.jnt_dofadr[m.joint(n).id]) for n in COUPLED_KNEE_JOINTS + KNEE_FLEXION_JOINTS]
        PointsTask, FloorLimit = _ik_terms()
        self.pelvis = mink.FrameTask("pelvis", "body", cfg.pelvis_position_cost, cfg.pelvis_orientation_cost)
        costs = np.array([cfg.foot_cost if b in IK_BODIES else cfg.knee_cost for b in self.POINT_BODIES])
        self.points = PointsTask(m, self.POINT_BODIES, costs, sole_axes(m) if cfg.sole_cost > 0 else {}, cfg.sole_cost)
        posture = mink.PostureTask(m, cost=cfg.posture_cost)
        posture.set_target(m.qpos0)
        self.tasks = [self.pelvis, self.points, posture]
        self.limits = [mink.ConfigurationLimit(m)]
        self.floor = None
        if cfg.floor_constraint:
            self.floor = FloorLimit(m, [g for s in SIDES for g in myoleg_geometry().foot_geoms[s]], cfg.floor_margin)
            self.limits.append(self.floor)
        self.constraints = [mink.DofFreezingTask(m, dof_indices=frozen)]

    def _step(self) -> None:
        cfg = self.cfg
        v = self.mink.solve_ik(
            self.conf,
            self.tasks,
            1.0,
            cfg.solver,
            damping=cfg.damping,
            limits=self.limits,
            constraints=self.constraints,
        )
        self.conf.integrate_inplace(v, 1.0)

    def solve(self, tg: Targets) -> np.ndarray:
        """IK for every frame -> qpos (T, nq) of the IK model (same layout as MyoLeg)."""
        mink, cfg = self.mink, self.cfg
        T = tg.root_pos.shape[0]
        root_quat = continuous_quats(matrix_to_quat(tg.root_rot))
        targets = np.stack([tg.body[b] for b in self.POINT_BODIES], axis=1)
        # Per frame the root starts at its target and the knee coordinates are set (frozen).
        start = np.tile(self.model.qpos0, (T, 1))
        start[:, 0:3], start[:, 3:7] = tg.root_pos, root_quat
        set_knee_coordinates(start, self.qadr, tg.knee_q, self.polys)
        fixed = np.r_[0:7, [self.qadr[n] for n in COUPLED_KNEE_JOINTS + KNEE_FLEXION_JOINTS]]
        q = self.model.qpos0.copy()
        out = np.empty((T, self.model.nq))
        for t in range(T):
            q[fixed] = start[t, fixed]
            self.conf.update(q)
            self.pelvis.set_target(
                mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(tg.pelvis_rot[t]), tg.body["pelvis"][t])
            )
            self.points.targets = targets[t]
            for _ in range(cfg.first_frame_iterations if t == 0 else cfg.iterations):
                self._step()
            # The floor inequality is linear: a fast-rotating foot (toe-off) can end a few mm
            # below it after the last step. Rare, so iterate on only where that happens.
            extra = cfg.floor_extra_iterations if self.floor is not None else 0
            while extra > 0 and self.floor.lowest(self.conf) < -cfg.floor_tolerance:
                self._step()
                extra -= 1
            q = self.conf.q.copy()
            out[t] = q
        return out


@lru_cache(maxsize=4)
def _solver(cfg_items: tuple) -> _Solver:
    return _Solver(RetargetConfig(**dict(cfg_items)))


def _cfg_key(cfg: RetargetConfig) -> tuple:
    return tuple(sorted(asdict(cfg).items()))


def solver_for(cfg: RetargetConfig) -> _Solver:
    """This process's IK solver for `cfg` (cached: the model and tasks are built once)."""
    return _solver(_cfg_key(cfg))
