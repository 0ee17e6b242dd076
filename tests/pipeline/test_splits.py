"""The test clips are Table II's alone: no stage but `evaluate` reads them; every other check uses the validation
clips carved from the training clips."""

from __future__ import annotations

import ast

from tests.conftest import REPO
from uniexo.pipeline.dvcfile import stages

SRC = REPO / "src"


def test_only_evaluate_depends_on_the_test_split():
    readers = sorted(
        {
            name.split("@")[0]
            for name, st in stages(REPO).items()
            if "artifacts/retarget/test.parquet"
            in [d if isinstance(d, str) else next(iter(d)) for d in st.get("deps", [])]
        }
    )
    assert readers == ["evaluate"]


def test_only_the_evaluate_stage_names_the_test_split_in_code():
    """No module under pipeline/ but evaluate.py calls `artifacts.retarget_test()` or spells the test file."""
    offenders = []
    for path in sorted((SRC / "uniexo" / "pipeline").glob("*.py")):
        if path.name == "evaluate.py":
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr == "retarget_test":
                offenders.append(f"{path.name}:{node.lineno}")
            if isinstance(node, ast.Constant) and node.value in ("test.parquet", "artifacts/retarget/test.parquet"):
                offenders.append(f"{path.name}:{node.lineno}")
    assert offenders == []


def test_validation_is_carved_from_the_training_clips_per_skill():
    from uniexo.motion.split import split_clips

    skills = ["walk"] * 20 + ["run"] * 3 + ["stand"]
    first = split_clips(skills, [0.0] * 24, [4.0] * 24, 0.1, 0)
    train = [i for i, s in enumerate(first) if s == "train"]
    carved = split_clips([skills[i] for i in train], [0.0] * len(train), [4.0] * len(train), 0.1, 1)
    val = {skills[train[j]] for j, s in enumerate(carved) if s == "test"}
    assert val == {"walk", "run"} and "stand" not in val  # one clip of a skill stays in training


TABLE_I_TRAIN = {"walk": 428, "turn": 144, "backward": 108, "run": 147}  # paper Table I, 827 clips
TABLE_I_TEST = {"walk": 48, "turn": 19, "backward": 10, "run": 16}  # 93 clips


def _split_counts(profile: str) -> dict[str, dict[str, int]]:
    """Clips per split and skill that the data stage's split gives the embedded set of `profile` (the split reads
    only each skill's count: the headings and lengths order clips inside a skill)."""
    from collections import Counter

    from uniexo.config import load_config
    from uniexo.motion.split import split_with_validation

    d = load_config("params.yaml", overrides={"profile": profile}).data
    skills = [s for s, n in d.synthetic.clips_per_skill.items() for _ in range(n)]
    zeros = [0.0] * len(skills)
    split = split_with_validation(skills, zeros, zeros, d.test_fraction, d.validation_fraction, 0)
    return {k: dict(Counter(s for s, x in zip(skills, split) if x == k)) for k in ("train", "validation", "test")}


def test_the_paper_profile_trains_on_table_is_clips_with_the_validation_split_on_top():
    counts = _split_counts("paper")
    assert {s: counts["train"][s] for s in TABLE_I_TRAIN} == TABLE_I_TRAIN
    assert {s: counts["validation"][s] for s in TABLE_I_TRAIN} == {"walk": 48, "turn": 16, "backward": 12, "run": 16}
    test = {s: counts["test"][s] for s in TABLE_I_TEST}
    assert test == {"walk": 48, "turn": 16, "backward": 12, "run": 16}
    assert abs(sum(test.values()) - sum(TABLE_I_TEST.values())) <= 1  # 92 against Table I's 93
    from uniexo.config import load_config

    assert load_config("params.yaml", overrides={"profile": "paper"}).stitch.num_sequences == 600  # Table I


def test_the_smoke_profile_stays_small_and_keeps_every_split():
    counts = _split_counts("smoke")
    assert sum(counts["train"].values()) <= 10
    assert all(counts[k].get(s, 0) >= 1 for k in counts for s in TABLE_I_TRAIN)
