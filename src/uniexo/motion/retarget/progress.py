"""A terminal progress bar for long loops (rich, imported only when shown)."""

from __future__ import annotations


def progress_bar(enabled: bool, total: int, label: str):
    """A transient rich progress bar and its task, or None when disabled or empty."""
    if not enabled or total == 0:
        return None
    from rich.progress import Progress  # lazy: ~40 ms; the retarget section config imports this package

    bar = Progress(transient=True)
    task = bar.add_task(label, total=total)
    bar.start()
    return bar, task
