"""dvc.yaml as the stages read it: the code fingerprint a training stage's resume identity carries."""

from __future__ import annotations

import textwrap

from uniexo.pipeline.dvcfile import code_fingerprint

DVC_YAML = """\
stages:
  finetune:
    cmd: python stages/finetune.py
    deps:
      - stages/finetune.py
      - src/uniexo/pipeline/finetune.py
      - src/uniexo/rl
      - artifacts/stitch
"""


def _checkout(tmp_path):
    for rel, text in {
        "stages/finetune.py": "run()\n",
        "src/uniexo/pipeline/finetune.py": "def run(): pass\n",
        "src/uniexo/rl/trainer.py": "class PpoTrainer: ...\n",
        "src/uniexo/eval/report.py": "def report(): ...\n",
        "artifacts/stitch/sequences.parquet": "data v1",
    }.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    (tmp_path / "dvc.yaml").write_text(textwrap.dedent(DVC_YAML))
    return tmp_path


def test_the_fingerprint_covers_the_stage_body_and_only_the_code_it_runs(tmp_path):
    """Was: `training/` and `rl/` only, so an edit of pipeline/finetune.py resumed the old run (0 iterations)."""
    root = _checkout(tmp_path)
    before = code_fingerprint("finetune", root)
    (root / "src/uniexo/eval/report.py").write_text("def report(): return 1\n")  # not a dep: same code
    (root / "artifacts/stitch/sequences.parquet").write_text("data v2")  # an input, hashed apart
    assert code_fingerprint("finetune", root) == before
    (root / "src/uniexo/pipeline/finetune.py").write_text("def run(): return 2\n")
    edited = code_fingerprint("finetune", root)
    assert edited != before
    (root / "src/uniexo/rl/new_module.py").write_text("x = 1\n")  # a new file in a listed folder
    assert code_fingerprint("finetune", root) != edited


def test_without_a_dvc_yaml_the_whole_package_is_fingerprinted(tmp_path):
    assert len(code_fingerprint("finetune", tmp_path)) == 16
    assert code_fingerprint("finetune", tmp_path) == code_fingerprint("train_expert@walk", tmp_path)
