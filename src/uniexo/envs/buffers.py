"""Per-env buffer writes that keep the CUDA stream asynchronous."""

from __future__ import annotations

import torch


def fill_rows(buf: torch.Tensor, env_ids: torch.Tensor | slice | None, value: float | bool) -> None:
    """`buf[env_ids] = value` without a host-to-device copy of `value`, so without a stream sync
    (`index_fill_` passes the scalar as a kernel argument)."""
    if isinstance(env_ids, torch.Tensor):
        buf.index_fill_(0, env_ids, value)
    else:
        buf[slice(None) if env_ids is None else env_ids].fill_(value)
