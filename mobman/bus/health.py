"""``python -m mobman.bus.health KEY``: a container health check from a service's liveliness token.

Exits 0 when ``<prefix>/alive/KEY`` is declared on the bus the ``MOBMAN_BUS_*`` variables name
(the service's own environment), 1 when it is not within ``--timeout`` seconds, 2 on a bad
configuration. Only the bus is imported, so a check every few seconds costs about 0.2 s of CPU,
not the whole CLI's start-up.
"""

from __future__ import annotations

import sys
import time


def main(argv: list[str] | None = None) -> int:
    """Run the check; returns the exit code."""
    import argparse

    from mobman.bus.config import bus_config_from_env
    from mobman.bus.session import Bus
    from mobman.errors import ConfigError

    parser = argparse.ArgumentParser(
        prog="python -m mobman.bus.health", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "key", help="the service's liveliness key under <prefix>/alive/, e.g. sim or host/twil_ctrl"
    )
    parser.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the token")
    args = parser.parse_args(argv)
    try:
        # a checker listens nowhere (the service holds its port) and is never a router
        config = bus_config_from_env()
        config = config.with_overrides(listen=(), mode="peer" if config.mode == "router" else None)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    token = f"{config.prefix}/alive/{args.key}"
    deadline = time.monotonic() + args.timeout
    with Bus(config) as bus:
        while time.monotonic() < deadline:
            if token in bus.liveliness_keys(
                token, timeout_s=min(1.0, max(0.1, deadline - time.monotonic()))
            ):
                print(f"{token}: live")
                return 0
            time.sleep(0.1)
    print(f"{token}: not declared within {args.timeout:g} s", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
