"""The simulation model every stage uses: MyoLeg (myo-sim) + world/physics options + optional hip exo.

`build_model_spec(cfg)` returns an editable MjSpec (what mjlab's `EntityCfg.spec_fn` wants),
`build_model(cfg)` the compiled MjModel. With `exo_enabled=False` the model is stock MyoLeg except
for the world and the options set here (see docs/model.md):
- physics at 300 Hz (paper Sec. "Models and simulation framework"), Euler integrator,
  Newton solver, sparse constraint Jacobian (MyoLeg's 80 spatial tendons and 324 wraps make the
  dense Jacobian slow; MuJoCo Warp wants sparse for this many dofs and rows);
- myo-sim's scene puts the floor plane at z = -0.4 m with a collision cylinder (a pedestal, top at
  z = 0.015 m) under the feet; MyoSuite's `myolegs_with_torso_plane.xml` uses the pedestal-free
  scene whose floor is at z = 0. We do the same: one floor plane at z = 0 with `floor_friction`,
  the pedestal and the decorative backdrop meshes removed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from uniexo.errors import InputError
from uniexo.model import exoskeleton as exo
from uniexo.model.myoleg import (  # noqa: F401  (re-exported for the env)
    HIP_FLEXION_JOINTS,
    NUM_MUSCLES,
    SAGITTAL_HIP_MUSCLES,
    load_myoleg_spec,
    myoleg_model,
)
from uniexo.typed_config import bounds

if TYPE_CHECKING:
    import mujoco

EXO_FLEXION_JOINTS = exo.EXO_FLEXION_JOINTS
EXO_ABDUCTION_JOINTS = exo.EXO_ABDUCTION_JOINTS
EXO_SLIDE_JOINTS = exo.EXO_SLIDE_JOINTS
EXO_ACTUATORS = exo.EXO_ACTUATORS
EXO_CUFF_EQUALITIES = exo.EXO_CUFF_EQUALITIES
EXO_BODIES = exo.EXO_BODIES
EXO_TOTAL_MASS = 4.23  # kg, paper Sec. "Device design and electronics"
FLOOR_GEOM = "floor"


@dataclass(frozen=True)
class ModelConfig:
    """Everything that shapes the compiled model. Paper values are the defaults."""

    exo_enabled: bool = True
    tau_max: float = 15.0  # N·m, training/command limit (ctrlrange)
    tau_peak: float = 25.0  # N·m, MyActuator X8-25 peak torque (hard forcerange)
    timestep: float = 1.0 / 300.0  # s, 300 Hz physics
    # Euler: MuJoCo Warp's implicitfast disagrees with the C engine's by ~10 rad/s at the ankles
    # after one 300 Hz step from the same state (measured by the env tests); Euler agrees to 7e-5.
    integrator: Literal["euler", "implicitfast"] = "euler"
    solver: Literal["newton", "cg"] = "newton"
    jacobian: Literal["sparse", "dense", "auto"] = "sparse"
    cone: Literal["pyramidal", "elliptic"] = "pyramidal"
    iterations: int = field(default=10, metadata=bounds(ge=1))
    ls_iterations: int = field(default=20, metadata=bounds(ge=1))
    tolerance: float = field(default=1e-8, metadata=bounds(ge=0))
    floor_friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)  # slide, torsion, roll
    geometry: exo.ExoGeometry = field(default_factory=exo.ExoGeometry)
    # Cuff-to-thigh connect: time constant 10 ms (3 physics steps), critically damped, impedance
    # 0.95 -> 0.99 over 1 mm: a compliant strap (MyoLeg's own knee equalities use 0.9999), stiff
    # enough that exo and hip flexion stay within about 0.2 deg under 10 N·m (tests/model).
    cuff_solref: tuple[float, float] = (0.01, 1.0)
    cuff_solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    # N·m·s/rad (N·s/m on the slide) on the exo joints: bearing friction, and what keeps the
    # passive joints from ringing under the explicit Euler step (zero-torque transparency test:
    # max hip/knee/ankle deviation 2.1 deg undamped, 1.0 deg at 0.05).
    exo_joint_damping: float = field(default=0.05, metadata=bounds(ge=0))

    def __post_init__(self) -> None:
        where = "ModelConfig"
        if not 0.0 < self.tau_max <= self.tau_peak:
            raise InputError(
                where, f"need 0 < tau_max <= tau_peak, got {self.tau_max} and {self.tau_peak}", field="tau_max"
            )
        if not 0.0 < self.timestep <= 0.01:
            raise InputError(where, f"timestep must be in (0, 0.01] s, got {self.timestep}", field="timestep")
        if self.cuff_solref[0] < 2 * self.timestep:
            raise InputError(
                where,
                f"cuff_solref[0]={self.cuff_solref[0]} s is below 2 timesteps "
                f"({2 * self.timestep:.4f} s): the constraint would be stiffer than MuJoCo allows",
                field="cuff_solref",
            )
        if self.iterations < 1 or self.ls_iterations < 1:
            raise InputError(where, "iterations and ls_iterations must be >= 1", field="iterations")
        if len(self.floor_friction) != 3 or min(self.floor_friction) < 0:
            raise InputError(
                where,
                f"floor_friction must be 3 non-negative values, got {self.floor_friction}",
                field="floor_friction",
            )


def _set_options(spec: "mujoco.MjSpec", cfg: ModelConfig) -> None:
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    opt = spec.option
    opt.timestep = cfg.timestep
    opt.integrator = {
        "euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[cfg.integrator]
    opt.solver = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}[cfg.solver]
    opt.jacobian = {
        "sparse": mujoco.mjtJacobian.mjJAC_SPARSE,
        "dense": mujoco.mjtJacobian.mjJAC_DENSE,
        "auto": mujoco.mjtJacobian.mjJAC_AUTO,
    }[cfg.jacobian]
    opt.cone = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}[cfg.cone]
    opt.iterations = cfg.iterations
    opt.ls_iterations = cfg.ls_iterations
    opt.tolerance = cfg.tolerance


def _set_world(spec: "mujoco.MjSpec", cfg: ModelConfig) -> None:
    """Flat floor at z = 0 (MyoSuite's plane scene); drop the pedestal and backdrop meshes."""
    floor = None
    for g in list(spec.worldbody.geoms):
        if g.name == FLOOR_GEOM:
            floor = g
        else:
            spec.delete(g)
    if floor is None:
        raise ValueError("MyoLeg spec has no 'floor' geom")
    floor.pos = [0.0, 0.0, 0.0]
    floor.friction = list(cfg.floor_friction)
    floor.condim = 3
    floor.contype = 1
    floor.conaffinity = 1
    for name in ("meshscene", "logo"):  # now unused
        mesh = spec.mesh(name)
        if mesh is not None:
            spec.delete(mesh)


def build_model_spec(cfg: ModelConfig = ModelConfig()) -> "mujoco.MjSpec":
    """A fresh MjSpec: MyoLeg + world/options of `cfg` (+ the hip exoskeleton if enabled)."""
    spec = load_myoleg_spec()
    _set_options(spec, cfg)
    _set_world(spec, cfg)
    if cfg.exo_enabled:
        hips = exo.hip_frames(myoleg_model())
        exo.add_exoskeleton(
            spec,
            hips,
            cfg.geometry,
            tau_max=cfg.tau_max,
            tau_peak=cfg.tau_peak,
            cuff_solref=cfg.cuff_solref,
            cuff_solimp=cfg.cuff_solimp,
            joint_damping=cfg.exo_joint_damping,
        )
    return spec


def build_model(cfg: ModelConfig = ModelConfig()) -> "mujoco.MjModel":
    """The compiled model of `cfg`."""
    return build_model_spec(cfg).compile()


OPTION_FIELDS = ("timestep", "integrator", "solver", "jacobian", "cone", "iterations", "ls_iterations", "tolerance")


def mjlab_mujoco_kwargs(cfg: ModelConfig) -> dict:
    """Keyword arguments for `mjlab.sim.MujocoCfg` matching the options set on the spec.

    mjlab overwrites `model.opt` with its MujocoCfg, so the env must pass these explicitly.
    """
    return {name: getattr(cfg, name) for name in OPTION_FIELDS}


def without_options(spec: "mujoco.MjSpec") -> "mujoco.MjSpec":
    """`spec` with MuJoCo's default `<option>`, for mjlab: it takes the options from `MujocoCfg`
    (`mjlab_mujoco_kwargs`), and any left on an entity make it warn twice and MuJoCo print an attach conflict."""
    import mujoco  # lazy: as _set_options

    default = mujoco.MjSpec().option
    for name in OPTION_FIELDS:
        setattr(spec.option, name, getattr(default, name))
    return spec


def exo_joint_names() -> tuple[str, ...]:
    """The exo's actuated flexion hinges, left then right (same order as `exo_actuator_names`)."""
    return EXO_FLEXION_JOINTS


def exo_passive_joint_names() -> tuple[str, ...]:
    return EXO_ABDUCTION_JOINTS + EXO_SLIDE_JOINTS


def exo_actuator_names() -> tuple[str, ...]:
    """Exo motors, left then right; in the compiled model they are actuators 80 and 81."""
    return EXO_ACTUATORS


def hip_flexion_joint_names() -> tuple[str, ...]:
    """Human hip flexion joints, left then right, paired with `exo_joint_names()`."""
    return HIP_FLEXION_JOINTS
