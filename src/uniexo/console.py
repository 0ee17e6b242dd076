"""What the terminal shows: the simulation and RL libraries quiet by default, all their output with `UNIEXO_VERBOSE=1`.

A smoke `dvc repro` builds a few dozen envs. Warp logs every kernel module it loads (about 500 lines), mjlab
prints its seed line and its manager tables for each env (about 2,300 lines), and rsl_rl prints the actor and
critic modules layer by layer with the resolved observation sets (about 200 lines); none of it says anything
the stage's own start line does not (`uniexo.pipeline.plan`). Their warnings are untouched.
"""

from __future__ import annotations

import os

VERBOSE_ENV = "UNIEXO_VERBOSE"


def verbose(env: dict[str, str] | None = None) -> bool:
    """Whether the user asked for the libraries' own output (`UNIEXO_VERBOSE=1`)."""
    return (os.environ if env is None else env).get(VERBOSE_ENV, "").strip().lower() in ("1", "true", "yes")


def _silent(message: str, color: str = "green") -> None:
    """mjlab's `print_info`, muted: its env tables, manager tables and seed line."""


def quiet_libraries() -> None:
    """Before an env is built (and so before its trainer): Warp logs warnings and errors only, mjlab's
    `print_info` and rsl_rl's module and observation-set printouts print nothing; with `UNIEXO_VERBOSE=1`
    all of them as they come. Process-wide settings, set again by every env build (cheap)."""
    import rsl_rl.algorithms.ppo  # lazy: only env builders call this; warp, mjlab and torch are loaded by then
    import rsl_rl.utils.utils  # lazy: as above
    import warp  # lazy: as above
    from mjlab.envs import manager_based_rl_env  # lazy: as above
    from mjlab.utils.logging import print_info  # lazy: as above

    loud = verbose()
    warp.config.log_level = warp.LOG_INFO if loud else warp.LOG_WARNING  # module loads ("... took 0.4 ms (cached)")
    manager_based_rl_env.print_info = print_info if loud else _silent  # that module's name for print_info
    for module in (rsl_rl.algorithms.ppo, rsl_rl.utils.utils):  # their only prints: "Actor Model: ...", obs sets
        if loud:
            module.__dict__.pop("print", None)
        else:
            module.print = _silent_print


def _silent_print(*args, **kwargs) -> None:
    """`print` for a module whose printouts are muted (a module global shadows the builtin)."""
