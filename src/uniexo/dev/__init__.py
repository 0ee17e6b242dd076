"""Developer tools of the project, as `uniexo dev ...` subcommands: code that checks and fixes the repository's own
files (dvc.yaml's code deps), not part of any stage."""
