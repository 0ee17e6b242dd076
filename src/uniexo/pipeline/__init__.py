"""Stage runners: what each DVC stage does, callable from `stages/*.py` and the CLI."""
