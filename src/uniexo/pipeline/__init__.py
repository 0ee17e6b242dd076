"""Stage bodies: what each DVC stage does, run by `stages/*.py` through `stage_main` and shared with the CLI."""
