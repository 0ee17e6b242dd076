"""rsl_rl's multi-GPU support, started from torchrun's environment (and on CPUs with gloo).

rsl_rl's PPO averages gradients over ranks (`reduce_parameters`), all-reduces the KL for the
adaptive learning rate and broadcasts the initial parameters; it needs only `multi_gpu_cfg`.
Its runner would start NCCL on `cuda:<local rank>` unconditionally; here the backend follows the
device, so the same code path is tested on CPUs with gloo.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class DistInfo:
    world_size: int = 1
    rank: int = 0
    local_rank: int = 0

    @property
    def is_distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    def multi_gpu_cfg(self) -> dict | None:
        if not self.is_distributed:
            return None
        return {"global_rank": self.rank, "local_rank": self.local_rank, "world_size": self.world_size}


def from_environment() -> DistInfo:
    return DistInfo(int(os.getenv("WORLD_SIZE", "1")), int(os.getenv("RANK", "0")), int(os.getenv("LOCAL_RANK", "0")))


def init(device: str) -> tuple[DistInfo, str]:
    """Start the process group under torchrun; returns the info and this rank's device."""
    info = from_environment()
    if not info.is_distributed:
        return info, device
    if not torch.distributed.is_initialized():
        backend = "nccl" if device.startswith("cuda") else "gloo"
        torch.distributed.init_process_group(backend=backend, rank=info.rank, world_size=info.world_size)
    if device.startswith("cuda"):
        device = f"cuda:{info.local_rank}"
        torch.cuda.set_device(info.local_rank)
    return info, device
