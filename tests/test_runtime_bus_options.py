"""The bus options every service command shares (``mobman.runtime.service.with_bus_options``)."""

from __future__ import annotations

import pytest
import typer
from typer.testing import CliRunner

from mobman.bus import BusConfig
from mobman.runtime.service import BusOptions, with_bus_options


def test_command_line_bus_options_reach_the_bus_config() -> None:
    """--prefix, repeated --listen, --connect, --no-multicast and --lease-ms end up in the command's BusConfig."""
    seen: list[BusConfig] = []
    app = typer.Typer()

    @app.command()
    @with_bus_options
    def command(name: str = typer.Option("x", "--name"), *, bus_options: BusOptions) -> None:
        seen.append(bus_options.config())
        assert name == "y"

    result = CliRunner().invoke(app, [
        "--name", "y", "--prefix", "p1", "--listen", "tcp/127.0.0.1:7001", "--listen", "tcp/127.0.0.1:7002",
        "--connect", "tcp/127.0.0.1:7003", "--no-multicast", "--lease-ms", "500", "--zenoh-mode", "client",
    ], env={})
    assert result.exit_code == 0, result.output
    (config,) = seen
    assert config.prefix == "p1" and config.mode == "client" and config.lease_ms == 500 and not config.multicast
    assert config.listen == ("tcp/127.0.0.1:7001", "tcp/127.0.0.1:7002") and config.connect == ("tcp/127.0.0.1:7003",)


def test_a_command_without_bus_options_parameter_is_refused() -> None:
    """Decorating a command that does not take ``bus_options`` fails at import time, naming it."""
    with pytest.raises(TypeError, match="bus_options"):
        @with_bus_options
        def command(name: str = "x") -> None:  # noqa: ARG001
            pass
