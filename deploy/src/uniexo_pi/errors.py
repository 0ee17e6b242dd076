"""Errors that name where the problem is, as on the training side (which this package cannot import)."""

from __future__ import annotations

from pathlib import Path


class DeployError(ValueError):
    """Bad bundle, config or device input: the message names the file, the field and the expectation."""

    def __init__(self, where: str | Path, problem: str, *, field: str | None = None):
        self.where = str(where)
        self.field = field
        self.problem = problem
        super().__init__(f"{self.where}" + (f" [{field}]" if field else "") + f": {problem}")


class BundleIntegrityError(DeployError):
    """A bundle file is missing or its sha256 differs from the manifest: never run such a bundle."""


class MotorFault(RuntimeError):
    """The motors or their CAN link failed (error bits, no reply, a send that keeps failing).

    `uniexo-pi run` exits with code 3 on it, which the systemd unit lists in
    RestartPreventExitStatus: torque comes back only after a person has looked.
    """


class MotorIOError(MotorFault):
    """A CAN send or receive that failed for good (after the bounded retries of a transient error)."""
