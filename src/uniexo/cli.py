"""The `uniexo` command line: each subcommand runs one stage's functions on explicit inputs.

Heavy imports (mujoco, mink, torch, mlflow) stay inside the subcommands so `uniexo --help`
answers in well under a second.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__.splitlines()[0])


def _fail(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(2)


@app.command("params")
def params_cmd(
    path: Path = typer.Option(Path("params.yaml"), "--params", help="params file"),
    profile: Optional[str] = typer.Option(None, help="override the profile (smoke | paper)"),
) -> None:
    """Validate params.yaml and print the resolved configuration of the active profile."""
    import dataclasses
    import json

    from uniexo.config import load_config
    from uniexo.errors import InputError

    try:
        cfg = load_config(path, overrides={"profile": profile} if profile else None)
    except InputError as exc:
        _fail(exc)
    typer.echo(json.dumps(dataclasses.asdict(cfg), indent=2))


@app.command("stitch")
def stitch_cmd(
    motion: Path = typer.Argument(..., help="motion Parquet in the retarget schema (e.g. artifacts/retarget/train.parquet)"),
    out: Path = typer.Option(..., "--out", help="output folder: sequences.parquet + provenance.parquet"),
    sequences: int = typer.Option(3, help="number of transition sequences"),
    seed: int = typer.Option(0),
    stand_seconds: float = typer.Option(1.5),
    blend_seconds: float = typer.Option(0.5),
) -> None:
    """Build transition sequences from retargeted clips (2-4 clips through a 1.5 s standing pose)."""
    from dataclasses import asdict

    import pandas as pd

    from uniexo.errors import InputError
    from uniexo.io import write_parquet
    from uniexo.motion.schema import read_motion, to_table
    from uniexo.motion.stitch import stitch_sequences

    try:
        seqs, prov, worst = stitch_sequences(read_motion(motion), sequences, 2, 4, stand_seconds, blend_seconds, seed)
    except InputError as exc:
        _fail(exc)
    import pyarrow as pa

    write_parquet(out / "sequences.parquet", to_table(seqs))
    write_parquet(out / "provenance.parquet", pa.Table.from_pandas(pd.DataFrame([asdict(p) for p in prov]), preserve_index=False))
    typer.echo(f"{len(seqs)} sequences -> {out}; worst junction {worst['max_junction_jump_m'] * 100:.3f} cm")


@app.command("relog")
def relog_cmd(
    root: Path = typer.Option(Path("."), "--root", help="checkout whose .mlflow-pending/ to replay"),
) -> None:
    """Re-log stage runs saved in .mlflow-pending/ while MLflow was unreachable (to MLFLOW_TRACKING_URI)."""
    from uniexo.tracking import RelogError, pending, relog_pending, tracking_uri

    waiting = len(pending(root))
    if not waiting:
        typer.echo(f"nothing to re-log in {root / '.mlflow-pending'}")
        return
    try:
        ids = relog_pending(root)
    except RelogError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1)
    typer.echo(f"re-logged {len(ids)} run(s) to {tracking_uri(root)}: {' '.join(ids)}")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
