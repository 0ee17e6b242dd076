"""MyoSkeleton (LocoMuJoCo) joint-angle files: both layouts, splits and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from uniexo.errors import InputError
from uniexo.model.myoleg import INDEPENDENT_JOINTS
from uniexo.motion.myoskeleton import load_myoskeleton

FREE, HINGE = 0, 3


def write_locomujoco(path, T: int = 20, drop: str | None = None, split_points=None, fps: float = 40.0):
    """A LocoMuJoCo `Trajectory.save`-style file: root free joint, then hinge joints (incl. arm joints we ignore)."""
    names = ["root"] + [j for j in INDEPENDENT_JOINTS if j != drop] + ["elbow_flex_r"]
    types = [FREE] + [HINGE] * (len(names) - 1)
    t = np.arange(T) / 40.0
    qpos = np.zeros((T, 7 + len(names) - 1))
    qpos[:, 0] = 1.2 * t
    qpos[:, 2] = 0.95
    qpos[:, 3] = 1.0
    for i, n in enumerate(names[1:]):
        qpos[:, 7 + i] = 0.1 * (i + 1) * np.sin(2 * np.pi * t) + (0.6 if n.startswith("knee") else 0.0)
    extra = {} if split_points is None else {"split_points": np.asarray(split_points)}
    np.savez(
        path,
        qpos=qpos,
        qvel=np.zeros_like(qpos)[:, :-1],
        joint_names=np.array(names),
        jnt_type=np.array(types),
        njnt=len(names),
        frequency=fps,
        **extra,
    )
    return names, qpos


def test_qpos_layout(tmp_path):
    names, qpos = write_locomujoco(tmp_path / "run.npz")
    (traj,) = load_myoskeleton(tmp_path / "run.npz")
    assert traj["fps"] == 40.0
    np.testing.assert_allclose(traj["root_pos"], qpos[:, :3])
    np.testing.assert_allclose(traj["joint_angles"]["knee_angle_l"], qpos[:, 7 + names.index("knee_angle_l") - 1])
    assert set(traj["joint_angles"]) == set(INDEPENDENT_JOINTS)


def test_split_points_and_missing_optional_joints(tmp_path):
    write_locomujoco(tmp_path / "run.npz", T=30, drop="mtp_angle_r", split_points=[0, 12, 30])
    trajs = load_myoskeleton(tmp_path / "run.npz")
    assert [len(t["root_pos"]) for t in trajs] == [12, 18]
    assert np.all(trajs[0]["joint_angles"]["mtp_angle_r"] == 0.0)


def test_per_joint_layout(tmp_path):
    T = 10
    arrays = {f"q_{j}": np.full(T, 0.1) for j in INDEPENDENT_JOINTS}
    arrays.update({f"q_pelvis_t{a}": np.zeros(T) for a in "xyz"})
    arrays.update(
        {"q_pelvis_tilt": np.zeros(T), "q_pelvis_list": np.zeros(T), "q_pelvis_rotation": np.full(T, np.pi / 2)}
    )
    np.savez(tmp_path / "old.npz", frequency=100.0, **arrays)
    (traj,) = load_myoskeleton(tmp_path / "old.npz")
    np.testing.assert_allclose(traj["root_quat"][0], [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)], atol=1e-12)


def test_bad_input(tmp_path):
    write_locomujoco(tmp_path / "a.npz", drop="knee_angle_r")
    with pytest.raises(InputError, match="knee_angle_r") as info:
        load_myoskeleton(tmp_path / "a.npz")
    assert info.value.field == "joint_names"
    write_locomujoco(tmp_path / "b.npz", fps=0.0)
    with pytest.raises(InputError) as info:
        load_myoskeleton(tmp_path / "b.npz")
    assert info.value.field == "frequency" and "b.npz" in str(info.value)


class _Payload:
    """Unpickling this creates `marker`: proof that code from the file ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def test_object_arrays_are_refused_never_unpickled(tmp_path):
    names, qpos = write_locomujoco(tmp_path / "ok.npz")
    marker = tmp_path / "code_ran"
    bad = dict(np.load(tmp_path / "ok.npz"))
    bad["joint_names"] = np.array([_Payload(marker)] + names[1:], dtype=object)
    np.savez(tmp_path / "evil.npz", **bad)
    with pytest.raises(InputError, match="object array") as info:
        load_myoskeleton(tmp_path / "evil.npz")
    assert info.value.field == "joint_names" and "evil.npz" in str(info.value)
    assert not marker.exists()
    # a bare pickle named .npz: refused the same way, nothing runs
    import pickle

    (tmp_path / "pickle.npz").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(InputError, match="cannot read npz"):
        load_myoskeleton(tmp_path / "pickle.npz")
    assert not marker.exists()


def test_joint_names_as_bytes_and_implausible_frame_rates(tmp_path):
    names, qpos = write_locomujoco(tmp_path / "ok.npz")
    arrays = dict(np.load(tmp_path / "ok.npz"))
    np.savez(tmp_path / "bytes.npz", **{**arrays, "joint_names": np.array(names, dtype="S")})
    (traj,) = load_myoskeleton(tmp_path / "bytes.npz")
    np.testing.assert_allclose(traj["joint_angles"]["knee_angle_l"], qpos[:, 7 + names.index("knee_angle_l") - 1])
    np.savez(tmp_path / "fast.npz", **{**arrays, "frequency": 5000.0})
    with pytest.raises(InputError, match="implausible frame rate") as info:
        load_myoskeleton(tmp_path / "fast.npz")
    assert info.value.field == "frequency"
