"""The `uniexo` command line: each subcommand runs one stage's functions on explicit inputs.

Heavy imports (mujoco, mink, torch, mlflow) stay inside the subcommands so `uniexo --help`
answers in well under a second.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Optional

import typer

from uniexo.dev.cli import app as dev_app
from uniexo.errors import InputError

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__.splitlines()[0])
app.add_typer(dev_app, name="dev")


def _fail(exc: Exception) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(2)


@app.command("params")
def params_cmd(
    path: Path = typer.Option(Path("params.yaml"), "--params", help="params file"),
    profile: Optional[str] = typer.Option(None, help="override the profile (smoke | paper)"),
) -> None:
    """Validate params.yaml and print the resolved configuration of the active profile."""
    from uniexo.config import load_config  # lazy: with typed_config ~8 ms (+12 %); --help must not pay for it

    try:
        cfg = load_config(path, overrides={"profile": profile} if profile else None)
    except InputError as exc:
        _fail(exc)
    typer.echo(json.dumps(dataclasses.asdict(cfg), indent=2))


@app.command("summary")
def summary_cmd(
    root: Path = typer.Option(Path("."), "--root", help="checkout whose reports/ and dvc.yaml to read"),
    since: Optional[float] = typer.Option(
        None, help="Unix time the run began: stages that finished before it count as cached (default: latest run)"
    ),
) -> None:
    """The pipeline on one screen: each stage (ran or cached, wall time, a headline number), Tables II-III."""
    from uniexo.summary import summary  # lazy: yaml and dvc.yaml parsing (~80 ms); --help must not pay for it

    typer.echo(summary(root, since=since))


@app.command("retarget")
def retarget_cmd(
    files: list[Path] = typer.Argument(..., help="motion files: CMU BVH, SMPL joint-position .npz, MyoSkeleton .npz"),
    out: Path = typer.Option(..., "--out", help="output folder: motion.parquet + quality.parquet"),
    skill: Optional[str] = typer.Option(
        None, help="skill label of every file (default: from a MANIFEST.tsv beside them)"
    ),
    on_bad_clip: str = typer.Option("error", "--on-bad-clip", help="error | skip"),
    workers: int = typer.Option(2, help="processes (one clip each at a time)"),
) -> None:
    """Retarget motion files to MyoLeg (100 Hz) and write the motion and per-clip quality tables."""
    from uniexo.motion.retarget import RetargetConfig, retarget_files  # lazy: scipy, mujoco, mink; --help must not pay
    from uniexo.pipeline.common import check_writable  # lazy: loads uniexo.tracking (~15 ms); --help must not pay
    from uniexo.pipeline.retarget import QUALITY_COLUMNS, write_retarget  # lazy: as pipeline.common

    try:
        check_writable(out)
        motions, quality, skipped = retarget_files(
            files, skill, RetargetConfig(), on_bad_clip=on_bad_clip, workers=workers
        )
    except InputError as exc:
        _fail(exc)
    for where, why in skipped:
        typer.echo(f"skipped {where}: {why}", err=True)
    if not motions:
        _fail(InputError(", ".join(map(str, files)), "no clip could be retargeted; nothing written"))
    written = write_retarget(out, motions, quality)
    typer.echo(quality[list(QUALITY_COLUMNS)].to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    typer.echo(
        f"{len(motions)} clips -> {', '.join(map(str, written))}" + (f"; {len(skipped)} skipped" if skipped else "")
    )


@app.command("stitch")
def stitch_cmd(
    motion: Path = typer.Argument(
        ..., help="motion Parquet in the retarget schema (e.g. artifacts/retarget/train.parquet)"
    ),
    out: Path = typer.Option(..., "--out", help="output folder: sequences.parquet + provenance.parquet"),
    sequences: int = typer.Option(3, help="number of transition sequences"),
    seed: int = typer.Option(0),
    stand_seconds: float = typer.Option(1.5),
    blend_seconds: float = typer.Option(0.5),
) -> None:
    """Build transition sequences from retargeted clips (2-4 clips through a 1.5 s standing pose)."""
    from uniexo.motion.schema import read_motion  # lazy: numpy (~120 ms); --help must not pay for it
    from uniexo.pipeline.common import check_writable  # lazy: loads uniexo.tracking (~15 ms); --help must not pay
    from uniexo.pipeline.stitch import stitch_and_write  # lazy: as pipeline.common
    from uniexo.sections.stitch import StitchConfig  # lazy: loads typed_config (as uniexo.config in params)

    try:
        check_writable(out)
        s = StitchConfig(num_sequences=sequences, stand_seconds=stand_seconds, blend_seconds=blend_seconds)
        seqs, worst = stitch_and_write(read_motion(motion), s, seed, out)
    except InputError as exc:
        _fail(exc)
    typer.echo(f"{len(seqs)} sequences -> {out}; worst junction {worst['max_junction_jump_m'] * 100:.3f} cm")


@app.command("relog")
def relog_cmd(
    root: Path = typer.Option(Path("."), "--root", help="checkout whose .mlflow-pending/ to replay"),
) -> None:
    """Re-log stage runs saved in .mlflow-pending/ while MLflow was unreachable (to MLFLOW_TRACKING_URI)."""
    from uniexo.tracking import RelogError, pending, relog_pending, tracking_uri  # lazy: ~15 ms; --help must not pay

    waiting = len(pending(root))
    if not waiting:
        typer.echo(f"nothing to re-log in {root / '.mlflow-pending'}")
        return
    corrupt: list = []
    try:
        ids = relog_pending(root, corrupt=corrupt)
    except RelogError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1)
    finally:
        for aside, why in corrupt:
            typer.echo(f"skipped {aside.name.removesuffix('.corrupt')}: {why}; kept as {aside}", err=True)
    typer.echo(f"re-logged {len(ids)} run(s) to {tracking_uri(root)}: {' '.join(ids)}")
    if corrupt:
        raise typer.Exit(1)


@app.command("export")
def export_cmd(
    checkpoint: Path = typer.Argument(..., help="exo controller checkpoint (uniexo.policies.exo_controller format)"),
    out: Path = typer.Option(..., "--out", help="bundle directory to write"),
    motion: Optional[Path] = typer.Option(None, help="retarget Parquet whose hip kinematics give the parity windows"),
    register: bool = typer.Option(True, help="register the bundle in the MLflow model registry"),
    run_id: list[str] = typer.Option([], "--run-id", help="MLflow runs the checkpoint came from (repeatable)"),
) -> None:
    """Export the exoskeleton controller to an ONNX bundle (parity-checked) and register it."""
    from uniexo.export.bundle import export_bundle, windows_from_motion  # lazy: torch; --help must not pay for it

    try:
        windows = windows_from_motion(motion) if motion else None
        manifest = export_bundle(checkpoint, out, windows=windows, source_run_ids=run_id)
        info = {
            "bundle": str(out),
            "bundle_sha256": manifest["bundle_sha256"],
            "parity_max_abs_err": manifest["parity_max_abs_err"],
        }
        if register:  # an unreachable server: one warning line, the bundle stays written
            from uniexo.export.registry import register_or_warn  # lazy: ~7 ms, needed only with --register

            info["registry"] = register_or_warn(out, source_run_ids=run_id, warn=lambda m: typer.echo(m, err=True))
    except InputError as exc:
        _fail(exc)
    typer.echo(json.dumps(info, indent=2))


@app.command("deploy")
def deploy_cmd(
    bundle: str = typer.Argument(..., help="bundle directory or models:/uniexo-exo-controller/VERSION"),
    host: Optional[str] = typer.Option(None, help="the Pi (default: $UNIEXO_PI_HOST)"),
    user: Optional[str] = typer.Option(None, help="ssh user (default: $UNIEXO_PI_USER)"),
    key: Optional[str] = typer.Option(None, help="ssh private key (default: $UNIEXO_PI_KEY)"),
    port: int = typer.Option(22, help="ssh port"),
    device_config: Optional[Path] = typer.Option(None, help="device.yaml to install on the Pi"),
    dry_run: bool = typer.Option(False, "--dry-run", help="print every command, run none"),
) -> None:
    """Flash a bundle and the Pi runtime over SSH; the Pi verifies sha256 before the service starts."""
    from uniexo.export.flash import FlashTarget, flash  # lazy: ~10 ms of ssh/bundle code; --help must not pay

    try:
        target = FlashTarget.from_env(host, user, key, port=port)
        res = flash(bundle, target, device_config=device_config, dry_run=dry_run, echo=typer.echo)
    except InputError as exc:
        _fail(exc)
    except RuntimeError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(1)
    typer.echo(f"{'planned' if dry_run else 'flashed'} bundle {res['bundle_sha256']} on {res['host']}")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
