"""Developer tools of the repository itself: `uniexo dev deps` checks or fixes dvc.yaml's code deps."""

from __future__ import annotations

from pathlib import Path

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, help=__doc__.splitlines()[0])


@app.command("deps")
def deps_cmd(
    root: Path = typer.Option(Path("."), "--root", help="the checkout whose dvc.yaml and src/ to compare"),
    write: bool = typer.Option(False, "--write", help="fix dvc.yaml's code deps in place"),
    check: bool = typer.Option(False, "--check", help="exit 1 if any stage's code deps are off"),
) -> None:
    """Compare each dvc.yaml stage's code deps with the code it runs; print what is missing or needless."""
    from uniexo.dev.deps import all_problems, fix_deps  # lazy: pipeline.dvcfile (yaml); --help must not pay

    root = root.resolve()
    problems = all_problems(root)
    for stage, (missing, needless) in problems.items():
        typer.echo(f"{stage}: missing {missing}, needless {needless}")
    if write and problems:
        dvc_yaml = root / "dvc.yaml"
        dvc_yaml.write_text(fix_deps(dvc_yaml.read_text(), root))
        left = all_problems(root)
        typer.echo(
            f"dvc.yaml: code deps of {len(problems)} stage(s) fixed" + (f", {len(left)} still off" if left else "")
        )
        problems = left
    elif not problems:
        typer.echo("dvc.yaml: every stage's code deps are the code it runs")
    if check and problems:
        raise typer.Exit(1)
