"""Skill names and ids shared by every stage: the paper's four skills, lower-case; a skill's id is its place here."""

from __future__ import annotations

SKILLS: tuple[str, ...] = ("walk", "turn", "backward", "run")
# "stand" labels standing clips and the standing segments of transition sequences.
ALL_LABELS: tuple[str, ...] = SKILLS + ("stand",)
SKILL_ID: dict[str, int] = {name: i for i, name in enumerate(ALL_LABELS)}
