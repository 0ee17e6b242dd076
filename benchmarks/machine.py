"""What every benchmark records about where and what it ran: the device's name and the code commit."""

from __future__ import annotations

import os
import platform
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def device_name(device: str) -> str:
    if device.startswith("cuda"):
        try:
            out = (
                subprocess.run(
                    ["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"],
                    capture_output=True,
                    text=True,
                    check=True,
                )
                .stdout.strip()
                .splitlines()
            )
            idx = int(device.split(":")[1]) if ":" in device else 0
            return out[idx].strip()
        except (OSError, subprocess.CalledProcessError, IndexError):
            import torch

            return torch.cuda.get_device_name(0)
    return f"cpu: {platform.processor() or platform.machine()} ({os.cpu_count()} cores, Warp CPU device)"


def code_commit() -> str | None:
    """The checkout's short commit (`uniexo.provenance.git_state`: UNIEXO_COMMIT first, since a copied checkout,
    the GPU host's, may carry a `.git` older than its files), `-dirty` when the sources differ from it, so a record
    never names a commit that lacks the code it ran."""
    from uniexo.provenance import COMMIT_ENV, git_state

    state = git_state(ROOT)
    commit = state["git_commit"]
    if commit == "unknown":
        return None
    short = commit if os.environ.get(COMMIT_ENV) else commit[:7]
    return short + ("-dirty" if state["git_dirty"] else "")


def sync(device: str) -> None:
    """Wait for the device's queued work, so a wall-clock interval covers it (a no-op off CUDA)."""
    import torch

    if device.startswith("cuda"):
        torch.cuda.synchronize()
