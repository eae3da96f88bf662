"""Bus (Zenoh session) configuration: defaults, then a file, then environment, then CLI overrides."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from typing import Literal

from mobman.errors import ConfigError

ENV_PREFIX = "MOBMAN_BUS_"

#: The one well-known endpoint of a local stack: ``mobman up``'s router and the compose router
#: listen on it, and every ``mobman …`` command connects to it unless told otherwise.
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"

#: Environment variable naming the stack's endpoint (comma-separated for several); it replaces
#: :data:`DEFAULT_ENDPOINT` for ``mobman up`` (where its router listens) and for every command.
CONNECT_ENV = "MOBMAN_CONNECT"


def stack_endpoints(environ: dict[str, str] | None = None) -> tuple[str, ...]:
    """Where the local stack is reached: ``$MOBMAN_CONNECT`` if set, else :data:`DEFAULT_ENDPOINT`.

    Raises:
        ConfigError: ``$MOBMAN_CONNECT`` holds something that is not an endpoint.
    """
    env = os.environ if environ is None else environ
    raw = env.get(CONNECT_ENV, "").strip()
    if not raw:
        return (DEFAULT_ENDPOINT,)
    endpoints = _split(raw)
    for endpoint in endpoints:
        if "/" not in endpoint:
            raise ConfigError(
                CONNECT_ENV, "endpoints like tcp/127.0.0.1:7447", raw, source="environment"
            )
    return endpoints


def endpoint_host_port(endpoint: str) -> tuple[str, int]:
    """``tcp/127.0.0.1:7447`` → ``("127.0.0.1", 7447)``.

    Raises:
        ConfigError: Not a ``tcp/<host>:<port>`` endpoint.
    """
    proto, _, rest = endpoint.partition("/")
    host, _, port = rest.split("#")[0].rpartition(":")
    if proto != "tcp" or not host or not port.isdigit():
        raise ConfigError("endpoint", "tcp/<host>:<port>, e.g. tcp/127.0.0.1:7447", endpoint)
    return host.strip("[]"), int(port)


@dataclass(frozen=True)
class BusConfig:
    """How a service joins the Zenoh network.

    Attributes:
        mode: Zenoh mode (``peer`` by default; ``client`` behind a router).
        listen: Endpoints to listen on, e.g. ``tcp/127.0.0.1:7447``.
        connect: Endpoints to connect to.
        multicast: Multicast scouting (off by default: explicit endpoints are deterministic).
        prefix: Key-expression namespace; two stacks with different prefixes never interfere.
        lease_ms: Session lease [ms]: a frozen peer is declared gone after this (liveliness).
            A killed peer is seen at once (its TCP links close); 3 s keeps a peer starved of CPU
            on a loaded machine from being taken for dead. Fault tests set 1000.
        user: User name for Zenoh user/password authentication ('' = none).
        password: Password for it.
        config_file: A native Zenoh JSON5 config file merged first ('' = none).
        congestion_control: What a publisher does when a subscriber's link is full: ``block``
            waits (a slow or frozen subscriber paces the publisher: lockstep, where a complete
            recording is worth waiting for; Zenoh closes a link blocked for 5 s) or ``drop``
            (that subscriber misses the message, the others get it: realtime, where the control
            loop must never wait on an observer; as rmw_zenoh and DDS's keep-last history do).
    """

    mode: Literal["peer", "client", "router"] = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    multicast: bool = False
    prefix: str = "mobman"
    lease_ms: int = 3000
    user: str = ""
    password: str = ""
    config_file: str = ""
    congestion_control: Literal["block", "drop"] = "block"

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client", "router"):
            raise ConfigError("bus.mode", "one of peer, client, router", self.mode)
        if self.congestion_control not in ("block", "drop"):
            raise ConfigError("bus.congestion_control", "block or drop", self.congestion_control)
        for name in ("listen", "connect"):
            for endpoint in getattr(self, name):
                if "/" not in endpoint:
                    raise ConfigError(f"bus.{name}", "endpoints like tcp/127.0.0.1:7447", endpoint)
        if (
            not self.prefix
            or self.prefix.startswith("/")
            or self.prefix.endswith("/")
            or any(c in self.prefix for c in "*$?#")
        ):
            raise ConfigError(
                "bus.prefix",
                "a non-empty key without wildcards or leading/trailing '/'",
                self.prefix,
            )
        if not 100 <= self.lease_ms <= 600_000:
            raise ConfigError("bus.lease_ms", "an integer in [100, 600000]", self.lease_ms)
        if self.mode == "client" and not self.connect:
            raise ConfigError("bus.connect", "at least one endpoint in client mode", self.connect)

    def with_overrides(self, **overrides: object) -> BusConfig:
        """A copy with the non-None overrides applied (and validated)."""
        clean = {k: v for k, v in overrides.items() if v is not None}
        for key in ("listen", "connect"):
            if key in clean and isinstance(clean[key], str):
                clean[key] = _split(clean[key])  # type: ignore[arg-type]
            if key in clean:
                clean[key] = tuple(clean[key])  # type: ignore[arg-type]
        return dataclasses.replace(self, **clean)  # type: ignore[arg-type]

    def zenoh_json(self) -> dict[str, object]:
        """The native Zenoh configuration entries this config sets (key path → value)."""
        entries: dict[str, object] = {
            "mode": self.mode,
            "scouting/multicast/enabled": self.multicast,
            "transport/link/tx/lease": self.lease_ms,
            "transport/link/tx/keep_alive": 4,
        }
        if self.listen:
            entries["listen/endpoints"] = list(self.listen)
        if self.connect:
            entries["connect/endpoints"] = list(self.connect)
            # A peer whose endpoint is not up yet keeps trying (Zenoh's default); retry every
            # 0.2 … 1 s rather than up to every 4 s, so a command started before the stack (or a
            # bag player) finds it within a second of its coming up.
            entries["connect/retry"] = {
                "period_init_ms": 200,
                "period_max_ms": 1000,
                "period_increase_factor": 2,
            }
        if self.user:
            entries["transport/auth/usrpwd/user"] = self.user
            entries["transport/auth/usrpwd/password"] = self.password
        return entries


def _split(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


def bus_config_from_env(
    base: BusConfig | None = None, environ: dict[str, str] | None = None
) -> BusConfig:
    """Apply the ``MOBMAN_BUS_*`` variables on top of ``base``.

    MODE, LISTEN, CONNECT, MULTICAST, PREFIX, LEASE_MS, USER, PASSWORD, CONFIG_FILE,
    CONGESTION_CONTROL.

    Raises:
        ConfigError: A variable has a value of the wrong form.
    """
    env = os.environ if environ is None else environ
    base = base or BusConfig()
    overrides: dict[str, object] = {}
    for f in dataclasses.fields(BusConfig):
        name = ENV_PREFIX + f.name.upper()
        if name not in env:
            continue
        raw = env[name]
        if f.name in ("listen", "connect"):
            overrides[f.name] = _split(raw)
        elif f.name == "multicast":
            if raw.lower() not in ("1", "0", "true", "false", "yes", "no", "on", "off"):
                raise ConfigError(name, "a boolean (true/false)", raw, source="environment")
            overrides[f.name] = raw.lower() in ("1", "true", "yes", "on")
        elif f.name == "lease_ms":
            try:
                overrides[f.name] = int(raw)
            except ValueError:
                raise ConfigError(name, "an integer", raw, source="environment") from None
        else:
            overrides[f.name] = raw
    return base.with_overrides(**overrides)


def zenoh_config_text(config: BusConfig) -> str:
    """The config as JSON (for logs and tests)."""
    return json.dumps(config.zenoh_json(), sort_keys=True)


__all__ = [
    "BusConfig",
    "CONNECT_ENV",
    "DEFAULT_ENDPOINT",
    "bus_config_from_env",
    "endpoint_host_port",
    "stack_endpoints",
    "zenoh_config_text",
    "field",
]
