"""The bilateral hip exoskeleton (paper Sec. "Device design and electronics"), composed onto MyoLeg.

No CAD is available, so the device is built from primitive geoms whose sizes and masses are the
`ExoGeometry` fields below (4.23 kg in all). Kinematic chain per side, all bodies under the pelvis:

    pelvis ─(rigid)─ exo_belt ─[exo_flexion_<s>: hinge, coaxial with hip_flexion_<s>]─ exo_motor_<s>
           ─[exo_abduction_<s>: passive hinge just below the motor]─ exo_link_<s>
           ─[exo_slide_<s>: passive slide along the link]─ exo_cuff_<s> ═(soft connect)═ femur_<s>

Why this attachment: the exo's ab/adduction axis sits lateral of the hip, not through the hip
centre, so a rigid cuff would lock hip ab/adduction. The flexion hinge, the ab/adduction hinge and
the slide give the cuff point three free coordinates; a soft `connect` equality (3 rows, compliant
solref/solimp) then ties the cuff point to a point on the lateral thigh. The femur keeps all three
hip rotations; the exo follows it. Because the exo flexion axis is the hip flexion axis, the motor
torque reaches the femur as the same moment about the same line (through the cuff force).

Frames: MyoLeg's pelvis frame is OpenSim's (x anterior, y superior, z to the right). Both hip
flexion axes point along +z of their femur frames, so positive exo_flexion (and positive motor
torque) is hip flexion on both sides, like hip_flexion_l/_r. Exo geoms never collide (contype 0,
conaffinity 0): the device adds no contacts to the solver.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import mujoco

SIDES = ("l", "r")  # left first, like myoleg.HIP_FLEXION_JOINTS
BELT_BODY = "exo_belt"
EXO_FLEXION_JOINTS = tuple(f"exo_flexion_{s}" for s in SIDES)
EXO_ABDUCTION_JOINTS = tuple(f"exo_abduction_{s}" for s in SIDES)
EXO_SLIDE_JOINTS = tuple(f"exo_slide_{s}" for s in SIDES)
EXO_JOINTS = EXO_FLEXION_JOINTS + EXO_ABDUCTION_JOINTS + EXO_SLIDE_JOINTS
EXO_ACTUATORS = tuple(f"exo_motor_{s}" for s in SIDES)
EXO_CUFF_EQUALITIES = tuple(f"exo_cuff_{s}" for s in SIDES)
EXO_BODIES = (BELT_BODY,) + tuple(f"exo_{part}_{s}" for s in SIDES for part in ("motor", "link", "cuff"))

# Colours: anodised blue frame, orange motors; neither appears in MyoLeg (bone white, muscle red).
FRAME_RGBA = (0.10, 0.45, 0.95, 1.0)
MOTOR_RGBA = (1.00, 0.55, 0.05, 1.0)
STRAP_RGBA = (0.10, 0.45, 0.95, 0.45)


@dataclass(frozen=True)
class ExoGeometry:
    """Sizes (m, half-extents as MuJoCo takes them) and masses (kg) of the device's parts.

    Mass split of the 4.23 kg device: belt 1.23 (lumbar pad with the Raspberry Pi 5, battery and
    CAN boards 0.55, two hip plates 0.25 each, front strap 0.18), two motor housings 0.90 each
    (MyActuator X8-25 about 0.71 kg plus flange and bolts), two thigh links 0.40 each with cuffs
    0.20 each.
    """

    # belt (rigid on the pelvis)
    belt_pad_mass: float = 0.55
    belt_pad_half: tuple[float, float, float] = (0.02, 0.06, 0.17)  # x (thickness), y (height), z (width)
    belt_pad_gap: float = 0.01  # behind the sacrum's posterior surface
    hip_plate_mass: float = 0.25
    hip_plate_half: tuple[float, float, float] = (0.13, 0.05, 0.005)  # pad to front strap, belt to motor
    front_strap_mass: float = 0.18
    front_strap_half: tuple[float, float, float] = (0.01, 0.025, 0.17)
    belt_height: float = 0.075  # belt centre above the hip centres (iliac crest level)
    # motor housing (rotates with the exo flexion hinge; axisymmetric about it)
    motor_mass: float = 0.90  # housing 0.80 + output bracket down to the abduction hinge 0.10
    motor_radius: float = 0.049  # X8-25 is about 98 mm across
    motor_half_length: float = 0.03
    motor_lateral: float = 0.14  # motor centre from the hip centre, along the flexion axis
    # thigh link: ab/adduction hinge just below the motor, then a bar down the lateral thigh
    link_mass: float = 0.40  # bar 0.35 + abduction knuckle 0.05
    abduction_drop: float = 0.07  # abduction hinge below the motor centre
    link_radius: float = 0.012
    # cuff on the lateral thigh, tied to the femur by the soft connect
    cuff_mass: float = 0.20
    cuff_drop: float = 0.20  # cuff point below the hip centre
    cuff_lateral: float = 0.10  # cuff plate lateral of the thigh axis (thigh surface)
    cuff_plate_half: tuple[float, float, float] = (0.04, 0.035, 0.006)
    strap_radius: float = 0.085
    strap_half_height: float = 0.025

    @property
    def belt_mass(self) -> float:
        return self.belt_pad_mass + 2 * self.hip_plate_mass + self.front_strap_mass

    @property
    def total_mass(self) -> float:
        return self.belt_mass + 2 * (self.motor_mass + self.link_mass + self.cuff_mass)


@dataclass(frozen=True)
class HipFrame:
    """One hip's flexion axis in the pelvis frame: a point on it (the hip centre) and its direction."""

    centre: np.ndarray
    axis: np.ndarray


def hip_frames(model: "mujoco.MjModel") -> dict[str, HipFrame]:
    """Hip flexion axes of a compiled MyoLeg, expressed in the pelvis frame, keyed by side."""
    from scipy.spatial.transform import Rotation  # lazy: scipy is slow; the env config (light) imports this module

    out = {}
    for s in SIDES:
        femur = model.body(f"femur_{s}")
        if model.body(int(femur.parentid[0])).name != "pelvis":
            raise ValueError(f"femur_{s} is not a child of pelvis")
        joint = model.joint(f"hip_flexion_{s}")
        rot = Rotation.from_quat(np.roll(femur.quat, -1))  # femur frame -> pelvis frame
        centre = femur.pos + rot.apply(joint.pos)
        axis = rot.apply(joint.axis)
        out[s] = HipFrame(centre=np.asarray(centre, float), axis=axis / np.linalg.norm(axis))
    return out


def _axis_quat(z_dir: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion rotating local +z onto `z_dir` (for cylinders/capsules along an axis)."""
    from scipy.spatial.transform import Rotation  # lazy: scipy is slow; the env config (light) imports this module

    z_dir = np.asarray(z_dir, float) / np.linalg.norm(z_dir)
    rot, _ = Rotation.align_vectors([z_dir], [[0.0, 0.0, 1.0]])
    return np.roll(rot.as_quat(), 1)


def _exo_joint(body: "mujoco.MjsBody", name: str, jtype, axis, damping: float) -> None:
    """An unlimited exo joint at the body origin (the cuff connect bounds it), damped, no armature."""
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    j = body.add_joint()
    j.name = name
    j.type = jtype
    j.axis = np.asarray(axis, float)
    j.pos = np.zeros(3)
    j.damping = [damping, 0.0, 0.0]
    j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    j.armature = 0.0
    j.frictionloss = 0.0


def _geom(body: "mujoco.MjsBody", name: str, gtype, size, pos, mass: float, rgba, quat=None) -> None:
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    g = body.add_geom()
    g.name = name
    g.type = gtype
    g.size = np.array(list(size) + [0.0] * (3 - len(size)))
    g.pos = np.asarray(pos, float)
    if quat is not None:
        g.quat = np.asarray(quat, float)
    g.mass = mass
    g.rgba = np.asarray(rgba, float)
    g.contype = 0
    g.conaffinity = 0
    g.group = 1
    assert g.type in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE)


def add_exoskeleton(
    spec: "mujoco.MjSpec",
    hips: dict[str, HipFrame],
    geo: ExoGeometry,
    *,
    tau_max: float,
    tau_peak: float,
    cuff_solref: tuple[float, float],
    cuff_solimp: tuple[float, float, float, float, float],
    joint_damping: float = 0.0,
) -> None:
    """Add the device's bodies, joints, cuff constraints and two motors to a MyoLeg spec, in place.

    `hips` comes from `hip_frames` on the compiled stock model (the spec alone has no resolved
    frames). Requires the pelvis frame to be OpenSim's (x anterior, y up, z right), which holds for
    myo-sim's MyoLeg.
    """
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    pelvis = spec.body("pelvis")
    if pelvis is None:
        raise ValueError("spec has no body 'pelvis'")
    if spec.body(BELT_BODY) is not None:
        raise ValueError("spec already carries the exoskeleton")
    up, fwd = np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    box, cyl, cap = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE

    # Belt: a rigid child of the pelvis (no joint), origin = pelvis origin, same orientation.
    belt = pelvis.add_body()
    belt.name = BELT_BODY
    hip_y = float(np.mean([h.centre[1] for h in hips.values()]))
    belt_y = hip_y + geo.belt_height
    sacrum_back = -0.16  # posterior extent of MyoLeg's sacrum/pelvis meshes in the pelvis frame
    _geom(
        belt,
        "exo_belt_pad",
        box,
        geo.belt_pad_half,
        (sacrum_back - geo.belt_pad_gap - geo.belt_pad_half[0], belt_y, 0.0),
        geo.belt_pad_mass,
        FRAME_RGBA,
    )
    _geom(
        belt, "exo_belt_front", box, geo.front_strap_half, (0.07, belt_y - 0.02, 0.0), geo.front_strap_mass, STRAP_RGBA
    )

    for s in SIDES:
        h = hips[s]
        # lateral = along the flexion axis, pointing away from the body midline
        lateral = h.axis * np.sign(h.axis[2] * h.centre[2])
        motor_pos = h.centre + geo.motor_lateral * lateral
        hip_plate_pos = (
            np.array([-0.06, belt_y - 0.035, 0.0])
            + (np.dot(motor_pos, lateral) - geo.motor_half_length - geo.hip_plate_half[2]) * lateral
        )
        _geom(belt, f"exo_hip_plate_{s}", box, geo.hip_plate_half, hip_plate_pos, geo.hip_plate_mass, FRAME_RGBA)

        # Motor housing on the exo flexion hinge, coaxial with the hip flexion axis.
        motor = belt.add_body()
        motor.name = f"exo_motor_{s}"
        motor.pos = motor_pos
        _geom(
            motor,
            f"exo_motor_housing_{s}",
            cyl,
            (geo.motor_radius, geo.motor_half_length),
            (0, 0, 0),
            geo.motor_mass - 0.10,
            MOTOR_RGBA,
            quat=_axis_quat(h.axis),
        )
        gap = geo.abduction_drop - geo.motor_radius
        _geom(
            motor,
            f"exo_motor_bracket_{s}",
            box,
            (0.02, 0.5 * gap + 0.01, 0.012),
            -(geo.motor_radius + 0.5 * gap) * up,
            0.10,
            FRAME_RGBA,
        )
        _exo_joint(motor, f"exo_flexion_{s}", mujoco.mjtJoint.mjJNT_HINGE, h.axis, joint_damping)

        # Thigh link on the passive ab/adduction hinge just below the motor (axis anterior). It runs
        # down to the cuff plate on the lateral thigh surface.
        abd_pos = motor_pos - geo.abduction_drop * up
        strap_pos = h.centre - geo.cuff_drop * up  # on the femur's long axis: the connect point
        plate_pos = strap_pos + geo.cuff_lateral * lateral
        link_dir = (plate_pos - abd_pos) / np.linalg.norm(plate_pos - abd_pos)
        link = motor.add_body()
        link.name = f"exo_link_{s}"
        link.pos = abd_pos - motor_pos
        _exo_joint(link, f"exo_abduction_{s}", mujoco.mjtJoint.mjJNT_HINGE, fwd, joint_damping)
        bar_len = float(np.linalg.norm(plate_pos - abd_pos))
        _geom(
            link,
            f"exo_link_bar_{s}",
            cap,
            (geo.link_radius, 0.5 * bar_len),
            0.5 * bar_len * link_dir,
            geo.link_mass - 0.05,
            FRAME_RGBA,
            quat=_axis_quat(link_dir),
        )
        _geom(
            link, f"exo_abduction_knuckle_{s}", cyl, (0.016, 0.025), (0, 0, 0), 0.05, MOTOR_RGBA, quat=_axis_quat(fwd)
        )

        # Cuff on a slide along the link. Its origin is the strap centre on the thigh's long axis:
        # the strap wraps the thigh, so the cuff force acts through the femur shaft and puts no
        # moment about it (a point on the lateral surface would twist the hip in rotation).
        cuff = link.add_body()
        cuff.name = f"exo_cuff_{s}"
        cuff.pos = strap_pos - abd_pos
        _exo_joint(cuff, f"exo_slide_{s}", mujoco.mjtJoint.mjJNT_SLIDE, link_dir, joint_damping)
        _geom(
            cuff,
            f"exo_cuff_plate_{s}",
            box,
            geo.cuff_plate_half,
            plate_pos - strap_pos,
            0.6 * geo.cuff_mass,
            FRAME_RGBA,
            quat=_axis_quat(lateral),
        )
        _geom(
            cuff,
            f"exo_cuff_strap_{s}",
            cyl,
            (geo.strap_radius, geo.strap_half_height),
            (0, 0, 0),
            0.4 * geo.cuff_mass,
            STRAP_RGBA,
            quat=_axis_quat(up),
        )

        eq = spec.add_equality()
        eq.name = f"exo_cuff_{s}"
        eq.type = mujoco.mjtEq.mjEQ_CONNECT
        eq.objtype = mujoco.mjtObj.mjOBJ_BODY
        eq.name1 = f"exo_cuff_{s}"
        eq.name2 = f"femur_{s}"
        eq.data = np.zeros(11)  # anchor in the cuff frame: its origin, the strap centre
        eq.solref = np.asarray(cuff_solref, float)
        eq.solimp = np.asarray(cuff_solimp, float)

    for s in SIDES:  # actuators after all bodies, left then right
        act = spec.add_actuator()
        act.name = f"exo_motor_{s}"
        act.set_to_motor()
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.target = f"exo_flexion_{s}"
        act.gear = np.array([1.0, 0, 0, 0, 0, 0])
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = np.array([-tau_max, tau_max])
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = np.array([-tau_peak, tau_peak])


@dataclass(frozen=True)
class ExoSideKinematics:
    """One side's exo chain at qpos0, in the pelvis frame, for the closed-form pose solve.

    basis rows: e_x (abduction axis), e_y, e_z (flexion axis); motor: a point on the flexion axis;
    a, c, u: abduction anchor - motor, strap centre - abduction anchor, slide direction, all in
    the basis (x components are zero by construction); femur_anchor: the strap centre in the femur
    frame (the connect's second anchor).
    """

    basis: np.ndarray
    motor: np.ndarray
    a: np.ndarray
    c: np.ndarray
    u: np.ndarray
    femur_anchor: np.ndarray


def exo_kinematics(model: "mujoco.MjModel") -> dict[str, ExoSideKinematics]:
    """Extract the per-side chain constants from a compiled model that carries the exo."""
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    pelvis = model.body("pelvis").id
    rot_p, pos_p = data.xmat[pelvis].reshape(3, 3), data.xpos[pelvis]

    def to_pelvis(p):
        return rot_p.T @ (p - pos_p)

    out = {}
    for s in SIDES:
        jf, ja, js = (model.joint(f"exo_{k}_{s}").id for k in ("flexion", "abduction", "slide"))
        ez, ex = rot_p.T @ data.xaxis[jf], rot_p.T @ data.xaxis[ja]
        if abs(float(ez @ ex)) > 1e-6:
            raise ValueError(f"exo_abduction_{s} axis is not orthogonal to exo_flexion_{s}")
        basis = np.stack([ex, np.cross(ez, ex), ez])
        motor = to_pelvis(data.xanchor[jf])
        abd = to_pelvis(data.xanchor[ja])
        strap = to_pelvis(data.xpos[model.body(f"exo_cuff_{s}").id])
        a, c, u = basis @ (abd - motor), basis @ (strap - abd), basis @ (rot_p.T @ data.xaxis[js])
        if max(abs(a[0]), abs(c[0]), abs(u[0])) > 1e-6:
            raise ValueError(f"exo chain {s} leaves the plane normal to the abduction axis")
        anchor = model.equality(f"exo_cuff_{s}").data[3:6].copy()
        out[s] = ExoSideKinematics(basis=basis, motor=motor, a=a, c=c, u=u, femur_anchor=anchor)
    return out


def _xp(x):
    if type(x).__module__.startswith("torch"):
        import torch  # lazy: free here (x is a torch tensor); this module must not load torch

        return torch
    return np


def solve_exo_joints(kin: ExoSideKinematics, strap_in_pelvis):
    """Exo (flexion, abduction, slide) that put the cuff's strap centre at `strap_in_pelvis`.

    Closed form, batched over leading dims, numpy or torch (same module out as in): flexion is the
    strap point's angle about the (shared) flexion axis, the slide matches the distance from the
    abduction hinge, the abduction the remaining angle about it. Use it to start an episode with
    the exo consistent with the human pose (the cuff connect would otherwise snap at reset).
    """
    xp = _xp(strap_in_pelvis)
    if xp is np:
        B, M, a, c, u = kin.basis, kin.motor, kin.a, kin.c, kin.u
    else:
        kw = {"dtype": strap_in_pelvis.dtype, "device": strap_in_pelvis.device}
        B, M, a, c, u = (xp.as_tensor(v, **kw) for v in (kin.basis, kin.motor, kin.a, kin.c, kin.u))
    r = (strap_in_pelvis - M) @ B.T  # in the chain basis
    rx, ry, rz = r[..., 0], r[..., 1], r[..., 2]
    flexion = xp.arctan2(rx, -ry) if xp is np else xp.atan2(rx, -ry)
    rho = xp.sqrt(rx * rx + ry * ry)
    wy, wz = -rho - a[1], rz - a[2]
    cu = c[1] * u[1] + c[2] * u[2]
    disc = cu * cu + (wy * wy + wz * wz) - (c[1] ** 2 + c[2] ** 2)
    disc = xp.clip(disc, 0.0, None) if xp is np else xp.clamp(disc, min=0.0)
    slide = -cu + xp.sqrt(disc)
    vy, vz = c[1] + slide * u[1], c[2] + slide * u[2]
    cross, dot = vy * wz - vz * wy, vy * wy + vz * wz
    abduction = xp.arctan2(cross, dot) if xp is np else xp.atan2(cross, dot)
    return flexion, abduction, slide


def strap_points_in_pelvis(
    model: "mujoco.MjModel", data: "mujoco.MjData", kin: dict[str, ExoSideKinematics]
) -> dict[str, np.ndarray]:
    """Where each femur carries its strap centre, in the pelvis frame (needs data's kinematics)."""
    pelvis = model.body("pelvis").id
    rot_p, pos_p = data.xmat[pelvis].reshape(3, 3), data.xpos[pelvis]
    out = {}
    for s in SIDES:
        fb = model.body(f"femur_{s}").id
        world = data.xpos[fb] + data.xmat[fb].reshape(3, 3) @ kin[s].femur_anchor
        out[s] = rot_p.T @ (world - pos_p)
    return out


def set_exo_pose(model: "mujoco.MjModel", data: "mujoco.MjData") -> None:
    """Set the exo joints of `data` to match its human pose (in place; runs mj_kinematics)."""
    import mujoco  # lazy: mujoco is slow; the env config (light) imports this module

    kin = exo_kinematics(model)
    mujoco.mj_kinematics(model, data)
    straps = strap_points_in_pelvis(model, data, kin)
    for s in SIDES:
        values = solve_exo_joints(kin[s], straps[s])
        for name, v in zip((f"exo_flexion_{s}", f"exo_abduction_{s}", f"exo_slide_{s}"), values):
            data.qpos[model.jnt_qposadr[model.joint(name).id]] = float(v)
    mujoco.mj_kinematics(model, data)


def strap_in_pelvis_batched(pelvis_pos, pelvis_mat, femur_pos, femur_mat, femur_anchor):
    """Batched strap centres in the pelvis frame from world poses (numpy or torch).

    Shapes: positions (..., 3), rotation matrices (..., 3, 3) (MuJoCo's xmat reshaped), anchor (3,)
    (`ExoSideKinematics.femur_anchor`). Feed the result to `solve_exo_joints` at reset.
    """
    xp = _xp(femur_pos)
    if xp is not np:
        femur_anchor = xp.as_tensor(femur_anchor, dtype=femur_pos.dtype, device=femur_pos.device)
    world = femur_pos + (femur_mat @ femur_anchor[:, None])[..., 0]
    rel = world - pelvis_pos
    return (rel[..., None, :] @ pelvis_mat)[..., 0, :]  # R_p^T rel, as a row vector
