"""The one params loader: types, ranges and validate() hooks reported by dotted key."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from uniexo.errors import InputError
from uniexo.typed_config import bounds, build


@dataclass(frozen=True)
class Inner:
    gain: float = field(default=1.0, metadata=bounds(gt=0, le=10))
    limits: tuple[float, float] = field(default=(0.0, 1.0), metadata=bounds(ge=0))
    counts: dict[str, int] = field(default_factory=dict, metadata=bounds(ge=1))
    low: float = 0.0
    high: float = 1.0

    def validate(self) -> None:
        if self.low > self.high:
            raise InputError("Inner", "low exceeds high", field="low")


@dataclass
class Outer:
    name: str = "x"
    inner: Inner = field(default_factory=Inner)
    limit: float | None = field(default=None, metadata=bounds(ge=0))


@dataclass
class PostInit:
    n: int = 1

    def __post_init__(self) -> None:
        if self.n == 13:
            raise InputError("PostInit", "unlucky", field="n")


@pytest.mark.parametrize(
    "data, key, problem",
    [
        ({"inner": {"gain": 0}}, "sec.inner.gain", "> 0 and <= 10"),
        ({"inner": {"gain": 11}}, "sec.inner.gain", "<= 10"),
        ({"inner": {"gain": float("nan")}}, "sec.inner.gain", "finite"),
        ({"inner": {"gain": float("inf")}}, "sec.inner.gain", "finite"),
        ({"inner": {"limits": [0.5, -1.0]}}, "sec.inner.limits[1]", ">= 0"),
        ({"inner": {"limits": [0.5]}}, "sec.inner.limits", "2 items"),
        ({"inner": {"counts": {"walk": 0}}}, "sec.inner.counts.walk", ">= 1"),
        ({"inner": {"low": 2.0}}, "sec.inner.low", "low exceeds high"),
        ({"inner": {"gainn": 1.0}}, "sec.inner.gainn", "unknown key"),
        ({"inner": 3}, "sec.inner", "mapping"),
        ({"limit": -1.0}, "sec.limit", ">= 0"),
        ({"limit": "big"}, "sec.limit", "or null"),
        ({"name": 5}, "sec.name", "string"),
    ],
)
def test_errors_name_the_dotted_key_and_the_file(data, key, problem):
    with pytest.raises(InputError) as info:
        build(Outer, data, where="p.yaml", prefix="sec")
    assert info.value.field == key and info.value.where == "p.yaml"
    assert problem in info.value.problem


def test_post_init_errors_are_reported_under_the_prefix():
    with pytest.raises(InputError) as info:
        build(PostInit, {"n": 13}, where="p.yaml", prefix="a.b")
    assert (info.value.where, info.value.field) == ("p.yaml", "a.b.n")


def test_builds_typed_values_and_keeps_defaults():
    cfg = build(Outer, {"inner": {"limits": [1, 2], "counts": {"walk": 2}}, "limit": None}, where="p")
    assert cfg.inner.limits == (1.0, 2.0) and isinstance(cfg.inner.limits[0], float)
    assert cfg.inner.counts == {"walk": 2} and cfg.inner.gain == 1.0 and cfg.limit is None


def test_profile_values_resolve_only_when_a_profile_is_given():
    data = {"inner": {"gain": {"smoke": 2.0, "paper": 3.0}}}
    assert build(Outer, data, where="p", profile="paper").inner.gain == 3.0
    with pytest.raises(InputError, match="number"):
        build(Outer, data, where="p")  # e.g. a checkpoint's config: no profiles there


def test_a_new_section_is_one_field():
    from uniexo.config import Config

    @dataclass
    class WithTraining(Config):
        train_expert: Inner = field(default_factory=Inner)

    cfg = build(
        WithTraining,
        {"profile": "paper", "train_expert": {"gain": {"smoke": 1.0, "paper": 4.0}}},
        where="params.yaml",
        profile="paper",
    )
    assert cfg.train_expert.gain == 4.0
    with pytest.raises(InputError) as info:
        build(WithTraining, {"train_expert": {"gain": -1.0}}, where="params.yaml", profile="smoke")
    assert info.value.field == "train_expert.gain"


def test_unsupported_annotation_is_a_programming_error():
    @dataclass
    class Odd:
        s: set[int] = field(default_factory=set)

    with pytest.raises(TypeError, match="not supported"):
        build(Odd, {"s": [1]}, where="p")
