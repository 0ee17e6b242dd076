"""The imitation observation layout: the ONE table that fixes every observation size (paper Sec. II-C).

The paper gives only group totals (1357 = 471 proprioception + 886 reference, plus a 117-value
height scan). Where a total does not decompose uniquely, the choice made here is documented in
the table below, and `check_layout()` asserts the totals.

Frames: the *root frame* is the heading frame of MyoLeg's free-joint body ("Full Body"): origin at
the pelvis, rotated by the yaw of the root orientation only (so it is invariant to world heading
and keeps the tilt visible). "6D" is the first two columns of a rotation matrix. Tracked bodies are
`TRACKED_BODIES` (pelvis first); "pelvis-referenced" means (x_i - x_pelvis), as in Eq. (1). Units SI;
actuator forces are divided by each muscle's peak isometric force.

| group     | term                | size | content                                                                                       |
|-----------|---------------------|------|-----------------------------------------------------------------------------------------------|
| proprio   | foot_contacts       | 4    | touch sensors r_foot, r_toes, l_foot, l_toes > 1 N (0/1)                                       |
| proprio   | root_height_tilt    | 5    | pelvis height (1) + tilt quaternion = root orientation with its yaw removed (4, wxyz)          |
| proprio   | body_state          | 222  | 15 `OBS_BODIES` in the root frame: positions of the 14 non-pelvis bodies (42; the pelvis is the  |
|           |                     |      | origin), 6D orientations (90), linear velocities (45), angular velocities (45)                  |
| proprio   | tendon_state        | 160  | 80 muscle-tendon lengths (m) + their velocities (m/s)                                          |
| proprio   | actuator_forces     | 80   | muscle forces / peak isometric force                                                          |
| reference | tracking_error      | 84   | 7 tracked bodies: position errors (21), orientation errors as 6D of R^T R_ref (42), velocity   |
|           |                     |      | errors (21); vectors in the root frame; pelvis-referenced as in Eq. (1), except the pelvis row, |
|           |                     |      | which holds the pelvis's own (world) position / velocity error (its Eq. (1) row is always 0)    |
| reference | reference_pose      | 21   | reference tracked-body positions relative to the current pelvis, in the root frame (7 x 3)      |
| reference | future_frames       | 700  | 5 reference frames at +0.2, 0.4, 0.6, 0.8, 1.0 s, 140 each: 7 tracked-body positions relative  |
|           |                     |      | to the current pelvis (21), their 6D orientations (42) and velocities (21), all in the root     |
|           |                     |      | frame, joint angles (28), joint velocities (28); clamped at the clip's last frame               |
| reference | phase               | 1    | frame / (clip length - 1), in [0, 1]                                                          |
| reference | previous_action     | 80   | last muscle excitation sent (clamped to [0, 1])                                               |
| scan      | height_scan         | 117  | 13 x 9 grid at 0.1 m around the pelvis: pelvis height above the terrain under each point        |

Each group is one mjlab observation group of the env (`imitation_env_cfg`); rsl_rl concatenates
the groups a model reads (`obs_groups`). An expert reads proprio | reference | scan (471 + 886 +
117 = 1474, `concat_groups`); the encoder of the unified policy reads `reference`, the decoder
`proprio` and `scan`.
"""

from __future__ import annotations

from dataclasses import dataclass

from uniexo.model.myoleg import JOINT_NAMES, TRACKED_BODIES

# Bodies of the proprioceptive body state: the 7 tracked bodies first (in TRACKED_BODIES order, so
# the reward reads them as a slice), then the rigid upper body's torso and head (their poses in the
# heading frame carry the trunk lean) and the other 6 leg links.
OBS_BODIES: tuple[str, ...] = TRACKED_BODIES + (
    "torso",
    "head",
    "femur_r",
    "patella_r",
    "calcn_r",
    "femur_l",
    "patella_l",
    "calcn_l",
)
FOOT_SENSORS: tuple[str, ...] = ("r_foot", "r_toes", "l_foot", "l_toes")
NUM_MUSCLES = 80
NUM_FUTURE_FRAMES = 5
FUTURE_STEP_S = 0.20
SCAN_SHAPE = (13, 9)
SCAN_RESOLUTION_M = 0.1

_NB = len(TRACKED_BODIES)
_NJ = len(JOINT_NAMES)
FUTURE_FRAME_SIZE = _NB * (3 + 6 + 3) + 2 * _NJ


@dataclass(frozen=True)
class Term:
    group: str
    name: str
    size: int


LAYOUT: tuple[Term, ...] = (
    Term("proprio", "foot_contacts", len(FOOT_SENSORS)),
    Term("proprio", "root_height_tilt", 1 + 4),
    Term(
        "proprio",
        "body_state",
        3 * (len(OBS_BODIES) - 1) + 6 * len(OBS_BODIES) + 3 * len(OBS_BODIES) + 3 * len(OBS_BODIES),
    ),
    Term("proprio", "tendon_state", 2 * NUM_MUSCLES),
    Term("proprio", "actuator_forces", NUM_MUSCLES),
    Term("reference", "tracking_error", _NB * (3 + 6 + 3)),
    Term("reference", "reference_pose", _NB * 3),
    Term("reference", "future_frames", NUM_FUTURE_FRAMES * FUTURE_FRAME_SIZE),
    Term("reference", "phase", 1),
    Term("reference", "previous_action", NUM_MUSCLES),
    Term("scan", "height_scan", SCAN_SHAPE[0] * SCAN_SHAPE[1]),
)
GROUPS: tuple[str, ...] = ("proprio", "reference", "scan")
# Paper totals (Sec. II-C; o_ref, o_prop and o_scan of Eq. 6).
PAPER_SIZES = {"proprio": 471, "reference": 886, "scan": 117}


def group_size(group: str) -> int:
    return sum(t.size for t in LAYOUT if t.group == group)


def term_slices() -> dict[str, slice]:
    """Slice of each term in the concatenated actor observation (groups in `GROUPS` order)."""
    out: dict[str, slice] = {}
    i = 0
    for group in GROUPS:
        for t in LAYOUT:
            if t.group == group:
                out[t.name] = slice(i, i + t.size)
                i += t.size
    return out


def group_slices() -> dict[str, slice]:
    out: dict[str, slice] = {}
    i = 0
    for group in GROUPS:
        n = group_size(group)
        out[group] = slice(i, i + n)
        i += n
    return out


def concat_groups(obs):
    """proprio | reference | scan of an env observation dict (mjlab groups): the 1474-value vector."""
    import torch  # lazy: free (obs are tensors); the env config imports this module

    return torch.cat([obs[g] for g in GROUPS], dim=-1)


def split_observation(obs):
    """(reference, proprio, scan) views of an actor observation (..., 1474): encoder vs decoder input."""
    s = group_slices()
    return obs[..., s["reference"]], obs[..., s["proprio"]], obs[..., s["scan"]]


def check_layout() -> None:
    for group, expected in PAPER_SIZES.items():
        got = group_size(group)
        assert got == expected, f"observation group {group}: {got} values, paper says {expected}"
    assert group_size("proprio") + group_size("reference") == 1357


assert OBS_BODIES[: len(TRACKED_BODIES)] == TRACKED_BODIES and len(set(OBS_BODIES)) == 15
check_layout()
ACTOR_OBS_SIZE = sum(PAPER_SIZES.values())
