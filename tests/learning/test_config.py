"""DaggerConfig: the paper's fixed values as defaults, ranges reported by dotted key."""

from __future__ import annotations

import pytest

from uniexo.errors import InputError


def test_defaults_are_the_papers_and_ranges_are_checked():
    from uniexo.learning.config import DaggerConfig
    from uniexo.typed_config import build

    cfg = build(DaggerConfig, {}, where="params.yaml", prefix="dagger")
    assert (cfg.rounds, cfg.sequence_length, cfg.lambda_kl, cfg.latent_rho) == (4, 30, 0.001, 0.95)
    assert build(DaggerConfig, {"max_grad_norm": None}, where="params.yaml").max_grad_norm is None
    for key, bad in (("latent_rho", 1.0), ("learning_rate", 0.0), ("batch_size", 0), ("optimizer", "lbfgs")):
        with pytest.raises(InputError) as exc:
            build(DaggerConfig, {key: bad}, where="params.yaml", prefix="dagger")
        assert exc.value.field == f"dagger.{key}" and exc.value.where == "params.yaml"
