"""Section `deploy`: pre-flash checks, the flash plan and the flash."""

from __future__ import annotations

from dataclasses import dataclass, field

from uniexo.typed_config import bounds


@dataclass
class DeployConfig:
    """Stage `deploy`: pre-flash checks and the flash plan; with a host, the flash itself (as `make deploy`)."""

    host: str = ""  # the Pi; empty: plan and checks only, no network (CI). User and key: UNIEXO_PI_USER / _KEY
    port: int = field(default=22, metadata=bounds(ge=1, le=65535))
    device_config: str = ""  # a device.yaml to check and install on the Pi; empty: the one already there
    hil_seconds: float = field(default=60.0, metadata=bounds(ge=0))  # walk + run through the runtime loop; 0: none
