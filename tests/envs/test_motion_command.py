"""The reference library: every column of its flat table comes from the clip as stored (no FK at env build)."""

from __future__ import annotations

import numpy as np
import torch

from tests.helpers import walking_motion


def test_library_loads_the_stored_orientations_and_recomputes_nothing():
    from uniexo.envs.motion_command import POS, QD, ROT, VEL, Q, ReferenceLibrary

    clips = [walking_motion("a", seconds=0.5), walking_motion("b", skill="run", seconds=0.4, heading=0.7)]
    # Stored orientations that are not the FK of the stored joints: the library must carry these.
    marker = np.zeros_like(clips[1].body_rot6d)
    marker[..., 0] = marker[..., 4] = 1.0
    clips[1].body_rot6d = marker
    lib = ReferenceLibrary.from_clips(clips, "cpu")
    t = lib.table.numpy()
    want = [
        (ROT, np.concatenate([c.body_rot6d for c in clips]).reshape(len(t), -1)),
        (POS, np.concatenate([c.body_pos for c in clips]).reshape(len(t), -1)),
        (VEL, np.concatenate([c.body_vel for c in clips]).reshape(len(t), -1)),
        (Q, np.concatenate([c.q for c in clips])),
        (QD, np.concatenate([c.qd for c in clips])),
    ]
    for cols, value in want:
        np.testing.assert_allclose(t[:, cols], value, atol=1e-6)
    assert lib.clip_start.tolist() == [0, 50] and torch.equal(lib.clip_length, torch.tensor([50, 40]))
