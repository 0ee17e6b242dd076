"""One error type for bad input, so every stage reports the file, the field and the expectation."""

from __future__ import annotations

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
