"""The out-of-core aggregate set: rounds grow it (each round's directory self-contained, earlier shards
hard-linked), a fresh process reads identical counts and data, iteration holds one shard at a time
whatever the number of rounds, and bad manifests or shards name the file and field."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from uniexo.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
T = 6


def _round(n: int, r: int) -> dict:
    """n sequences whose `reference` obs carries a unique id (round * 1000 + index) at every step."""
    ids = torch.arange(n, dtype=torch.float32) + 1000 * r
    g = torch.Generator().manual_seed(r)
    return {
        "obs": {"reference": ids[:, None, None].expand(n, T, 2).clone(), "proprio": torch.randn(n, T, 3, generator=g)},
        "teacher_actions": torch.randn(n, T, 4, generator=g),
        "skill_id": torch.randint(0, 4, (n, T), generator=g),
        "dones": torch.rand(n, T, generator=g) < 0.1,
    }


def _build(root: Path, sizes=(10, 7, 9), shard_sequences=4) -> list[Path]:
    from uniexo.learning.aggregate import append_round

    dirs, prev = [], None
    for r, n in enumerate(sizes):
        d = root / f"round{r}"
        append_round(d, r, _round(n, r), previous=prev, shard_sequences=shard_sequences)
        dirs.append(d)
        prev = d
    return dirs


def _digest(directory: Path, batch_size: int = 3, seed: int = 5) -> str:
    from uniexo.learning.aggregate import AggregateSet

    h = hashlib.sha256()
    for b in AggregateSet(directory).iter_batches(batch_size, seed=seed):
        for v in (*b["obs"].values(), b["teacher_actions"], b["skill_id"], b["dones"]):
            h.update(v.contiguous().numpy().tobytes())
    return h.hexdigest()


def test_rounds_grow_the_set_and_each_round_is_self_contained(tmp_path):
    from uniexo.learning.aggregate import AggregateSet

    d0, d1, d2 = _build(tmp_path)
    sets = [AggregateSet(d) for d in (d0, d1, d2)]
    assert [s.num_sequences for s in sets] == [10, 17, 26]
    assert sets[2].rounds == {0: 10, 1: 7, 2: 9} and sets[2].num_pairs == 26 * T
    assert [len(s.shards) for s in sets] == [3, 5, 8]  # ceil(10/4), + ceil(7/4), + ceil(9/4)
    assert sets[0].rounds == {0: 10}  # the previous round's output is untouched
    r0 = sets[0].shards[0]["file"]
    assert os.path.samefile(d0 / r0, d2 / r0)  # hard-linked, not copied
    assert torch.equal(sets[0].load_shard(0)["teacher_actions"], sets[2].load_shard(0)["teacher_actions"])
    shard = sets[2].load_shard(7)
    assert shard["obs"]["reference"].dtype == torch.float16 and shard["teacher_actions"].dtype == torch.float32
    assert shard["skill_id"].dtype == torch.int64 and shard["dones"].dtype == torch.bool
    ids = sorted(int(v) for b in sets[2].iter_batches(4) for v in b["obs"]["reference"][:, 0, 0])
    assert ids == list(range(10)) + list(range(1000, 1007)) + list(range(2000, 2009))  # every sequence once


def test_append_in_place_and_round_order(tmp_path):
    from uniexo.learning.aggregate import AggregateSet, append_round

    append_round(tmp_path / "set", 0, _round(5, 0))
    append_round(tmp_path / "set", 1, _round(3, 1))
    assert AggregateSet(tmp_path / "set").rounds == {0: 5, 1: 3}
    with pytest.raises(ValueError, match="after the set's last round 1"):
        append_round(tmp_path / "set", 1, _round(3, 1))
    bad = _round(3, 2)
    bad["teacher_actions"] = bad["teacher_actions"][..., :2]
    with pytest.raises(ValueError, match="differ"):
        append_round(tmp_path / "set", 2, bad)
    with pytest.raises(ValueError, match="already holds a set"):
        append_round(tmp_path / "set", 2, _round(3, 2), previous=tmp_path / "other")
    with pytest.raises(ValueError, match="the output directory itself"):
        append_round(tmp_path / "set", 2, _round(3, 2), previous=tmp_path / "set")


def test_fresh_process_reads_identical_counts_and_data(tmp_path):
    d = _build(tmp_path)[-1]
    code = (
        "import json, sys\n"
        "from tests.learning.test_aggregate import _digest\n"
        "from uniexo.learning.aggregate import AggregateSet\n"
        "s = AggregateSet(sys.argv[1])\n"
        "print(json.dumps({'n': s.num_sequences, 'rounds': s.rounds, 'digest': _digest(s.directory)}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(d)], cwd=ROOT, capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got == {"n": 26, "rounds": {"0": 10, "1": 7, "2": 9}, "digest": _digest(d)}
    assert _digest(d, seed=6) != _digest(d)  # the digest sees the order: the comparison is not vacuous


def test_iteration_holds_one_shard_whatever_the_number_of_rounds(tmp_path):
    from uniexo.learning.aggregate import AggregateSet

    for d in _build(tmp_path, sizes=(8, 8, 8, 8), shard_sequences=3):
        s = AggregateSet(d)
        batches = list(s.iter_batches(5, seed=1))
        assert s.shard_loads == len(s.shards) and s.peak_live_shards == 1
        assert sum(b["dones"].shape[0] for b in batches) == s.num_sequences
        assert all(b["dones"].shape[0] == 5 for b in batches[:-1])
    # the bound is real: a caller keeping shards alive shows up in the count
    kept = [s._load(i) for i in range(3)]
    assert s.peak_live_shards == 3 and len(kept) == 3


def _corrupt(path: Path, edit) -> None:
    m = json.loads(path.read_text())
    edit(m)
    path.write_text(json.dumps(m))


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda m: m.update(format="other"), "format"),
        (lambda m: m.update(sequence_length=0), "sequence_length"),
        (lambda m: m["fields"].pop("dones"), "fields"),
        (lambda m: m["fields"]["teacher_actions"].update(dtype="float64"), "fields.teacher_actions.dtype"),
        (lambda m: m["fields"]["skill_id"].update(shape=[T + 1]), "fields.skill_id.shape"),
        (lambda m: m["shards"][1].update(file="missing.pt"), "shards[1].file"),
        (lambda m: m["shards"][1].update(file="../round0/r00-00000.pt"), "shards[1].file"),
        (lambda m: m["shards"][0].update(sequences=0), "shards[0].sequences"),
        (lambda m: m["shards"][0].update(round="0"), "shards[0].round"),
        (lambda m: m.update(total_sequences=3), "total_sequences"),
        (lambda m: m["rounds"].update({"0": 1}), "rounds"),
    ],
)
def test_manifest_errors_name_the_file_and_field(tmp_path, edit, field):
    from uniexo.learning.aggregate import AggregateSet

    d = _build(tmp_path, sizes=(10, 7))[-1]
    _corrupt(d / "manifest.json", edit)
    with pytest.raises(InputError) as exc:
        AggregateSet(d)
    assert exc.value.where == str(d / "manifest.json") and exc.value.field == field


def test_a_shard_that_disagrees_with_the_manifest_is_named(tmp_path):
    from uniexo.learning.aggregate import AggregateSet

    d = _build(tmp_path, sizes=(10,))[-1]
    s = AggregateSet(d)
    path = d / s.shards[1]["file"]
    data = torch.load(path, weights_only=True)
    data["teacher_actions"] = data["teacher_actions"][:, :, :2].clone()
    torch.save(data, path)
    with pytest.raises(InputError) as exc:
        list(AggregateSet(d).iter_batches(100))
    assert exc.value.where == str(path) and exc.value.field == "teacher_actions"
    path.write_bytes(b"not a torch file")
    with pytest.raises(InputError, match="unreadable shard"):
        AggregateSet(d).load_shard(1)
    with pytest.raises(InputError, match="no aggregate-set manifest"):
        AggregateSet(tmp_path / "nowhere")
