"""A reward term as one registry entry beside its function, as mjlab's `RewardTermCfg(func=, weight=, params=)`.

A rewards module (`envs.rewards`, `envs.exo.rewards`) defines each term's function and, next to it, its entry in
that module's `TERMS`: the function, the paper's weight and the paper's parameters (alpha, gains). The params
section that sets the weights (`env.rewards`, `coadapt.exo.rewards`) takes its defaults and its known names from
the registry, so a new term is its function with its entry, and its line in params.yaml.

A term function is called as ``func(env, **params, **context)``: `params` are the term's own numbers (from
params.yaml), `context` the task's values the function asks for by argument name (the exo task's `omega_scale`,
say), so that no task module names its terms one by one.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from uniexo.errors import InputError


@dataclass(frozen=True)
class RewardTerm:
    """One term of a reward sum: ``weight * func(env, **params, **context)``; `weight` and `params` are the paper's,
    the defaults of the term's params entry. `switch`: the task flag that turns the term on (None: always on)."""

    func: Callable[..., Any]
    weight: float
    params: Mapping[str, float] = field(default_factory=dict)
    switch: str | None = None


def check_names(terms: Mapping[str, RewardTerm], given: Mapping[str, Any], where: str, key: str = "rewards") -> None:
    """`given` (the config's mapping at dotted `key`) sets every term of the registry and nothing else: an unknown
    name would be a typo left unused, a missing one a term without its params value."""
    unknown = sorted(set(given) - set(terms))
    if unknown:
        raise InputError(where, f"not a reward term (the terms are {list(terms)})", field=f"{key}.{unknown[0]}")
    missing = [name for name in terms if name not in given]
    if missing:
        raise InputError(
            where, f"no value for this reward term (write each of {list(terms)})", field=f"{key}.{missing[0]}"
        )


def context_args(func: Callable[..., Any], context: Mapping[str, Any]) -> dict[str, Any]:
    """The `context` values `func` takes by argument name."""
    return {k: v for k, v in context.items() if k in inspect.signature(func).parameters}


def mjlab_terms(
    terms: Mapping[str, RewardTerm],
    values: Mapping[str, tuple[float, Mapping[str, float]]],
    context: Mapping[str, Any] | None = None,
    flags: Mapping[str, bool] | None = None,
) -> dict[str, Any]:
    """mjlab `RewardTermCfg`s in registry order (the reward sum adds them in that order): `values` maps a term's
    name to its (weight, params) from the config; a term with a `switch` is on only where `flags[switch]` is."""
    from mjlab.managers.reward_manager import RewardTermCfg  # lazy: mjlab is slow; the params sections import this

    flags = flags or {}
    out = {}
    for name, term in terms.items():
        if term.switch is not None and not flags[term.switch]:
            continue
        weight, params = values[name]
        out[name] = RewardTermCfg(
            func=term.func, weight=weight, params={**params, **context_args(term.func, context or {})}
        )
    return out
