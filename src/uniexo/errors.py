"""One error type for bad input, so every stage reports the file, the field and the expectation."""

from __future__ import annotations

import math
from pathlib import Path


class InputError(ValueError):
    """Bad input data or configuration.

    The message always names where the problem is (a file, a params key) and what was expected,
    so a user can fix it without reading a traceback.
    """

    def __init__(self, where: str | Path, problem: str, *, field: str | None = None):
        self.where = str(where)
        self.field = field
        self.problem = problem
        location = f"{self.where}" + (f" [{field}]" if field else "")
        super().__init__(f"{location}: {problem}")


class NonFiniteError(RuntimeError):
    """A training value turned NaN or infinite: the stage stops there, before it writes any output."""


def check_finite(where: str, step: str, **values) -> None:
    """Raise `NonFiniteError` naming `where` (the stage), `step` (e.g. "iteration 12") and the first value that holds
    a NaN or an infinity. Values: floats, or torch tensors (one device read each), or iterables of tensors
    (a model's parameters)."""
    for name, value in values.items():
        if isinstance(value, (int, float)):
            bad, total = (0 if math.isfinite(value) else 1), 1
        else:
            import torch  # lazy: torch is slow to import and every stage imports uniexo.errors

            tensors = [value] if isinstance(value, torch.Tensor) else [t.detach() for t in value]
            bad = int(sum((~torch.isfinite(t)).sum() for t in tensors)) if tensors else 0
            total = sum(t.numel() for t in tensors)
        if bad:
            raise NonFiniteError(
                f"{where}: {step}: {name} is not finite ({bad} of {total} values NaN or infinite); stopped before "
                "writing any output (check the learning rate, the inputs and the checkpoints this stage loads)"
            )


class TimeBudgetReached(RuntimeError):
    """A training stage used its `max_minutes`: its state is saved and it stops without writing outputs, so that a
    later run with `resume: true` (this machine or another, the state carried) continues where it stopped."""

    def __init__(self, where: str, iteration: int, total: int, state: str):
        self.iteration, self.total, self.state = iteration, total, state
        super().__init__(
            f"{where}: time budget (max_minutes) reached after iteration {iteration} of {total}; "
            f"training state saved to {state}; run the stage again with resume: true to continue"
        )
