"""The `uniexo` command line: each subcommand runs one stage's functions on explicit inputs.

Heavy imports (mujoco, mink, torch, mlflow) stay inside the subcommands so `uniexo --help`
answers in well under a second.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__.splitlines()[0])


def main() -> None:
    app()


if __name__ == "__main__":
    main()
