"""The recorder's helpers on hand-made episode traces: rollout assembly, the summary, the mj_inverse check."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytestmark = pytest.mark.filterwarnings("ignore")


def _result(steps: int, skill_ids, clip="c", terminated=True, state=None):
    t = np.arange(steps) / 100.0
    contact = (np.sin(2 * np.pi * t) > 0).astype(float)
    hip = np.stack([0.3 * np.sin(t), -0.3 * np.sin(t), np.cos(t), -np.cos(t), 10 * t, -5 * t, contact, 1 - contact], 1)
    traces = {"hip": hip, "skill": np.asarray(skill_ids)}
    if state is not None:
        traces["state"] = state
    return SimpleNamespace(clip=clip, terminated=terminated, traces=traces)


def test_to_rollout_unpacks_the_hip_trace_and_labels_the_gait_phase():
    from uniexo.pipeline.record_rollouts import to_rollout

    r = to_rollout(3, _result(350, [0] * 300 + [4] * 50), "sequence", "train", min_swing_steps=10)
    assert (r.rollout, r.item, r.source, r.split, r.terminated, r.steps) == (3, "c", "sequence", "train", True, 350)
    assert list(np.unique(r.skill)) == ["stand", "walk"]
    np.testing.assert_allclose(r.moment[:, 1], -5 * np.arange(350) / 100.0)
    assert r.contact.dtype == bool and r.contact[10, 0] and not r.contact[10, 1]
    td = np.flatnonzero(r.phase[:, 0] == 0.0)
    assert list(td) == [101, 201]  # left touchdowns just after t = 1, 2 (and 3) s: contact while sin(2 pi t) > 0
    assert np.isnan(r.phase[:101, 0]).all() and np.isnan(r.phase[301:, 0]).all()
    np.testing.assert_allclose(r.phase[150, 0], 0.49)


def test_the_log_counts_the_validation_clips_as_held_out():
    from uniexo.pipeline.record_rollouts import items_line

    splits = [("clip", "train"), ("sequence", "train"), ("clip", "validation"), ("clip", "validation")]
    items = [(None, kind, split) for kind, split in splits]
    assert items_line(items, 1) == "4 items (2 held out: validation clips) x 1 episodes"


def test_summary_counts_rows_and_peaks_per_skill():
    from uniexo.pipeline.record_rollouts import summary, to_rollout

    rs = [
        to_rollout(0, _result(100, [0] * 100), "clip", "train", 10),
        to_rollout(1, _result(50, [3] * 50, terminated=False), "clip", "validation", 10),
    ]
    s = summary(rs)
    assert s["rollouts"] == 2 and s["rows"] == 150 and s["rows/validation"] == 50 and s["rollouts/clip"] == 2
    assert s["rows/skill/walk"] == 100 and s["rows/skill/run"] == 50 and s["terminated_fraction"] == 0.5
    assert s["peak_moment_nm/walk"] == pytest.approx(9.9) and s["peak_moment_nm/run"] == pytest.approx(4.9)
    assert s["strides"] == 0  # 1 s of contact data has one touchdown per leg: no complete cycle
    long = summary([to_rollout(0, _result(350, [0] * 350), "clip", "train", 10)])
    assert long["strides"] == 4  # touchdowns after 1, 2, 3 s on both legs: two complete cycles each


def test_inverse_dynamics_check_compares_on_recorded_states():
    """States of a plain MuJoCo MyoLeg free fall recorded at 100 Hz (every third physics step)."""
    import mujoco

    from uniexo.model.assembly import ModelConfig, build_model
    from uniexo.pipeline.record_rollouts import inverse_dynamics_check, to_rollout

    model = build_model(ModelConfig(exo_enabled=False))
    data = mujoco.MjData(model)
    data.qpos[2] += 0.3  # in the air: no contacts, so differencing errors stay small
    states, moments = [], []
    for _ in range(12):
        mujoco.mj_forward(model, data)
        states.append(np.concatenate([data.qpos, data.qvel]))
        dof = [model.jnt_dofadr[model.joint(f"hip_flexion_{leg}").id] for leg in "lr"]
        moments.append((data.qfrc_actuator + data.qfrc_passive)[dof])
        for _ in range(3):
            mujoco.mj_step(model, data)
    res = _result(12, [0] * 12, state=np.array(states))
    res.traces["hip"][:, 4:6] = np.array(moments)
    rollout = to_rollout(0, res, "clip", "train", 10)
    m = inverse_dynamics_check(model, [res], [rollout], count=4, prefix="")
    assert m["inverse_dynamics/rollouts"] == 1 and m["inverse_dynamics/frames"] == 10
    # no contacts: the 100 Hz differences stay close (with contacts they do not, see envs.hip_signals)
    assert m["inverse_dynamics/correlation"] > 0.9 and m["inverse_dynamics/median_abs_difference_nm"] < 0.5
    assert m["inverse_dynamics/rms_moment_nm"] == pytest.approx(np.sqrt(np.mean(np.array(moments)[1:-1] ** 2)))
    assert inverse_dynamics_check(model, [res], [rollout], count=0, prefix="") == {}
