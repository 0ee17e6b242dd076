"""Gait-cycle, muscle and latent analyses of traced episodes, and every figure drawn from them."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import walking_motion
from uniexo.eval import analysis, emg, figures, paper


@pytest.fixture(scope="module")
def walk():
    clip = walking_motion("w", "walk", seconds=4.0)
    return {"skill": "walk", "q": clip.q, "body_pos": clip.body_pos}


def test_a_policy_equal_to_its_reference_has_the_same_cycle(walk):
    gait = analysis.gait_summary([walk], [walk], ["walk", "run"])
    g = gait["walk"]
    assert g["cycles_policy"] == g["cycles_reference"] >= 2
    np.testing.assert_array_equal(g["policy"][0], g["reference"][0])
    assert g["peaks_policy"] == g["peaks_reference"]
    assert g["peaks_policy"]["hip_flexion_r"]["deg"] == pytest.approx(np.rad2deg(0.4), abs=1.0)  # the helper's swing
    assert gait["run"]["policy"] is None and gait["run"]["cycles_policy"] == 0 and gait["run"]["peaks_policy"] is None


def test_muscle_groups_average_their_muscles(walk):
    from uniexo.model.myoleg import myoleg_model

    model = myoleg_model()
    names = [model.actuator(i).name for i in range(model.nu)]  # every group's muscles exist in MyoLeg
    cols = {m: i for i, m in enumerate(names)}
    act = np.zeros((len(walk["q"]), 80))
    act[:, cols["glmax1_r"]], act[:, cols["glmax2_r"]], act[:, cols["glmax3_r"]] = 0.2, 0.4, 0.6
    act[:, cols["tibant_r"]] = np.linspace(0, 1, len(act))
    profiles, cycles, stance = analysis.muscle_profiles([{**walk, "act": act}], names)
    assert cycles >= 2 and 0 < stance < 1
    np.testing.assert_allclose(profiles["GMax"], 0.4)
    assert profiles["TA"][-1] > profiles["TA"][0]
    none, zero, _ = analysis.muscle_profiles([{**walk, "act": act, "skill": "run"}], names)
    assert zero == 0 and all(p is None for p in none.values())


def test_lda_separates_skill_clusters_and_needs_two_skills():
    rng = np.random.default_rng(0)
    centres = {"walk": 0.0, "turn": 5.0, "backward": -5.0, "run": 10.0}
    latents = [rng.normal(c, 0.3, (40, 32)) for c in centres.values()]
    points, labels, seq, accuracy = analysis.latent_projection(latents, list(centres), latents[0][:5], directions=3)
    assert points.shape == (160, 3) and len(labels) == 160 and seq.shape == (5, 3) and accuracy == 1.0
    assert analysis.latent_projection(latents[:1], ["walk"], None) is None


def test_every_figure_draws_from_plain_arrays(tmp_path, walk):
    gait = analysis.gait_summary([walk], [walk], ["walk", "run"])
    profiles = {g: np.sin(np.linspace(0, np.pi, 101)) ** 2 for g in analysis.MUSCLE_GROUPS}
    profiles["Ilio"] = None
    rng = np.random.default_rng(1)
    exo = {
        "walk": {
            "stance": 0.6,
            "stage1": {"torque": np.sin(np.linspace(0, 6.3, 101)), "power": np.ones(101)},
            "stage2": None,
        }
    }
    loop = (np.linspace(-0.3, 0.4, 101), 10 * np.sin(np.linspace(0, 6.3, 101)))
    paths = [
        figures.plot_gait_cycles(gait, tmp_path / "gait.png"),
        figures.plot_muscles(profiles, emg.EMG_PEAKS, 0.6, tmp_path / "muscles.png", cycles=3),
        figures.plot_push({"unified": {"0": 1.0, "60": 0.2}}, paper.PUSH_UPRIGHT, tmp_path / "push.png"),
        figures.plot_latent(rng.normal(size=(30, 3)), ["walk", "run"] * 15, rng.normal(size=(9, 3)), tmp_path / "z"),
        figures.plot_latent(rng.normal(size=(30, 1)), ["walk", "run"] * 15, None, tmp_path / "z1.png"),
        figures.plot_latent(np.zeros((0, 0)), [], None, tmp_path / "z0.png"),
        figures.plot_exo_cycles(exo, tmp_path / "exo.png"),
        figures.plot_work_loops({"stage1": {"walk": loop, "run": None}}, tmp_path / "loops.png"),
    ]
    for p in paths:
        assert p.stat().st_size > 5_000, p
    again = figures.plot_push({"unified": {"0": 1.0, "60": 0.2}}, paper.PUSH_UPRIGHT, tmp_path / "push2.png")
    assert again.read_bytes() == paths[2].read_bytes()  # no timestamp: a rerun writes the same file
