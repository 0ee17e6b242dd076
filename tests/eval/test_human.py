"""The evaluation's job list, per-env routing and aggregation (no env: fabricated episode results)."""

from __future__ import annotations

import math

import pytest
import torch

from uniexo.eval.human import Job, RoutedPolicy, make_jobs, push_curves, sequence_summary, stage_table
from uniexo.eval.rollout import EpisodeResult


def _result(track: bool, upright: bool, coverage: float = 1.0, mpjpe: float = 30.0) -> EpisodeResult:
    return EpisodeResult(
        clip="c",
        skill="walk",
        episode=0,
        frames=100,
        steps=100,
        terminated=not upright,
        coverage=coverage,
        mean_tracking_error_m=mpjpe / 1000,
        mean_world_error_m=0.1,
        max_world_error_m=0.2,
        track=track,
        upright=upright,
        mpjpe_mm=mpjpe,
    )


def test_jobs_cover_stages_pushes_and_sequences_once():
    jobs = make_jobs(
        {"walk": [0, 1], "run": [2]},
        [3, 4],
        distilled_round=2,
        impulses=[0.0, 30.0],
        episodes_per_clip=1,
        push_episodes_per_clip=2,
    )
    keys = [(j.stage, j.clip, j.impulse, j.episode) for j in jobs]
    assert len(keys) == len(set(keys))  # impulse 0, episode 0 serves Table II and the push curve
    per_stage = 3 * (1 + 2)  # clips x (impulse 0: the one push-free episode, impulse 30: 2 episodes)
    assert [(j.impulse, j.episode) for j in jobs if j.stage == "unified" and j.clip == 0] == [
        (0.0, 0),
        (30.0, 0),
        (30.0, 1),
    ]  # deterministic push-free episodes are not repeated for the 0 N s level
    assert sum(j.skill != "sequence" for j in jobs) == 3 * per_stage
    assert {j.policy for j in jobs if j.stage == "experts"} == {"experts/walk", "experts/run"}
    assert [j.clip for j in jobs if j.skill == "sequence"] == [3, 4]
    traced = [j for j in jobs if j.traced]
    assert all(j.stage == "unified" and j.impulse == 0.0 and j.episode == 0 for j in traced)
    assert sorted(j.clip for j in traced) == [0, 1, 2, 3]  # every test clip and the first sequence
    assert not any(j.stage == "distilled" for j in make_jobs({"walk": [0]}, [], None, [0.0], 1, 1))


def test_routed_policy_takes_each_rows_own_action_and_resets_every_policy():
    class Const:
        def __init__(self, v):
            self.v, self.resets, self.calls = v, 0, 0

        def __call__(self, obs):
            self.calls += 1
            return torch.full((obs.shape[0], 2), self.v)

        def reset(self):
            self.resets += 1

    a, b = Const(1.0), Const(2.0)
    routed = RoutedPolicy({"a": a, "b": b})
    routed.set_route(["b", "a", "b"], "cpu")
    assert routed(torch.zeros(3, 5))[:, 0].tolist() == [2.0, 1.0, 2.0]
    routed.set_route(["b", "b", "b"], "cpu")
    assert routed(torch.zeros(3, 5))[:, 0].tolist() == [2.0, 2.0, 2.0] and (a.calls, b.calls) == (1, 2)  # a idle
    routed.reset()
    assert a.resets == b.resets == 1
    with pytest.raises(KeyError, match="no policy"):
        routed.set_route(["c"], "cpu")
    assert routed.latent("a", 3, "cpu").shape == (3, 1)  # a feed-forward policy has no latent: zeros


def test_tables_average_episodes_then_skills():
    jobs = [
        Job("unified", "unified", 0, "walk", 0.0, 0),
        Job("unified", "unified", 1, "walk", 0.0, 0),
        Job("unified", "unified", 2, "run", 0.0, 0),
        Job("unified", "unified", 2, "run", 40.0, 0),
        Job("unified", "unified", 3, "sequence", 0.0, 0),
    ]
    from dataclasses import replace

    results = [
        _result(True, True),
        _result(False, True, 0.5),
        _result(False, False, 0.2),
        _result(False, False),
        replace(_result(False, True), min_pelvis_height_m=0.9),
    ]
    table = stage_table(jobs, results, ["walk", "run"], episodes_per_clip=1)
    assert table["unified"]["walk"]["track_rate"] == 0.5 and table["unified"]["walk"]["coverage"] == 0.75
    assert table["unified"]["run"]["upright_rate"] == 0.0 and table["unified"]["run"]["episodes"] == 1
    mean = table["unified"]["mean"]
    assert mean["track_rate"] == 0.25 and mean["upright_rate"] == 0.5 and mean["episodes"] == 3  # mean of skills
    assert set(table) == {"unified"}
    curves = push_curves(jobs, results, [0.0, 40.0], episodes=1)
    assert curves == {"unified": {"0": 2 / 3, "40": 0.0}}  # the sequence is not a push episode
    seq = sequence_summary(jobs, results)
    assert seq["no_fall_rate"] == 1.0 and seq["episodes"] == 1 and not math.isnan(seq["mpjpe_mm"])


def test_no_fall_counts_falls_not_deviation():
    """A sequence episode whose pelvis stays above 0.80 m has not fallen, whatever its tracking; one that went
    below has (the evaluate stage runs the sequences without the 0.3 m deviation termination)."""
    from dataclasses import replace

    jobs = [Job("unified", "unified", i, "sequence", 0.0, 0) for i in range(3)]
    standing_but_off = replace(_result(False, False, 0.4), min_pelvis_height_m=0.92)
    fallen = replace(_result(False, False, 0.9), min_pelvis_height_m=0.35)
    steady = replace(_result(True, True), min_pelvis_height_m=0.95)
    seq = sequence_summary(jobs, [standing_but_off, fallen, steady])
    assert seq["no_fall_rate"] == pytest.approx(2 / 3) and seq["episodes"] == 3
