"""The fit: shared weights give mirrored moments for mirrored kinematics, it learns a learnable target,
it is reproducible from its seed, and the scores mean what they say."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.predictor.conftest import gait_rollout
from uniexo.policies.exo_controller import ExoController, ExoControllerConfig
from uniexo.predictor.config import PredictorConfig
from uniexo.predictor.dataset import padded_windows, window_set
from uniexo.predictor.train import evaluate, fit, predict, scores, smoothness

CFG = ExoControllerConfig()


def test_mirrored_kinematics_give_mirrored_moments_exactly():
    torch.manual_seed(0)
    model = ExoController(CFG)
    rng = np.random.default_rng(0)
    angle, vel = rng.normal(size=(60, 2)), rng.normal(size=(60, 2))
    moments = predict(model, padded_windows(angle, vel, CFG).reshape(-1, 122)).reshape(60, 2)
    mirrored = predict(model, padded_windows(angle[:, ::-1], vel[:, ::-1], CFG).reshape(-1, 122)).reshape(60, 2)
    np.testing.assert_array_equal(mirrored, moments[:, ::-1])
    assert not np.allclose(moments[:, 0], moments[:, 1])  # the legs differ, so the check is not trivial


@pytest.mark.parametrize("dr", [False, True])
def test_fit_learns_a_moment_that_follows_the_kinematics_and_is_seeded(dr):
    rs = [gait_rollout(k, 200, hz=h) for k, h in enumerate((0.8, 1.0, 1.2))]
    ts = [r.moment / 30.0 for r in rs]
    cfg = PredictorConfig(domain_randomization=dr, epochs=25, batch_size=128, learning_rate=3e-3, device="cpu")
    seen = []
    res = fit(rs, ts, cfg, seed=0, on_epoch=seen.append)
    assert [h["epoch"] for h in res.history] == list(range(1, 26)) and seen == res.history
    assert res.history[-1]["loss"] < 0.1 * res.history[0]["loss"]
    again = fit(rs, ts, cfg, seed=0)
    for a, b in zip(res.model.state_dict().values(), again.model.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    held = [gait_rollout(9, 200, hz=0.9, split="test")]
    ev = evaluate(res.model, held, [held[0].moment / 30.0], cfg, seed=1)
    assert ev["clean"]["skills"]["walk"]["r2"] > 0.8
    assert set(ev) == {"clean", "randomized"} and ev["clean"]["skills"]["all"]["rows"] == 400
    assert ev["clean"]["smoothness"] > 0 and ev["clean"]["target_smoothness"] > 0


def test_scores_and_smoothness_by_hand():
    rs = [gait_rollout(0, 3), gait_rollout(1, 2, skill="run")]
    ws = window_set(rs, [np.zeros((3, 2)), np.zeros((2, 2))], CFG)
    ws.y[:] = [0, 1, 2, 3, 4, 5, 1, 1, 1, 1]
    pred = ws.y.astype(np.float64) + np.array([0, 0, 0, 0, 0, 0, 1, 1, -1, -1])
    s = scores(pred, ws)
    assert s["walk"]["mse"] == 0 and s["walk"]["r2"] == 1.0
    assert s["run"]["mse"] == 1.0 and s["run"]["r2"] is None  # a constant target has no R^2
    assert s["all"]["rows"] == 10
    # leg l: 0,2,4 | 2,0 ; leg r: 1,3,5 | 2,0 -> |diffs| within rollouts: 2,2 | 2 and 2,2 | 2
    assert smoothness(pred, ws) == 2.0
