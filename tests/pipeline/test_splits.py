"""The test clips are Table II's alone: no stage but `evaluate` reads them; every other check uses the validation
clips carved from the training clips."""

from __future__ import annotations

import ast

from tests.pipeline.dvc_yaml import SRC, stages


def test_only_evaluate_depends_on_the_test_split():
    readers = sorted(
        {
            name.split("@")[0]
            for name, st in stages().items()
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
