"""The supervisor's settings (section ``supervisor`` of a stack file) and constants."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mobman.errors import ConfigError

#: Wall-clock limit of a switch whose ``timeout_s`` is 0 [s].
MAX_SWITCH_S = 60.0
#: The supervisor's name: its activity source, liveliness token and log name.
SOURCE = "supervisor"


@dataclass(frozen=True)
class SupervisorConfig:
    """How the supervisor runs (section ``supervisor`` of a stack file).

    Attributes:
        spawn: Controllers to load, configure and activate at start (None = those with
            ``active: true`` in controllers.yaml; empty = none).
        spawn_wait_s: How long the start-up waits for the simulator and the hosts [s].
        spawn_timeout_s: Wall-clock limit of the start-up switch [s].
        host_timeout_s: Limit of a lifecycle query to a host outside a switch [s].
        fallback_timeout_s: Wall-clock limit of a fallback switch [s].
        deactivate_timeout_s: Limit of the post-commit deactivations [s].
    """

    spawn: tuple[str, ...] | None = None
    spawn_wait_s: float = 30.0
    spawn_timeout_s: float = 10.0
    host_timeout_s: float = 5.0
    fallback_timeout_s: float = 2.0
    deactivate_timeout_s: float = 5.0

    def __post_init__(self) -> None:
        for name in (
            "spawn_wait_s",
            "spawn_timeout_s",
            "host_timeout_s",
            "fallback_timeout_s",
            "deactivate_timeout_s",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(
                    f"supervisor.{name}", "a number of seconds > 0", getattr(self, name)
                )


def load_supervisor_config(
    path: str | Path | None, overrides: dict[str, Any] | None = None
) -> SupervisorConfig:
    """Defaults → ``supervisor`` section of ``path`` → ``MOBMAN_SUPERVISOR_*`` → overrides."""
    from mobman.runtime.config import load_config

    return load_config(
        SupervisorConfig,
        path,
        section="supervisor",
        env_prefix="MOBMAN_SUPERVISOR_",
        overrides=overrides,
    )


__all__ = ["SupervisorConfig", "load_supervisor_config", "MAX_SWITCH_S", "SOURCE"]
