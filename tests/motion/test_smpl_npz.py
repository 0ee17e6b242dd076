"""SMPL joint-position npz: key names, up axis, units and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from uniexo.errors import InputError
from uniexo.motion.smpl_npz import load_smpl_npz


def _joints(T: int = 5) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.normal(size=(T, 24, 3))


@pytest.mark.parametrize("pkey, fkey", [("joints", "fps"), ("positions", "mocap_framerate"), ("Jtr", "framerate")])
def test_key_names(tmp_path, pkey, fkey):
    j = _joints()
    np.savez(tmp_path / "a.npz", **{pkey: j, fkey: np.array(60.0)})
    out, fps, meta = load_smpl_npz(tmp_path / "a.npz")
    assert fps == 60.0 and meta["positions_key"] == pkey
    np.testing.assert_allclose(out, j)


def test_y_up_and_units_and_extra_joints(tmp_path):
    j = np.zeros((3, 52, 3))  # SMPL-H: 24 body joints then hands
    j[:, 0] = [0.0, 90.0, 10.0]  # y-up, cm
    np.savez(tmp_path / "a.npz", joints=j, fps=30, up_axis="y", units="cm")
    out, _, _ = load_smpl_npz(tmp_path / "a.npz")
    assert out.shape == (3, 24, 3)
    np.testing.assert_allclose(out[0, 0], [0.0, -0.1, 0.9], atol=1e-12)  # z-up, metres, forward +z -> -y


@pytest.mark.parametrize(
    "arrays, field",
    [
        ({"joints": _joints(), "fps": 0.0}, "fps"),
        ({"joints": _joints(1), "fps": 30.0}, "joints"),
        ({"joints": np.full((4, 24, 3), np.nan), "fps": 30.0}, "joints"),
        ({"joints": np.zeros((4, 10, 3)), "fps": 30.0}, "joints"),
        ({"joints": _joints()}, "fps"),
        ({"joints": _joints(), "fps": 30.0, "up_axis": "x"}, "up_axis"),
        ({"joints": _joints(), "fps": 1.0e6}, "fps"),
        ({"joints": _joints(), "fps": np.array([30.0, 30.0])}, "fps"),
        ({"joints": _joints(), "fps": 30.0, "units": np.array(["m"], dtype=object)}, "units"),
    ],
    ids=[
        "fps-0",
        "one-frame",
        "nan",
        "wrong-shape",
        "no-fps",
        "bad-up-axis",
        "fps-1MHz",
        "fps-not-scalar",
        "object-array",
    ],
)
def test_bad_input(tmp_path, arrays, field):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(InputError) as info:
        load_smpl_npz(path)
    assert str(path) in str(info.value) and info.value.field == field
