"""The motion a training stage learns from, out of the data and stitch stages' motion files."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from uniexo.errors import InputError
from uniexo.motion.schema import FPS, MotionClip, read_motion
from uniexo.motion.skills import SKILLS


def skill_clips(path: str | Path, skill: str, where: str, required: bool = True) -> list[MotionClip]:
    """The clips of `path` whose every frame carries `skill` (an expert sees its own skill only); none is an error
    unless not `required`."""
    clips = [c for c in read_motion(path) if set(c.skill.tolist()) == {skill}]
    if not clips and required:
        raise InputError(path, f"no {skill} clips to train on ({where})", field="skill")
    return clips


def unified_set(
    clips_path: str | Path, sequences_path: str | Path, skills: Sequence[str] = SKILLS
) -> tuple[list[MotionClip], dict[str, float]]:
    """The unified policy's set (fine-tuning and co-adaptation): the clips of `clips_path` of `skills` and every
    transition sequence of `sequences_path`; with the items and minutes of each source (`set/clips/items`, ...)."""
    clips = [c for c in read_motion(clips_path) if set(c.skill.tolist()) <= set(skills)]
    sequences = read_motion(sequences_path)
    sources = (("clips", clips), ("sequences", sequences))
    summary: dict[str, float] = {f"set/{k}/items": len(v) for k, v in sources}
    summary.update({f"set/{k}/minutes": sum(c.num_frames for c in v) / (60 * FPS) for k, v in sources})
    return clips + sequences, summary
