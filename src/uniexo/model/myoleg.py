"""MyoLeg as myo-sim ships it, and the names the rest of the project indexes it by.

The model (`myo_sim.load_spec("myolegs")`) has a free joint `root` on body "Full Body", 28 leg
joints (hip 3, knee 1 + 4 coupled "knee_angle_*" + 3 coupled "knee_angle_beta_*" (patella),
ankle, subtalar, mtp per side), 80 muscles, 14 joint equalities (polynomials of `knee_angle_*`)
and a rigid, jointless upper body. At the identity root quaternion the model faces world -y
(right leg at -x), z up; the pelvis origin is at qpos0 height 1.0 m.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import mujoco

ROOT_JOINT = "root"
ROOT_BODY = "Full Body"
# Unit vector the model faces in its root frame (see module docstring).
FORWARD_IN_ROOT = np.array([0.0, -1.0, 0.0])
LEFT_IN_ROOT = np.array([1.0, 0.0, 0.0])

_SIDE_JOINTS = (
    "hip_flexion",
    "hip_adduction",
    "hip_rotation",
    "knee_angle_translation2",
    "knee_angle_translation1",
    "knee_angle",
    "knee_angle_rotation2",
    "knee_angle_rotation3",
    "ankle_angle",
    "subtalar_angle",
    "mtp_angle",
    "knee_angle_beta_translation2",
    "knee_angle_beta_translation1",
    "knee_angle_beta_rotation1",
)
# The 28 non-root joints in the model's own order (right side first), each 1 qpos / 1 dof.
JOINT_NAMES: tuple[str, ...] = tuple(f"{j}_r" for j in _SIDE_JOINTS) + tuple(f"{j}_l" for j in _SIDE_JOINTS)
NUM_JOINTS = len(JOINT_NAMES)
# The knee flexion coordinates; every other knee_* coordinate is a polynomial of these.
KNEE_FLEXION_JOINTS = ("knee_angle_r", "knee_angle_l")
COUPLED_KNEE_JOINTS: tuple[str, ...] = tuple(
    n for n in JOINT_NAMES if n.startswith("knee_angle_") and n not in KNEE_FLEXION_JOINTS
)
# Independent coordinates a retargeter or a pose sampler may set (the rest follow from them).
INDEPENDENT_JOINTS: tuple[str, ...] = tuple(n for n in JOINT_NAMES if n not in COUPLED_KNEE_JOINTS)

# The seven tracked bodies of the imitation reward and termination (paper Sec. II-B), pelvis first.
TRACKED_BODIES: tuple[str, ...] = ("pelvis", "tibia_l", "tibia_r", "talus_l", "talus_r", "toes_l", "toes_r")
FOOT_BODIES: tuple[str, ...] = ("talus_l", "talus_r", "toes_l", "toes_r")
HIP_FLEXION_JOINTS = ("hip_flexion_l", "hip_flexion_r")


def load_myoleg_spec() -> "mujoco.MjSpec":
    """A fresh, editable MjSpec of MyoLeg from the installed myo-sim package."""
    import myo_sim  # lazy: myo_sim loads mujoco; the env config (light) imports this module

    return myo_sim.load_spec("myolegs")


@lru_cache(maxsize=1)
def myoleg_model() -> "mujoco.MjModel":
    """The compiled stock MyoLeg (cached: treat as read-only)."""
    return load_myoleg_spec().compile()


def joint_qpos_indices(model: "mujoco.MjModel", names: tuple[str, ...] = JOINT_NAMES) -> np.ndarray:
    return np.array([model.jnt_qposadr[model.joint(n).id] for n in names], dtype=np.int64)


def joint_dof_indices(model: "mujoco.MjModel", names: tuple[str, ...] = JOINT_NAMES) -> np.ndarray:
    return np.array([model.jnt_dofadr[model.joint(n).id] for n in names], dtype=np.int64)


def body_indices(model: "mujoco.MjModel", names: tuple[str, ...] = TRACKED_BODIES) -> np.ndarray:
    return np.array([model.body(n).id for n in names], dtype=np.int64)


def knee_coupling_polynomials(model: "mujoco.MjModel") -> dict[str, tuple[str, np.ndarray]]:
    """For each coupled knee coordinate: (driving joint, polynomial coefficients c0..c4).

    MuJoCo's joint equality reads q1 = c0 + c1*q2 + c2*q2^2 + c3*q2^3 + c4*q2^4.
    """
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    out: dict[str, tuple[str, np.ndarray]] = {}
    for i in range(model.neq):
        if model.eq_type[i] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        q1 = model.joint(model.eq_obj1id[i]).name
        q2 = model.joint(model.eq_obj2id[i]).name
        out[q1] = (q2, model.eq_data[i, :5].copy())
    return out


def coupled_knee_values(knee_angle: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """Evaluate a knee coupling polynomial (MuJoCo's joint-equality convention)."""
    return np.polynomial.polynomial.polyval(np.asarray(knee_angle), coeffs)


# The 22 sagittal hip muscles of the paper's muscle-saving term (Sec. "Stage 2", mean activation
# of the 22 sagittal hip muscles): per side the 5 hip flexors and 6 hip extensors of MyoLeg, i.e.
# the muscles whose main action at the hip is flexion/extension. Left out: the adductors
# (addbrev/addlong/addmag*, grac) and gluteus medius/minimus, piriformis, whose main action is
# ab/adduction or rotation (moment arms at qpos0 in docs/model.md). Left side first.
_HIP_FLEXORS = ("iliacus", "psoas", "recfem", "sart", "tfl")
_HIP_EXTENSORS = ("glmax1", "glmax2", "glmax3", "bflh", "semimem", "semiten")
SAGITTAL_HIP_MUSCLES: tuple[str, ...] = tuple(f"{m}_{s}" for s in ("l", "r") for m in _HIP_FLEXORS + _HIP_EXTENSORS)
HIP_FLEXOR_MUSCLES: tuple[str, ...] = tuple(f"{m}_{s}" for s in ("l", "r") for m in _HIP_FLEXORS)
HIP_EXTENSOR_MUSCLES: tuple[str, ...] = tuple(f"{m}_{s}" for s in ("l", "r") for m in _HIP_EXTENSORS)
NUM_MUSCLES = 80


def muscle_names(model: "mujoco.MjModel") -> tuple[str, ...]:
    """Names of the model's muscle actuators in actuator order (MyoLeg's 80 come first)."""
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    return tuple(
        model.actuator(i).name for i in range(model.nu) if model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_MUSCLE
    )


def actuator_indices(model: "mujoco.MjModel", names: tuple[str, ...]) -> np.ndarray:
    return np.array([model.actuator(n).id for n in names], dtype=np.int64)
