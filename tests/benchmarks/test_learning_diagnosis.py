"""The learnability diagnosis benchmark's own helpers (its physics helpers: tests/eval/test_physics_checks.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks import learning_diagnosis as ld


def test_parse_motion_spec_names_sets_and_skill_filters():
    assert ld.parse_motion_spec("walk_cmu=/a/cmu/train.parquet") == ("walk_cmu", None, "/a/cmu/train.parquet")
    assert ld.parse_motion_spec("stand:stand=/a/b.parquet") == ("stand", "stand", "/a/b.parquet")
    assert ld.parse_motion_spec("/x/syn/train.parquet") == ("syn", None, "/x/syn/train.parquet")


def test_quat_rotate_inverse_matches_the_rotation_matrix_transpose():
    angle = 0.7
    quat = np.array([[math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]])  # about z
    vec = np.array([[1.0, 2.0, 3.0]])
    c, s = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(ld.quat_rotate_inverse(quat, vec)[0], rot.T @ vec[0], atol=1e-12)


def test_finite_makes_json_safe_values():
    out = ld._finite({"a": float("nan"), "b": [float("inf"), np.float32(1.5)], "c": (np.int64(2), -math.inf)})
    assert out == {"a": None, "b": ["inf", 1.5], "c": [2, "-inf"]}


def test_copy_detaches_from_the_buffer():
    torch = pytest.importorskip("torch")
    buf = torch.zeros(3)
    snap = ld.copy(buf)
    buf += 1
    np.testing.assert_array_equal(snap, [0, 0, 0])
