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

    result = CliRunner().invoke(
        app,
        [
            "--name",
            "y",
            "--prefix",
            "p1",
            "--listen",
            "tcp/127.0.0.1:7001",
            "--listen",
            "tcp/127.0.0.1:7002",
            "--connect",
            "tcp/127.0.0.1:7003",
            "--no-multicast",
            "--lease-ms",
            "500",
            "--zenoh-mode",
            "client",
        ],
        env={},
    )
    assert result.exit_code == 0, result.output
    (config,) = seen
    assert (
        config.prefix == "p1"
        and config.mode == "client"
        and config.lease_ms == 500
        and not config.multicast
    )
    assert config.listen == ("tcp/127.0.0.1:7001", "tcp/127.0.0.1:7002") and config.connect == (
        "tcp/127.0.0.1:7003",
    )


def test_a_command_without_bus_options_parameter_is_refused() -> None:
    """Decorating a command that does not take ``bus_options`` fails at import time, naming it."""
    with pytest.raises(TypeError, match="bus_options"):

        @with_bus_options
        def command(name: str = "x") -> None:
            pass


# ---------------------------------------------------------------------- finding the local stack


def test_no_endpoint_connects_to_the_stack_endpoint(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """With no endpoint given, a command connects to tcp/127.0.0.1:7447, or to $MOBMAN_CONNECT when set."""
    from mobman.runtime.service import BusOptions

    monkeypatch.delenv("MOBMAN_CONNECT", raising=False)
    monkeypatch.delenv("MOBMAN_BUS_CONNECT", raising=False)
    monkeypatch.delenv("MOBMAN_BUS_LISTEN", raising=False)
    assert BusOptions().config().connect == ("tcp/127.0.0.1:7447",)
    monkeypatch.setenv("MOBMAN_CONNECT", "tcp/127.0.0.1:7999,tcp/127.0.0.1:7998")
    assert BusOptions().config().connect == ("tcp/127.0.0.1:7999", "tcp/127.0.0.1:7998")
    assert BusOptions(connect=["tcp/127.0.0.1:7001"]).config().connect == ("tcp/127.0.0.1:7001",)
    assert BusOptions().config(find="none").connect == ()


def test_client_mode_with_no_endpoint_connects_to_the_stack(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """MOBMAN_BUS_MODE=client (an authenticated operator) with no endpoint given connects to the stack's, not fails on an empty connect list."""
    monkeypatch.delenv("MOBMAN_BUS_CONNECT", raising=False)
    monkeypatch.delenv("MOBMAN_BUS_LISTEN", raising=False)
    monkeypatch.setenv("MOBMAN_BUS_MODE", "client")
    monkeypatch.setenv("MOBMAN_CONNECT", "tcp/127.0.0.1:7999")
    for find in ("stack", "hub"):
        config = BusOptions().config(find=find)  # type: ignore[arg-type]
        assert (config.mode, config.connect, config.listen) == (
            "client",
            ("tcp/127.0.0.1:7999",),
            (),
        )
    assert BusOptions(connect=["tcp/127.0.0.1:7001"]).config().connect == ("tcp/127.0.0.1:7001",)


def test_a_hub_listens_on_a_free_stack_endpoint_and_connects_to_a_taken_one(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """find="hub" listens on the stack endpoint while it is free and connects to it once something holds it."""
    import socket

    from mobman.runtime.launch import free_port
    from mobman.runtime.service import BusOptions

    port = free_port()
    monkeypatch.setenv("MOBMAN_CONNECT", f"tcp/127.0.0.1:{port}")
    free = BusOptions().config(find="hub")
    assert free.listen == (f"tcp/127.0.0.1:{port}",) and free.connect == ()
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", port))
        holder.listen()
        taken = BusOptions().config(find="hub")
    assert taken.listen == () and taken.connect == (f"tcp/127.0.0.1:{port}",)


def test_cli_bus_says_no_stack_when_nothing_answers(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """cli_bus raises StackNotFound, naming the endpoint and how to start a stack, when no peer links in time."""
    from mobman.errors import StackNotFound
    from mobman.runtime.launch import free_port
    from mobman.runtime.service import BusOptions, cli_bus

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with pytest.raises(StackNotFound) as err, cli_bus(BusOptions(connect=[endpoint]), wait_s=0.5):
        pass
    assert endpoint in str(err.value) and "mobman up --detach" in str(err.value)


def test_endpoint_holder_names_the_listening_process() -> None:
    """endpoint_holder names the pid and command line of the process listening on a taken endpoint."""
    import subprocess
    import sys

    from mobman.runtime.launch import free_port
    from mobman.runtime.stack_state import endpoint_holder

    port = free_port()
    code = f"import socket,time; s=socket.socket(); s.bind(('127.0.0.1',{port})); s.listen(); print('up',flush=True); time.sleep(60)"
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "up"
        holder = endpoint_holder(f"tcp/127.0.0.1:{port}")
        assert f"pid {proc.pid}" in holder and "socket" in holder
    finally:
        proc.kill()
        proc.wait()
