"""What the terminal shows: the simulation libraries quiet by default, all of their output with `UNIEXO_VERBOSE=1`.

A smoke `dvc repro` builds a few dozen envs. Warp logs every kernel module it loads (about 500 lines) and
mjlab prints its seed line and its manager tables for each env (about 2,300 lines); neither says anything
the stage's own start line does not (`uniexo.pipeline.plan`).
"""

from __future__ import annotations

import os

VERBOSE_ENV = "UNIEXO_VERBOSE"


def verbose(env: dict[str, str] | None = None) -> bool:
    """Whether the user asked for the libraries' own output (`UNIEXO_VERBOSE=1`)."""
    return (os.environ if env is None else env).get(VERBOSE_ENV, "").strip().lower() in ("1", "true", "yes")


def _silent(message: str, color: str = "green") -> None:
    """mjlab's `print_info`, muted: its env tables, manager tables and seed line."""


def quiet_simulation() -> None:
    """Before an env is built: Warp logs warnings and errors only, mjlab's `print_info` prints nothing; with
    `UNIEXO_VERBOSE=1` both as they come. Process-wide settings, set again by every env build (cheap)."""
    import warp  # lazy: only env builders call this, and they have imported warp already
    from mjlab.envs import manager_based_rl_env  # lazy: as warp
    from mjlab.utils.logging import print_info

    loud = verbose()
    warp.config.log_level = warp.LOG_INFO if loud else warp.LOG_WARNING  # module loads ("... took 0.4 ms (cached)")
    manager_based_rl_env.print_info = print_info if loud else _silent  # that module's name for print_info
