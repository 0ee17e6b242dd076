"""BVH motion capture files -> SMPL-layout joint positions (T, 24, 3), metres, z-up.

Handles the conventions met in CMU conversions (see ../shared/mocap/MANIFEST.tsv):
- cgspeed (MotionBuilder- and 3dsMax-friendly): y-up, lengths in CMU ASF units (inches / 0.45,
  i.e. 0.05644 m per unit), joints Hips/LeftUpLeg/LeftLeg/LeftFoot/LeftToeBase or
  Hips/LeftHip/LeftKnee/LeftAnkle/LeftToe.
- imusim (ASF/AMC -> BVH): y-up, centimetres, ASF bone names root/lfemur/ltibia/lfoot/ltoes, root
  position channels absolute (the ROOT OFFSET equals frame 0).
- Blender rigs (e.g. ReActIdle): metres, thigh.L/shin.L/foot.L, toe tip only as an End Site.
The length unit is not written in a BVH file, so it is inferred from the rest-pose leg
(hip-to-ankle) length, which for adults is 0.75-0.95 m; `unit=` overrides it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uniexo.errors import InputError
from uniexo.motion.skeleton import NUM_SMPL_JOINTS, SMPL_INDEX, SMPL_PARENTS
from uniexo.motion.transforms import Y_UP_TO_Z_UP, euler_to_matrix

# Metres per file unit for the units met in practice.
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
TYPICAL_HIP_TO_ANKLE_M = 0.83
_PLAUSIBLE_HIP_TO_ANKLE_M = (0.45, 1.3)
# Motion capture runs at 1000 Hz at most; slower than 1 fps is a corrupt header (checked before allocating frames).
MIN_FRAME_TIME_S, MAX_FRAME_TIME_S = 1.0e-3, 1.0

# SMPL joint -> BVH joint names (normalised: lower case, alphanumerics only), first present wins.
_ALIASES: dict[str, tuple[str, ...]] = {
    "left_hip": ("leftupleg", "lefthip", "lfemur", "leftthigh", "thighl", "lthigh", "leftupperleg", "lhip", "lupleg"),
    "right_hip": (
        "rightupleg",
        "righthip",
        "rfemur",
        "rightthigh",
        "thighr",
        "rthigh",
        "rightupperleg",
        "rhip",
        "rupleg",
    ),
    "left_knee": ("leftleg", "leftknee", "ltibia", "leftshin", "shinl", "lshin", "leftlowerleg", "lknee", "lleg"),
    "right_knee": ("rightleg", "rightknee", "rtibia", "rightshin", "shinr", "rshin", "rightlowerleg", "rknee", "rleg"),
    "left_ankle": ("leftfoot", "leftankle", "lfoot", "footl", "lankle"),
    "right_ankle": ("rightfoot", "rightankle", "rfoot", "footr", "rankle"),
    "left_foot": ("lefttoebase", "lefttoe", "ltoes", "lefttoes", "toel", "ltoe", "ltoebase"),
    "right_foot": ("righttoebase", "righttoe", "rtoes", "righttoes", "toer", "rtoe", "rtoebase"),
    "spine1": ("lowerback", "spine", "abdomen", "spine1"),
    "spine2": ("spine1", "upperback", "chest", "spine001", "spine2"),
    "spine3": ("spine2", "thorax", "chest2", "upperchest", "spine3"),
    "neck": ("neck", "lowerneck", "neck1"),
    "head": ("head", "upperneck", "face"),
    "left_collar": ("leftcollar", "lclavicle", "leftshoulder", "shoulderl", "lcollar"),
    "right_collar": ("rightcollar", "rclavicle", "rightshoulder", "shoulderr", "rcollar"),
    "left_shoulder": ("leftarm", "lhumerus", "upperarml", "leftupperarm", "leftuparm", "leftshoulder", "lshoulder"),
    "right_shoulder": (
        "rightarm",
        "rhumerus",
        "upperarmr",
        "rightupperarm",
        "rightuparm",
        "rightshoulder",
        "rshoulder",
    ),
    "left_elbow": ("leftforearm", "leftelbow", "lradius", "forearml", "lelbow", "leftlowerarm"),
    "right_elbow": ("rightforearm", "rightelbow", "rradius", "forearmr", "relbow", "rightlowerarm"),
    "left_wrist": ("leftwrist", "lwrist", "lefthand", "handl", "lhand"),
    "right_wrist": ("rightwrist", "rwrist", "righthand", "handr", "rhand"),
    "left_hand": ("lhand", "leftfingerbase", "lefthandindex1", "lfingers", "lefthandend"),
    "right_hand": ("rhand", "rightfingerbase", "righthandindex1", "rfingers", "righthandend"),
}
_REQUIRED = ("left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle")


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    channel_start: int = 0
    end_site: np.ndarray | None = None  # offset of an End Site child, if any


@dataclass
class BvhMotion:
    joints: list[BvhJoint]
    frame_time: float
    data: np.ndarray  # (T, total channels), file units and degrees

    @property
    def fps(self) -> float:
        """1 / Frame Time, snapped to the integer rate it was written from (0.008333 s -> 120 Hz)."""
        fps = 1.0 / self.frame_time
        return float(round(fps)) if abs(fps - round(fps)) < 1e-3 * fps else fps


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def parse_bvh(path: str | Path) -> BvhMotion:
    """Parse HIERARCHY and MOTION with any channel order; raise InputError naming the field."""
    path = Path(path)
    try:
        text = path.read_text(errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(path, f"cannot read BVH file: {exc}") from exc
    head, sep, motion = _split_motion(text)
    if not sep:
        raise InputError(path, "no MOTION section (truncated or not a BVH file)", field="MOTION")
    joints = _parse_hierarchy(path, head)
    nch = sum(len(j.channels) for j in joints)
    lines = [ln for ln in motion.splitlines() if ln.strip()]
    frames_line = lines[0] if lines else ""
    m = re.match(r"\s*Frames:\s*(\S+)\s*$", frames_line)
    if not m:
        raise InputError(path, f"expected 'Frames: N' after MOTION, got {frames_line[:40]!r}", field="Frames")
    try:
        n_frames = int(m.group(1))
    except ValueError:
        raise InputError(path, f"frame count {m.group(1)!r} is not an integer", field="Frames") from None
    ft_line = lines[1] if len(lines) > 1 else ""
    m = re.match(r"\s*Frame\s+Time:\s*(\S+)\s*$", ft_line)
    if not m:
        raise InputError(path, f"expected 'Frame Time: dt' after Frames, got {ft_line[:40]!r}", field="Frame Time")
    try:
        frame_time = float(m.group(1))
    except ValueError:
        raise InputError(path, f"frame time {m.group(1)!r} is not a number", field="Frame Time") from None
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise InputError(
            path,
            f"frame time must be positive, got {frame_time!r} "
            f"(fps would be {0 if frame_time == 0 else 1 / frame_time})",
            field="Frame Time",
        )
    if not MIN_FRAME_TIME_S <= frame_time <= MAX_FRAME_TIME_S:
        raise InputError(
            path,
            f"implausible frame time {frame_time!r} s ({1 / frame_time:.4g} fps): expected "
            f"{MIN_FRAME_TIME_S:g} .. {MAX_FRAME_TIME_S:g} s (1000 .. 1 fps)",
            field="Frame Time",
        )
    if n_frames < 2:
        raise InputError(path, f"a clip needs at least 2 frames, got Frames: {n_frames}", field="Frames")
    rows = lines[2:]
    if len(rows) < n_frames:
        raise InputError(
            path, f"MOTION block truncated: header says {n_frames} frames, file has {len(rows)}", field="MOTION"
        )
    if len(rows) > n_frames:
        raise InputError(path, f"MOTION block has {len(rows)} frame lines, header says {n_frames}", field="Frames")
    data = np.empty((n_frames, nch))
    for i, row in enumerate(rows):
        tokens = row.split()
        if len(tokens) != nch:
            raise InputError(
                path,
                f"frame {i} has {len(tokens)} values, the hierarchy declares {nch} channels",
                field=f"MOTION frame {i}",
            )
        try:
            data[i] = np.array(tokens, dtype=np.float64)
        except ValueError:
            raise InputError(path, f"frame {i} has a non-numeric value", field=f"MOTION frame {i}") from None
    if not np.all(np.isfinite(data)):
        f, c = np.argwhere(~np.isfinite(data))[0]
        raise InputError(
            path, f"non-finite value (NaN/inf) at frame {f}, channel {c} ({_channel_name(joints, c)})", field="MOTION"
        )
    return BvhMotion(joints, frame_time, data)


def _split_motion(text: str) -> tuple[str, str, str]:
    m = re.search(r"^\s*MOTION\s*$", text, flags=re.MULTILINE)
    if not m:
        return text, "", ""
    return text[: m.start()], "MOTION", text[m.end() :]


def _channel_name(joints: list[BvhJoint], c: int) -> str:
    for j in joints:
        if j.channel_start <= c < j.channel_start + len(j.channels):
            return f"{j.name}.{j.channels[c - j.channel_start]}"
    return "?"


def _parse_hierarchy(path: Path, head: str) -> list[BvhJoint]:
    tokens = head.split()
    if not tokens or tokens[0] != "HIERARCHY":
        raise InputError(path, "file does not start with HIERARCHY", field="HIERARCHY")
    joints: list[BvhJoint] = []
    stack: list[int] = []  # joint index per open brace; -2 for End Site
    pending: tuple[str, int] | None = None  # (name, parent) awaiting '{'
    nch = 0
    i = 1
    try:
        while i < len(tokens):
            tok = tokens[i]
            if tok in ("ROOT", "JOINT"):
                if tok == "ROOT" and joints:
                    raise InputError(path, "more than one ROOT", field="HIERARCHY")
                parent = next((s for s in reversed(stack) if s >= 0), -1)
                pending = (tokens[i + 1], parent)
                i += 2
            elif tok == "End":
                if tokens[i + 1] != "Site":
                    raise InputError(path, f"expected 'End Site', got 'End {tokens[i + 1]}'", field="HIERARCHY")
                pending = ("__end__", stack[-1] if stack else -1)
                i += 2
            elif tok == "{":
                if pending is None:
                    raise InputError(path, "unexpected '{'", field="HIERARCHY")
                name, parent = pending
                if name == "__end__":
                    stack.append(-2 - parent)  # encodes the owning joint
                else:
                    joints.append(BvhJoint(name, parent, np.zeros(3)))
                    stack.append(len(joints) - 1)
                pending = None
                i += 1
            elif tok == "}":
                if not stack:
                    raise InputError(path, "unbalanced '}'", field="HIERARCHY")
                stack.pop()
                i += 1
            elif tok == "OFFSET":
                off = np.array([float(t) for t in tokens[i + 1 : i + 4]])
                if off.shape != (3,) or not np.all(np.isfinite(off)):
                    raise InputError(path, "OFFSET needs 3 finite numbers", field="HIERARCHY")
                top = stack[-1]
                if top >= 0:
                    joints[top].offset = off
                else:
                    joints[-2 - top].end_site = off
                i += 4
            elif tok == "CHANNELS":
                n = int(tokens[i + 1])
                chans = tokens[i + 2 : i + 2 + n]
                valid = {f"{a}{k}" for a in "XYZ" for k in ("position", "rotation")}
                rot_axes = [c[0] for c in chans if c.endswith("rotation")]
                pos_axes = [c[0] for c in chans if c.endswith("position")]
                # an axis twice (Zrotation Zrotation) is no Euler order: refused here, naming the file and joint
                repeated = len(set(rot_axes)) != len(rot_axes) or len(set(pos_axes)) != len(pos_axes)
                if len(chans) != n or any(c not in valid for c in chans) or repeated:
                    raise InputError(
                        path,
                        f"joint {joints[stack[-1]].name}: bad CHANNELS {' '.join(chans)}"
                        + (" (an axis repeated)" if repeated else ""),
                        field="CHANNELS",
                    )
                j = joints[stack[-1]]
                j.channels, j.channel_start = list(chans), nch
                nch += n
                i += 2 + n
            else:
                raise InputError(path, f"unexpected token {tok!r} in HIERARCHY", field="HIERARCHY")
    except InputError:
        raise
    except (IndexError, ValueError) as exc:
        raise InputError(path, f"malformed HIERARCHY ({exc.__class__.__name__}: {exc})", field="HIERARCHY") from None
    if stack:
        raise InputError(path, "HIERARCHY has unclosed braces", field="HIERARCHY")
    if not joints:
        raise InputError(path, "HIERARCHY declares no joints", field="HIERARCHY")
    return joints


def forward_kinematics(motion: BvhMotion) -> tuple[np.ndarray, np.ndarray]:
    """Global joint positions (T, J, 3) and rotations (T, J, 3, 3) in file units and axes.

    Translation channels of a joint replace its OFFSET when they are absolute (frame 0 near the
    OFFSET, as MotionBuilder writes the root) and add to it otherwise (Blender).
    """
    T = motion.data.shape[0]
    J = len(motion.joints)
    pos = np.zeros((T, J, 3))
    rot = np.zeros((T, J, 3, 3))
    for k, j in enumerate(motion.joints):
        ch = motion.data[:, j.channel_start : j.channel_start + len(j.channels)]
        rot_idx = [i for i, c in enumerate(j.channels) if c.endswith("rotation")]
        pos_idx = {c[0]: i for i, c in enumerate(j.channels) if c.endswith("position")}
        local = np.broadcast_to(j.offset, (T, 3)).copy()
        if pos_idx:
            tr = np.zeros((T, 3))
            for a, i in pos_idx.items():
                tr[:, "XYZ".index(a)] = ch[:, i]
            absolute = np.linalg.norm(j.offset) > 0 and np.linalg.norm(tr[0] - j.offset) < np.linalg.norm(tr[0])
            local = tr if absolute else local + tr
        if rot_idx:
            order = "".join(j.channels[i][0] for i in rot_idx)
            r_local = euler_to_matrix(order, np.deg2rad(ch[:, rot_idx]))
        else:
            r_local = np.broadcast_to(np.eye(3), (T, 3, 3))
        if j.parent < 0:
            pos[:, k] = local
            rot[:, k] = r_local
        else:
            pos[:, k] = pos[:, j.parent] + np.einsum("tij,tj->ti", rot[:, j.parent], local)
            rot[:, k] = rot[:, j.parent] @ r_local
    return pos, rot


def _rest_positions(motion: BvhMotion) -> np.ndarray:
    pos = np.zeros((len(motion.joints), 3))
    for k, j in enumerate(motion.joints):
        pos[k] = j.offset if j.parent < 0 else pos[j.parent] + j.offset
    return pos


def _map_layout(path: Path, motion: BvhMotion) -> dict[str, int]:
    """SMPL joint name -> BVH joint index (only joints found)."""
    by_name: dict[str, int] = {}
    for k, j in enumerate(motion.joints):
        by_name.setdefault(_norm(j.name), k)
    found: dict[str, int] = {"pelvis": 0}
    used = {0}
    for smpl in _REQUIRED + tuple(n for n in _ALIASES if n not in _REQUIRED):
        for alias in _ALIASES[smpl]:
            k = by_name.get(alias)
            if k is not None and k not in used:
                found[smpl] = k
                used.add(k)
                break
    missing = [n for n in _REQUIRED if n not in found]
    if missing:
        names = ", ".join(j.name for j in motion.joints[:30])
        raise InputError(path, f"unknown joint layout: no joint for {missing} among [{names}]", field="HIERARCHY")
    return found


def infer_unit(path: Path, motion: BvhMotion, layout: dict[str, int]) -> tuple[str, float]:
    """Pick the unit that makes the rest-pose hip-to-ankle length adult-sized."""
    rest = _rest_positions(motion)
    legs = []
    for side in ("left", "right"):
        h, k, a = (rest[layout[f"{side}_{p}"]] for p in ("hip", "knee", "ankle"))
        legs.append(np.linalg.norm(k - h) + np.linalg.norm(a - k))
    length = float(np.mean(legs))
    if length <= 0:
        raise InputError(path, "rest-pose legs have zero length", field="OFFSET")
    name = min(UNITS, key=lambda u: abs(np.log(length * UNITS[u] / TYPICAL_HIP_TO_ANKLE_M)))
    metres = length * UNITS[name]
    lo, hi = _PLAUSIBLE_HIP_TO_ANKLE_M
    if not lo <= metres <= hi:
        raise InputError(
            path,
            f"rest-pose hip-to-ankle length {length:.3g} file units fits no known unit "
            f"({', '.join(UNITS)}); pass unit=",
            field="OFFSET",
        )
    return name, UNITS[name]


def load_bvh(path: str | Path, *, unit: str | None = None) -> tuple[np.ndarray, float, dict]:
    """Read a BVH file -> (joints (T, 24, 3) metres z-up, fps, meta)."""
    path = Path(path)
    motion = parse_bvh(path)
    layout = _map_layout(path, motion)
    if unit is None:
        unit, scale = infer_unit(path, motion, layout)
    elif unit in UNITS:
        scale = UNITS[unit]
    else:
        raise InputError(path, f"unit {unit!r} is not one of {sorted(UNITS)}", field="unit")
    pos, rot = forward_kinematics(motion)
    T = pos.shape[0]
    out = np.full((T, NUM_SMPL_JOINTS, 3), np.nan)
    for smpl, k in layout.items():
        out[:, SMPL_INDEX[smpl]] = pos[:, k]
    for side in ("left", "right"):
        toe = SMPL_INDEX[f"{side}_foot"]
        if np.isnan(out[0, toe, 0]):
            ankle = motion.joints[layout[f"{side}_ankle"]]
            if ankle.end_site is None:
                raise InputError(
                    path,
                    f"unknown joint layout: no toe joint or End Site below the {side} ankle ({ankle.name})",
                    field="HIERARCHY",
                )
            k = layout[f"{side}_ankle"]
            out[:, toe] = pos[:, k] + np.einsum("tij,j->ti", rot[:, k], ankle.end_site)
    _fill_upper_body(out)
    out = np.einsum("ij,tkj->tki", Y_UP_TO_Z_UP, out * scale)
    meta = {
        "unit": unit,
        "metres_per_unit": scale,
        "bvh_joints": [j.name for j in motion.joints],
        "layout": {s: motion.joints[k].name for s, k in layout.items()},
    }
    return out, motion.fps, meta


def _fill_upper_body(out: np.ndarray) -> None:
    """Joints without a BVH counterpart: spine points between pelvis and neck, others at their parent.

    The retargeter uses only the legs and the pelvis/spine direction, so these stay rough.
    """
    P, N, H = SMPL_INDEX["pelvis"], SMPL_INDEX["neck"], SMPL_INDEX["head"]
    missing = lambda i: np.isnan(out[0, i, 0])  # noqa: E731
    if missing(N):
        hips_mid = 0.5 * (out[:, SMPL_INDEX["left_hip"]] + out[:, SMPL_INDEX["right_hip"]])
        out[:, N] = out[:, H] if not missing(H) else out[:, P] + 5.0 * (out[:, P] - hips_mid)
    for k, name in enumerate(("spine1", "spine2", "spine3")):
        i = SMPL_INDEX[name]
        if missing(i):
            out[:, i] = out[:, P] + (k + 1) / 4.0 * (out[:, N] - out[:, P])
    if missing(H):
        out[:, H] = out[:, N] + 0.3 * (out[:, N] - out[:, SMPL_INDEX["spine3"]])
    for i in range(NUM_SMPL_JOINTS):
        if missing(i):
            out[:, i] = out[:, SMPL_PARENTS[i]]
