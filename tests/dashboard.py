"""The MLflow UI as a browser shows it: `mlflow server` on 127.0.0.1 and headless Chromium (Debian's `chromium`)."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def mlflow_server(backend_uri: str, artifacts: Path) -> Iterator[str]:
    """`mlflow server` on a free loopback port; stopped (its process group, by PID) on exit."""
    port = _free_port()
    mlflow = Path(sys.executable).parent / "mlflow"
    proc = subprocess.Popen(
        [
            str(mlflow),
            "server",
            "--backend-store-uri",
            backend_uri,
            "--artifacts-destination",
            str(artifacts),
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"mlflow server did not come up on {url} (exit {proc.poll()})")
            time.sleep(0.5)
        yield url
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _browse(url: str, *args: str, budget_ms: int = 25000, size: str = "1600,1000") -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="uniexo-chromium-") as profile:
        cmd = [
            chromium(),
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={size}",
            f"--virtual-time-budget={budget_ms}",
            *args,
            url,
        ]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=180)


def rendered_dom(url: str, budget_ms: int = 25000, size: str = "1600,1000") -> str:
    """The page's DOM after its scripts ran (`--dump-dom`); the runs table renders only the columns in the window."""
    return _browse(url, "--dump-dom", budget_ms=budget_ms, size=size).stdout


def table_column_ids(dom: str) -> set[str]:
    """The ids of the runs table's rendered columns (ag-grid's `col-id`, e.g. metrics.`train/mean_reward`)."""
    import html
    import re

    return {html.unescape(c) for c in re.findall(r'col-id="([^"]+)"', dom)}


def screenshot(url: str, out: Path, budget_ms: int = 25000, size: str = "1600,1000") -> Path:
    out.parent.mkdir(parents=True, exist_ok=True)
    _browse(url, f"--screenshot={out.resolve()}", budget_ms=budget_ms, size=size)
    return out
