"""A stage's clips: an expert's own skill only; the unified set of the four skills' clips and the sequences."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from uniexo.errors import InputError
from uniexo.training import clips as clips_module
from uniexo.training.clips import skill_clips, unified_set


def clip(name: str, *labels: str, frames: int = 600):
    skill = np.repeat(np.array(labels), frames // len(labels))
    return SimpleNamespace(name=name, skill=skill, num_frames=len(skill))


FILES = {
    "train.parquet": [
        clip("w1", "walk"),
        clip("mixed", "walk", "run"),
        clip("r1", "run"),
        clip("s", "stand"),
        clip("w2", "walk", frames=1200),
    ],
    "sequences.parquet": [clip("seq", "stand", "walk", "stand", frames=3000)],
    "validation.parquet": [clip("r2", "run")],
}


@pytest.fixture(autouse=True)
def _files(monkeypatch):
    monkeypatch.setattr(clips_module, "read_motion", lambda path: FILES[str(path)])


def test_an_expert_sees_only_the_clips_of_its_own_skill():
    assert [c.name for c in skill_clips("train.parquet", "walk", "training split")] == ["w1", "w2"]
    assert [c.name for c in skill_clips("train.parquet", "run", "training split")] == ["r1"]


def test_no_clip_of_the_skill_is_an_input_error_unless_not_required():
    with pytest.raises(InputError, match=r"no turn clips to train on \(training split\)"):
        skill_clips("train.parquet", "turn", "training split")
    assert skill_clips("validation.parquet", "walk", "validation split", required=False) == []


def test_the_unified_set_is_the_four_skills_clips_then_the_sequences():
    motions, summary = unified_set("train.parquet", "sequences.parquet")
    assert [c.name for c in motions] == ["w1", "mixed", "r1", "w2", "seq"]  # standing clips are no skill's
    assert summary == {
        "set/clips/items": 4,
        "set/sequences/items": 1,
        "set/clips/minutes": 0.5,
        "set/sequences/minutes": 0.5,
    }
    walk_only, _ = unified_set("train.parquet", "sequences.parquet", skills=("walk",))
    assert [c.name for c in walk_only] == ["w1", "w2", "seq"]
