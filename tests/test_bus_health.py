"""``python -m mobman.bus.health KEY`` (the containers' health check) answers from the liveliness token."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from mobman.bus import Bus, BusConfig
from mobman.runtime.launch import free_port

ROOT = Path(__file__).resolve().parents[1]


def _check(endpoint: str, prefix: str, key: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "MOBMAN_BUS_CONNECT": endpoint, "MOBMAN_BUS_PREFIX": prefix}
    return subprocess.run(
        [sys.executable, "-m", "mobman.bus.health", key, "--timeout", "2"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=30,
    )


def test_health_is_0_with_the_token_and_1_without() -> None:
    """The check exits 0 while the service's token is declared and 1 for a key nobody declares."""
    port = free_port()
    prefix = f"health{port}"
    with Bus(BusConfig(listen=(f"tcp/127.0.0.1:{port}",), prefix=prefix)) as bus:
        bus.liveliness_token(f"{prefix}/alive/sim")
        live = _check(f"tcp/127.0.0.1:{port}", prefix, "sim")
        missing = _check(f"tcp/127.0.0.1:{port}", prefix, "host/twil_ctrl")
    assert live.returncode == 0, live.stdout + live.stderr
    assert missing.returncode == 1 and "not declared" in missing.stderr
