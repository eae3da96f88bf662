"""``mobman up``: the whole stack of ``docker-compose.yml`` as local processes, without containers.

``mobman up [--config stack.toml] [--world twil|wam|twil_wam] [--realtime] [--record FILE] [--view]``
starts the router and sim, twil_ctrl, wam_ctrl, ident, supervisor (and the recorder with
``--record``, the Rerun viewer with ``--view``), waits for their liveliness, prints a status
table and keeps watching: a service that exits or loses its liveliness is reported. Ctrl-C or
SIGTERM stops everything (SIGTERM to each process group, SIGKILL after 5 s).
"""

from __future__ import annotations

import json
import signal
import threading
import time
from pathlib import Path
from typing import Any, Optional

import typer

from mobman.errors import ConfigError


def _table(rows: list[Any], prefix: str, endpoint: str) -> Any:
    from rich.table import Table

    table = Table(title=f"mobman stack · prefix {prefix} · router {endpoint}")
    for col in ("service", "pid", "state", "liveliness", "up in [s]"):
        table.add_column(col)
    for r in rows:
        state = "[green]live[/]" if r.live else ("[yellow]running, not live[/]" if r.running else f"[red]exited ({r.exit_code})[/]")
        table.add_row(r.name, str(r.pid), state, r.alive_key or "-", "-" if r.since_s is None else f"{r.since_s:.1f}")
    return table


def read_stack_config(path: Path) -> dict[str, Any]:
    """The ``[stack]`` table of a stack.toml (or the whole file if it has none).

    Keys: compose, prefix, world, realtime, record, view, without, log_dir, controllers, wait_s, placement
    and an ``[stack.env]`` table of extra interpolation variables.
    """
    from mobman.runtime.config import read_file

    data = read_file(path)
    data = data.get("stack", data)
    allowed = {"compose", "prefix", "world", "realtime", "record", "view", "without", "log_dir", "controllers", "wait_s", "env", "placement"}
    for key in data:
        if key not in allowed:
            raise ConfigError(f"stack.{key}", f"one of {', '.join(sorted(allowed))}", key, source=str(path))
    return dict(data)


def run_up(
    *,
    compose: Path | None = None,
    prefix: str = "mobman",
    world: str = "twil_wam",
    realtime: bool = False,
    record: Path | None = None,
    view: bool = False,
    without: list[str] | None = None,
    log_dir: Path | None = None,
    controllers: Path | None = None,
    wait_s: float = 60.0,
    env: dict[str, str] | None = None,
    placement: str | None = None,
    state_file: Path | None = None,
    stop: threading.Event | None = None,
    echo: Any = None,
) -> int:
    """Start the stack, watch it until ``stop`` (or SIGTERM/SIGINT), stop it; returns the exit code
    (0, or 1 if a service died on the way)."""
    from rich.console import Console

    from mobman.runtime.launch import free_port
    from mobman.runtime.stack import COMPOSE_FILE, DEFAULT_PLACEMENT, LocalStack, load_topology, stack_variables

    console = Console(stderr=False)
    say = echo or console.print
    port = free_port()
    variables = stack_variables(prefix=prefix, world=world, realtime=realtime, record=record, controllers=controllers,
                                router_port=port, extra=env)
    topology = load_topology(compose or COMPOSE_FILE, variables).placed(placement or DEFAULT_PLACEMENT, without or ())
    profiles = [p for p, on in (("record", record is not None), ("view", view)) if on]
    log_dir = Path(log_dir or Path("out") / "logs" / f"up_{time.strftime('%Y%m%d_%H%M%S')}")
    stack = LocalStack(topology, prefix, log_dir, profiles=profiles, without=without or (), router_port=port, wait_s=wait_s)
    stop = stop or threading.Event()
    previous = {}
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        try:
            previous[sig] = signal.signal(sig, lambda signum, frame: stop.set())
        except ValueError:  # not the main thread (tests)
            pass
    failed = False
    try:
        say(f"starting {', '.join(s.name for s in stack.services())} (placement {topology.placement}; logs in {log_dir})")
        stack.start(on_live=lambda name: say(f"  {name} live"))
        say(_table(stack.status(), prefix, stack.router_endpoint))
        if state_file is not None:
            state_file.write_text(json.dumps({"prefix": prefix, "router": stack.router_endpoint, "pids": stack.pids(),
                                              "up_id": stack.up_id, "log_dir": str(log_dir)}))
        say("stack up: Ctrl-C or SIGTERM stops it")
        while not stop.wait(0.2):
            for row in stack.poll():
                if row.live:
                    say(f"[green]service {row.name} live again[/]")
                    continue
                failed = failed or not row.running
                what = f"exited with code {row.exit_code}" if not row.running else f"lost its liveliness token {row.alive_key}"
                say(f"[red]service {row.name} {what}[/] (log {log_dir / (row.process_name + '.log')})")
                say(stack.processes[row.process_name].log_tail(10))
    except (RuntimeError, TimeoutError) as exc:
        say(f"[red]{exc}[/]")
        failed = True
    finally:
        say("stopping the stack …")
        stack.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        say("stack stopped")
    return 1 if failed else 0


def register(app: typer.Typer) -> None:
    """Add ``mobman up``."""

    @app.command("up")
    def up(
        config: Optional[Path] = typer.Option(None, "--config", help="stack.toml ([stack] compose, prefix, world, realtime, record, view, without, env)."),
        world: Optional[str] = typer.Option(None, "--world", help="twil, wam or twil_wam (default twil_wam)."),
        realtime: Optional[bool] = typer.Option(None, "--realtime/--lockstep", help="Simulator pacing (default lockstep)."),
        record: Optional[Path] = typer.Option(None, "--record", help="Also run the recorder into this FILE.mcap."),
        view: Optional[bool] = typer.Option(None, "--view/--no-view", help="Also run the live Rerun viewer."),
        prefix: Optional[str] = typer.Option(None, "--prefix", help="Key prefix of this stack (default mobman)."),
        compose: Optional[Path] = typer.Option(None, "--compose", help="Topology file (default the repository's docker-compose.yml)."),
        without: Optional[list[str]] = typer.Option(None, "--without", help="A service not to start (repeatable)."),
        placement: Optional[str] = typer.Option(
            None, "--placement",
            help="Which services share a process (x-mobman.placements of the compose file): isolated, or colocated "
            "(controller hosts inside the simulator; the default).",
        ),
        log_dir: Optional[Path] = typer.Option(None, "--log-dir", help="Service logs (default out/logs/up_<time>)."),
        state_file: Optional[Path] = typer.Option(None, "--state-file", help="Write prefix, router endpoint and pids as JSON here once up."),
    ) -> None:
        """Start the stack (router, sim, twil_ctrl, wam_ctrl, ident, supervisor) as local processes."""
        file_cfg = read_stack_config(config) if config is not None else {}

        def pick(value: Any, key: str, default: Any) -> Any:
            return value if value is not None else file_cfg.get(key, default)

        def path(value: Any) -> Path | None:
            return None if value in (None, "") else Path(value)

        code = run_up(
            compose=path(pick(compose, "compose", None)),
            prefix=str(pick(prefix, "prefix", "mobman")),
            world=str(pick(world, "world", "twil_wam")),
            realtime=bool(pick(realtime, "realtime", False)),
            record=path(pick(record, "record", None)),
            view=bool(pick(view, "view", False)),
            without=list(pick(without, "without", []) or []),
            log_dir=path(pick(log_dir, "log_dir", None)),
            controllers=path(file_cfg.get("controllers")),
            wait_s=float(file_cfg.get("wait_s", 60.0)),
            env={str(k): str(v) for k, v in (file_cfg.get("env") or {}).items()},
            placement=pick(placement, "placement", None),
            state_file=state_file,
        )
        raise typer.Exit(code)


__all__ = ["register", "run_up", "read_stack_config"]
