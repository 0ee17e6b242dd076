"""The synthetic motion set looks like human locomotion, measured the way one would measure mocap.

Contact, stance and sliding come from the joint positions alone (uniexo.motion.gait_events), never
from the generator's internal footstep plan.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uniexo.errors import InputError
from uniexo.motion import gait_events as ge
from uniexo.motion.skeleton import SMPL_INDEX
from uniexo.motion.synthetic import SyntheticConfig, generate_clip, generate_clips

FPS = 100.0
# Normative stance fractions (ranges as published, independent of the generator's settings): walking
# 60-62 % (Perry & Burnfield 2010), turning as walking, backward walking 60-65 % (Winter et al. 1989;
# Grasso et al. 1998), running 35-40 % (Novacheck 1998). The paper's 53 / 45 / 51 % are results of its
# policy, not inputs: the synthetic set must not reproduce them.
NORMATIVE_STANCE = {"walk": (0.58, 0.64), "turn": (0.58, 0.64), "backward": (0.60, 0.66), "run": (0.33, 0.42)}
PAPER_STANCE = {"walk": 0.53, "turn": 0.53, "backward": 0.51, "run": 0.45}  # paper, Fig. "gait cycle": results
COUNTS = {"walk": 5, "turn": 4, "backward": 3, "run": 4, "stand": 2}


@pytest.fixture(scope="module")
def clips():
    return generate_clips(SyntheticConfig(clips_per_skill=COUNTS), seed=0)


def by_skill(clips, *skills):
    return [c for c in clips if c.skill in skills]


def facing(joints: np.ndarray) -> np.ndarray:
    """Heading (rad) of the pelvis from the hip joints: forward = (left - right) turned by -90 deg."""
    lr = joints[:, SMPL_INDEX["left_hip"]] - joints[:, SMPL_INDEX["right_hip"]]
    return np.arctan2(-lr[:, 0], lr[:, 1])


def mean_angle(a: np.ndarray) -> float:
    return float(np.angle(np.mean(np.exp(1j * a))))


def knee_flexion_deg(joints: np.ndarray, side: str) -> np.ndarray:
    thigh = joints[:, SMPL_INDEX[f"{side}_knee"]] - joints[:, SMPL_INDEX[f"{side}_hip"]]
    shank = joints[:, SMPL_INDEX[f"{side}_ankle"]] - joints[:, SMPL_INDEX[f"{side}_knee"]]
    cos = np.sum(thigh * shank, -1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shank, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def test_clips_are_valid_source_clips(clips):
    assert [c.skill for c in clips].count("walk") == COUNTS["walk"]
    assert len({c.clip_id for c in clips}) == len(clips)
    for c in clips:
        c.validate()
        assert c.source == "synthetic" and c.fps == FPS
        assert c.path == f"synthetic://{c.clip_id.removeprefix('syn_')}"
        assert c.joints.dtype == np.float64 and c.joints.shape[1:] == (24, 3)
        assert c.joints.shape[0] >= 300  # >= 3 s at 100 Hz
    assert clips[0].clip_id == "syn_walk_000"


def test_same_seed_same_clips_and_stable_ids():
    cfg = SyntheticConfig(clips_per_skill={"walk": 2, "run": 1})
    a, b = generate_clips(cfg, 3), generate_clips(cfg, 3)
    for x, y in zip(a, b):
        assert x.clip_id == y.clip_id and np.array_equal(x.joints, y.joints)
    other = generate_clips(cfg, 4)
    assert not np.allclose(a[0].joints[:50], other[0].joints[:50])
    # a clip does not change when other clips are added
    more = generate_clips(dataclasses.replace(cfg, clips_per_skill={"walk": 4, "run": 2, "turn": 1}), 3)
    assert np.array_equal(more[1].joints, a[1].joints) and more[1].clip_id == "syn_walk_001"


def test_clip_to_clip_variation(clips):
    walks = by_skill(clips, "walk")
    for key in ("speed", "cadence_spm", "step_width", "height"):
        values = [c.meta[key] for c in walks]
        assert np.ptp(values) > 0.05 * np.mean(values), key
    headings = np.array([c.meta["heading_start_deg"] for c in clips])
    assert np.ptp(headings) > 180  # start directions spread around the compass


@pytest.mark.parametrize("skill", ["walk", "turn", "backward", "run"])
def test_stance_fraction_is_normative_not_the_papers_result(clips, skill):
    fractions = []
    for c in by_skill(clips, skill):
        f = ge.stance_fractions(ge.gait_events(c.joints, c.fps))
        assert len(f) >= 2, c.clip_id
        assert abs(f.mean() - c.meta["duty"]) < 0.025, (c.clip_id, f.mean(), c.meta["duty"])
        fractions.append(f)
    lo, hi = NORMATIVE_STANCE[skill]
    mean = np.concatenate(fractions).mean()
    assert lo <= mean <= hi, (skill, mean)
    assert abs(mean - PAPER_STANCE[skill]) > 0.04, (skill, mean)  # comparing with the paper stays meaningful


def test_walking_has_double_support_and_running_flight(clips):
    for c in by_skill(clips, "walk", "turn"):
        ds = ge.double_support(c.joints, c.fps)
        assert ds.mean() > 0.01 and not ge.flight(c.joints, c.fps).any(), c.clip_id
    for c in by_skill(clips, "backward"):
        assert not ge.flight(c.joints, c.fps).any(), c.clip_id
    for c in by_skill(clips, "run"):
        fl = ge.flight(c.joints, c.fps)
        assert fl.mean() > 0.04 and not ge.double_support(c.joints, c.fps).any(), c.clip_id
        # a flight phase between every pair of consecutive contacts
        ev = ge.gait_events(c.joints, c.fps)
        strikes = np.sort(np.concatenate([ev["left"]["heel_strike"], ev["right"]["heel_strike"]]))
        for a, b in zip(strikes[:-1], strikes[1:]):
            assert fl[a:b].any(), (c.clip_id, a, b)


def test_no_foot_skating_in_stance(clips):
    for c in by_skill(clips, "walk", "turn", "backward", "run", "stand"):
        contacts = ge.joint_contacts(c.joints, c.fps)
        for name, mask in contacts.items():
            p = c.joints[:, SMPL_INDEX[name], :2]
            assert mask.any(), (c.clip_id, name)
            step = np.linalg.norm(np.diff(p, axis=0), axis=-1)
            v = step[mask[1:] & mask[:-1]] * c.fps  # speed between consecutive contact frames
            assert np.percentile(v, 95) < 0.03, (c.clip_id, name, np.percentile(v, 95))
            assert v.max() < 0.10, (c.clip_id, name, v.max())
            edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
            for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
                slide = step[a : b - 1].sum()
                assert slide < 0.01, (c.clip_id, name, a, b, slide)


def test_feet_never_below_the_ground(clips):
    for c in clips:
        rest = ge.rest_heights(c.joints)
        for name, h0 in rest.items():
            z = c.joints[:, SMPL_INDEX[name], 2]
            assert z.min() > 0 and z.min() > h0 - 0.002, (c.clip_id, name)
        # everybody stands on the same floor: resting ankle height is the anthropometric one (0.039 H)
        assert abs(rest["left_ankle"] - 0.039 * c.meta["height"]) < 0.003


def test_swing_foot_clearance(clips):
    peak = {}
    for c in by_skill(clips, "walk", "turn", "backward", "run"):
        rest = ge.rest_heights(c.joints)
        ev = ge.gait_events(c.joints, c.fps)
        for side in ("left", "right"):
            toe = c.joints[:, SMPL_INDEX[f"{side}_foot"], 2] - rest[f"{side}_foot"]
            ankle = c.joints[:, SMPL_INDEX[f"{side}_ankle"], 2] - rest[f"{side}_ankle"]
            for off in ev[side]["toe_off"]:
                nxt = ev[side]["heel_strike"][ev[side]["heel_strike"] > off]
                if len(nxt):
                    swing = slice(off, nxt[0])
                    peak.setdefault(c.skill, []).append(max(toe[swing].max(), ankle[swing].max()))
    assert min(peak["walk"]) > 0.05 and min(peak["turn"]) > 0.05 and min(peak["backward"]) > 0.05
    assert np.median(peak["run"]) > np.median(peak["walk"]) + 0.05


def test_pelvis_speed_matches_the_configured_speed(clips):
    for c in by_skill(clips, "walk", "turn", "backward", "run"):
        p = c.joints[::25, SMPL_INDEX["pelvis"], :2]  # 0.25 s steps average out the within-step sway
        speed = np.linalg.norm(np.diff(p, axis=0), axis=-1).sum() / ((len(p) - 1) * 25 / c.fps)
        assert abs(speed / c.meta["speed"] - 1) < 0.10, (c.clip_id, speed, c.meta["speed"])


def test_turns_change_heading_by_the_configured_angle():
    cfg = SyntheticConfig(clips_per_skill={"turn": 3}, turn_left_fraction=1.0)
    lefts = generate_clips(cfg, 5)
    rights = generate_clips(dataclasses.replace(cfg, turn_left_fraction=0.0), 6)
    for c in lefts + rights:
        head = facing(c.joints)
        n = int(1.2 * c.fps)  # about one stride at either end (the pelvis rotates within a stride)
        change = np.degrees(np.angle(np.exp(1j * (mean_angle(head[-n:]) - mean_angle(head[:n])))))
        want = c.meta["turn_angle_deg"]
        assert abs(change - want) < 10, (c.clip_id, change, want)
        assert (want > 0) == (c.meta["direction"] == "left")
        # body yaw follows the path: facing agrees with the direction of travel mid-turn too
        p = c.joints[:, 0, :2]
        mid = len(p) // 2
        travel = np.arctan2(*(p[mid + 20] - p[mid - 20])[::-1])
        assert abs(np.angle(np.exp(1j * (travel - mean_angle(head[mid - 20 : mid + 20]))))) < np.deg2rad(15)
    assert all(c.meta["turn_angle_deg"] > 0 for c in lefts) and all(c.meta["turn_angle_deg"] < 0 for c in rights)


def test_backward_clips_move_backwards(clips):
    for c in by_skill(clips, "backward"):
        head = mean_angle(facing(c.joints))
        disp = c.joints[-1, 0, :2] - c.joints[0, 0, :2]
        along = disp @ np.array([np.cos(head), np.sin(head)])
        assert along < -0.8 * c.meta["speed"] * c.duration, c.clip_id
    for c in by_skill(clips, "walk", "run"):
        head = mean_angle(facing(c.joints))
        assert (c.joints[-1, 0, :2] - c.joints[0, 0, :2]) @ np.array([np.cos(head), np.sin(head)]) > 0


def test_standing_is_quiet(clips):
    for c in by_skill(clips, "stand"):
        p = c.joints[:, 0]
        assert np.ptp(p[:, 0]) < 0.04 and np.ptp(p[:, 1]) < 0.04 and np.ptp(p[:, 2]) < 0.01
        down = ge.foot_down(c.joints, c.fps)
        assert down["left"].all() and down["right"].all()


def test_body_is_rigid_and_human_sized(clips):
    for c in clips:
        j = c.joints
        for a, b in (
            ("left_hip", "left_knee"),
            ("right_knee", "right_ankle"),
            ("left_shoulder", "left_elbow"),
            ("neck", "head"),
        ):
            bone = np.linalg.norm(j[:, SMPL_INDEX[a]] - j[:, SMPL_INDEX[b]], axis=-1)
            assert np.ptp(bone) < 1e-9, (c.clip_id, a, b)
        h = c.meta["height"]
        # the pelvis joint sits a little above the hip joints (0.53 H standing, Winter 2009)
        assert 0.50 * h < j[:, 0, 2].min() and j[:, 0, 2].max() < 0.62 * h, (
            c.clip_id,
            j[:, 0, 2].min() / h,
            j[:, 0, 2].max() / h,
        )
        assert np.all(j[:, SMPL_INDEX["head"], 2] > j[:, SMPL_INDEX["neck"], 2])
        # arms swing in antiphase: left wrist forward while right wrist back
        if c.skill in ("walk", "run"):
            head = mean_angle(facing(j))
            fwd = np.array([np.cos(head), np.sin(head)])
            lw = (j[:, SMPL_INDEX["left_wrist"], :2] - j[:, 0, :2]) @ fwd
            rw = (j[:, SMPL_INDEX["right_wrist"], :2] - j[:, 0, :2]) @ fwd
            assert np.corrcoef(lw, rw)[0, 1] < -0.5, c.clip_id


@pytest.mark.parametrize("skill,swing_peak,stance_min", [("walk", (50, 80), 15), ("run", (70, 105), 30)])
def test_knee_flexion_is_normative(clips, skill, swing_peak, stance_min):
    """Winter 2009 walking: ~5 deg in mid stance, ~60-65 deg peak in swing; Novacheck 1998 running:
    ~40 deg peak in stance, ~80-90 deg in swing."""
    for c in by_skill(clips, skill):
        knee = knee_flexion_deg(c.joints, "left")
        ev = ge.gait_events(c.joints, c.fps)["left"]
        for a, b in zip(ev["heel_strike"][:-1], ev["heel_strike"][1:]):
            off = ev["toe_off"][(ev["toe_off"] > a) & (ev["toe_off"] < b)][0]
            assert swing_peak[0] < knee[off:b].max() < swing_peak[1], (c.clip_id, knee[off:b].max())
            assert knee[a:off].min() < stance_min, (c.clip_id, knee[a:off].min())


def test_generate_clip_records_its_parameters():
    c = generate_clip(SyntheticConfig(), "turn", 2, seed=11)
    for key in ("speed", "cadence_spm", "duty", "step_width", "height", "turn_angle_deg", "turn_radius", "direction"):
        assert key in c.meta
    assert 45 <= abs(c.meta["turn_angle_deg"]) <= 180 and c.meta["turn_radius"] >= 0.8


@pytest.mark.parametrize(
    "change,field",
    [
        ({"clips_per_skill": {"jump": 3}}, "data.synthetic.clips_per_skill"),
        ({"clips_per_skill": {"walk": -1}}, "data.synthetic.clips_per_skill.walk"),
        ({"walk_speed": (1.8, 0.8)}, "data.synthetic.walk_speed"),
        (
            {"duty_factor": {"walk": 0.53, "turn": 0.53, "backward": 0.51, "run": 0.55}},
            "data.synthetic.duty_factor.run",
        ),
        (
            {"duty_factor": {"walk": 0.45, "turn": 0.53, "backward": 0.51, "run": 0.45}},
            "data.synthetic.duty_factor.walk",
        ),
        ({"turn_clip_seconds": (2.0, 3.0), "clip_seconds_by_skill": {}}, "data.synthetic.turn_clip_seconds"),
        ({"clip_seconds_by_skill": {"run": (0.5, 1.0)}}, "data.synthetic.clip_seconds"),
        ({"fps": 0.0}, "data.synthetic.fps"),
    ],
)
def test_bad_config_names_the_key(change, field):
    with pytest.raises(InputError) as err:
        generate_clips(dataclasses.replace(SyntheticConfig(), **change), 0)
    assert err.value.field == field and "params.yaml" in str(err.value)


def test_clip_seconds_by_skill_overrides_the_length():
    cfg = SyntheticConfig(clips_per_skill={"run": 3, "walk": 1}, clip_seconds_by_skill={"run": (3.0, 3.2)})
    out = generate_clips(cfg, 0)
    assert all(3.0 <= c.duration <= 3.21 for c in out if c.skill == "run")
    assert [c for c in out if c.skill == "walk"][0].duration >= 4.0


def test_walking_stance_shortens_as_speed_rises():
    """Stance takes a smaller share of the cycle in faster walking (Perry & Burnfield 2010)."""
    cfg = dataclasses.replace(SyntheticConfig(clips_per_skill={"walk": 8}), duty_jitter=0.0)
    walks = generate_clips(cfg, 1)
    speed, duty = [c.meta["speed"] for c in walks], [c.meta["duty"] for c in walks]
    assert np.corrcoef(speed, duty)[0, 1] < -0.8
    fast, slow = int(np.argmax(speed)), int(np.argmin(speed))
    f = {i: ge.stance_fractions(ge.gait_events(walks[i].joints, walks[i].fps)).mean() for i in (fast, slow)}
    assert f[fast] < f[slow] - 0.01, (speed[fast], f[fast], speed[slow], f[slow])
