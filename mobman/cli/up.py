"""``mobman up``, ``status``, ``logs``, ``down``.

The whole stack of ``docker-compose.yml`` as local processes, without containers.

``mobman up [--config stack.toml] [--world twil|wam|twil_wam | --robot robot.yaml]
[--controllers controllers.yaml] [--realtime] [--record FILE] [--view] [--endpoint E] [--detach]``
starts the router on the stack's endpoint (``tcp/127.0.0.1:7447``, or ``$MOBMAN_CONNECT``: the
one every other ``mobman`` command connects to by default) and sim, twil_ctrl, wam_ctrl, ident,
supervisor (and the recorder with ``--record``, the Rerun viewer with ``--view``), waits for their
liveliness, prints a status table and keeps watching: a service that exits or loses its liveliness
is reported. Ctrl-C, SIGTERM or ``mobman down`` stops everything (SIGTERM to each process group,
SIGKILL after 5 s). With ``--detach`` it returns once every service is live and the stack runs on
in the background.

``--robot`` runs any robot file instead of the thesis world
(:func:`mobman.runtime.stack.robot_topology`): the sim on that file, one ``services.ctrl`` host
``<group>_ctrl`` per group, the supervisor, and the recorder / viewer when asked. The hosts and the
supervisor read ``--controllers``, or a controllers.yaml generated for the robot
(:func:`mobman.control.generate.controllers_yaml`) into the log folder. ident, the Twil's
identification, runs with the thesis robots only.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
from pathlib import Path
from typing import Any

import typer

from mobman.errors import ConfigError


def _table(rows: list[Any], prefix: str, endpoint: str) -> Any:
    from rich.table import Table

    table = Table(title=f"mobman stack · prefix {prefix} · router {endpoint}")
    for col in ("service", "pid", "state", "liveliness", "up in [s]"):
        table.add_column(col)
    for r in rows:
        state = (
            "[green]live[/]"
            if r.live
            else (
                "[yellow]running, not live[/]" if r.running else f"[red]exited ({r.exit_code})[/]"
            )
        )
        table.add_row(
            r.name,
            str(r.pid),
            state,
            r.alive_key or "-",
            "-" if r.since_s is None else f"{r.since_s:.1f}",
        )
    return table


def read_stack_config(path: Path) -> dict[str, Any]:
    """The ``[stack]`` table of a stack.toml (or the whole file if it has none).

    Keys: compose, prefix, world, robot, realtime, record, view, without, log_dir, controllers, wait_s,
    placement and an ``[stack.env]`` table of extra interpolation variables.
    """
    from mobman.runtime.config import read_file

    data = read_file(path)
    data = data.get("stack", data)
    allowed = {
        "compose",
        "prefix",
        "world",
        "robot",
        "realtime",
        "record",
        "view",
        "without",
        "log_dir",
        "controllers",
        "wait_s",
        "env",
        "placement",
    }
    for key in data:
        if key not in allowed:
            raise ConfigError(
                f"stack.{key}", f"one of {', '.join(sorted(allowed))}", key, source=str(path)
            )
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
    endpoint: str | None = None,
    stop: threading.Event | None = None,
    echo: Any = None,
    robot: str | Path | None = None,
) -> int:
    """Start the stack, watch it until ``stop`` (or SIGTERM/SIGINT), stop it.

    ``robot`` (a robot file's path or packaged name) runs that robot instead of ``world`` (module
    docstring).

    Returns the exit code (0, or 1 if a service died on the way).

    Raises:
        EndpointTaken: Something already listens on ``endpoint`` (the message says what).
        ConfigError: ``endpoint`` is not ``tcp/<host>:<port>``, or a bad robot file.
    """
    from rich.console import Console
    from rich.markup import escape

    from mobman.bus.config import endpoint_host_port, stack_endpoints
    from mobman.errors import EndpointTaken
    from mobman.runtime import stack_state
    from mobman.runtime.service import endpoint_free
    from mobman.runtime.stack import (
        COMPOSE_FILE,
        DEFAULT_PLACEMENT,
        LocalStack,
        load_topology,
        robot_topology,
        stack_variables,
    )

    console = Console(stderr=False)
    say = echo or console.print
    endpoint = endpoint or stack_endpoints()[0]
    host, port = endpoint_host_port(endpoint)
    if not endpoint_free(endpoint):
        raise EndpointTaken(endpoint, stack_state.endpoint_holder(endpoint))
    log_dir = Path(
        log_dir or Path("out") / "logs" / f"up_{time.strftime('%Y%m%d_%H%M%S')}"
    ).resolve()
    robot_file = None
    notes: list[str] = []
    if robot is not None:
        robot_file, controllers, notes = _robot_setup(robot, controllers, log_dir)
    variables = stack_variables(
        prefix=prefix,
        world=world,
        realtime=realtime,
        record=record,
        controllers=controllers,
        router_port=port,
        router_host=host,
        extra=env,
        robot=robot_file,
    )
    topology = load_topology(compose or COMPOSE_FILE, variables)
    if robot_file is not None:
        assert controllers is not None
        kept = {s.name for s in topology.services if not (s.alive or "").startswith("host/")}
        topology = robot_topology(topology, robot_file, controllers)
        left = sorted(kept - {s.name for s in topology.services})
        if left:
            notes.append(
                f"left out: {', '.join(left)} (the thesis robots' only: ident identifies the "
                "Twil's base)"
            )
            without = [w for w in without or () if w not in left]
    topology = topology.placed(placement or DEFAULT_PLACEMENT, without or ())
    profiles = [p for p, on in (("record", record is not None), ("view", view)) if on]
    for note in notes:
        say(escape(note))
    stack = LocalStack(
        topology,
        prefix,
        log_dir,
        profiles=profiles,
        without=without or (),
        router_port=port,
        router_host=host,
        wait_s=wait_s,
    )
    stop = stop or threading.Event()
    previous = {}
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        with contextlib.suppress(ValueError):  # not the main thread (tests)
            previous[sig] = signal.signal(sig, lambda signum, frame: stop.set())
    failed = False
    state: Any = None
    try:
        say(
            f"starting {', '.join(s.name for s in stack.services())} on {stack.router_endpoint} "
            f"(placement {topology.placement}; logs in {log_dir})"
        )
        stack.start(on_live=lambda name: say(f"  {name} live"))
        say(_table(stack.status(), prefix, stack.router_endpoint))
        state = stack_state.StackState(
            endpoint=stack.router_endpoint,
            prefix=prefix,
            up_pid=os.getpid(),
            up_id=stack.up_id,
            log_dir=str(log_dir),
            placement=topology.placement,
            services=tuple(
                stack_state.ServiceRow(r.name, int(r.pid or 0), r.alive_key, r.process)
                for r in stack.status()
            ),
        )
        stack_state.write_state(state)
        if state_file is not None:
            state_file.write_text(
                json.dumps(
                    {
                        "prefix": prefix,
                        "router": stack.router_endpoint,
                        "pids": stack.pids(),
                        "up_id": stack.up_id,
                        "log_dir": str(log_dir),
                    }
                )
            )
        say(
            f"stack up on {stack.router_endpoint}: `mobman status`, `mobman logs SERVICE`, "
            "`mobman down` (or Ctrl-C / SIGTERM) stops it"
        )
        while not stop.wait(0.2):
            for row in stack.poll():
                if row.live:
                    say(f"[green]service {row.name} live again[/]")
                    continue
                failed = failed or not row.running
                what = (
                    f"exited with code {row.exit_code}"
                    if not row.running
                    else f"lost its liveliness token {row.alive_key}"
                )
                say(
                    f"[red]service {row.name} {what}[/] (log {log_dir / (row.process_name + '.log')})"
                )
                say(stack.processes[row.process_name].log_tail(10))
    except (RuntimeError, TimeoutError) as exc:
        say(f"[red]{exc}[/]")
        failed = True
    finally:
        say("stopping the stack …")
        stack.stop()
        if state is not None:
            stack_state.remove_state(state)
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        say("stack stopped")
    return 1 if failed else 0


#: How the lines ``mobman up --robot`` says before starting begin (``--detach`` repeats them).
_ROBOT_NOTES = ("robot ", "controllers ", "left out: ")


def _robot_setup(
    robot: str | Path, controllers: Path | None, log_dir: Path
) -> tuple[Any, Path, list[str]]:
    """The robot file of ``--robot``, its controllers file and what ``mobman up`` says about them.

    The controllers file is generated into ``log_dir`` when not given.

    Raises:
        ConfigError: No such robot file, or one that does not load.
    """
    from mobman.control.generate import controllers_yaml
    from mobman.description import load_robot_file
    from mobman.runtime.stack import robot_hosts

    robot_file = load_robot_file(robot, key="--robot")
    if controllers is None:
        log_dir.mkdir(parents=True, exist_ok=True)
        controllers = log_dir / f"controllers_{robot_file.name}.yaml"
        controllers.write_text(controllers_yaml(robot_file))
        origin = "generated; --controllers FILE to give your own"
    else:
        controllers = Path(controllers).resolve()
        if not controllers.is_file():
            raise ConfigError("--controllers", "an existing controllers.yaml", str(controllers))
        origin = "given"
    hosts = ", ".join(
        f"{host} ({robot_file.groups[group].kind} {group})"
        for group, host in robot_hosts(robot_file)
    )
    notes = [
        f"robot {robot_file.name} ({robot_file.path}): hosts {hosts}",
        f"controllers {controllers} ({origin})",
    ]
    return robot_file, controllers, notes


def detach_up(argv: list[str], endpoint: str, log_dir: Path, wait_s: float, echo: Any) -> int:
    """Run ``mobman up ARGV`` in the background and wait until its stack is live.

    It runs in its own session, output to ``log_dir/up.log``. Returns once its state file says every
    service is live (0), or once it has exited (1, with the tail of its log).

    Raises:
        EndpointTaken: Something already listens on ``endpoint``.
    """
    import subprocess
    import sys

    from mobman.errors import EndpointTaken
    from mobman.runtime import stack_state
    from mobman.runtime.service import endpoint_free

    if not endpoint_free(endpoint):  # fail here, with the reason, rather than in the background
        raise EndpointTaken(endpoint, stack_state.endpoint_holder(endpoint))
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / "up.log"
    offset = log_path.stat().st_size if log_path.exists() else 0
    with open(log_path, "ab") as log:
        child = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "mobman.cli",
                "up",
                *argv,
                "--endpoint",
                endpoint,
                "--log-dir",
                str(log_dir),
            ],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={
                **os.environ,
                "PYTHONUNBUFFERED": "1",
                "COLUMNS": os.environ.get("COLUMNS", "120"),
            },
        )
    deadline = time.monotonic() + wait_s + 30.0
    while True:
        state = stack_state.read_state(endpoint)
        if state is not None and state.up_pid == child.pid:
            break
        if child.poll() is not None or time.monotonic() > deadline:
            if child.poll() is None:
                child.terminate()
            tail = log_path.read_text(errors="replace").splitlines()[-25:]
            echo(f"[red]mobman up did not come up[/] (log {log_path}):\n" + "\n".join(tail))
            return 1
        time.sleep(0.1)
    with open(log_path, "rb") as f:  # what it said of the robot before starting
        f.seek(offset)
        for line in f.read().decode(errors="replace").splitlines():
            if line.startswith("starting "):
                break
            if line.startswith(_ROBOT_NOTES):
                echo(line, markup=False)
    echo(_table(status_rows(state), state.prefix, state.endpoint))
    echo(f"stack up on {state.endpoint} (mobman up pid {child.pid}; logs in {log_dir})")
    echo("  mobman status · mobman logs SERVICE [-f] · mobman down")
    return 0


#: How long `mobman status` waits for every running service's liveliness token [s].
LIVELINESS_WAIT_S = 3.0


def status_rows(state: Any, alive: set[str] | None = None) -> list[Any]:
    """The rows of ``mobman up``'s table for a stack known from its state file.

    Running from the process table, live from the liveliness tokens in ``alive`` (None: not asked,
    taken as live while running).
    """
    from mobman.runtime import stack_state
    from mobman.runtime.stack import ServiceStatus

    rows = []
    for row in state.services:
        running = stack_state.pid_running(row.pid)
        live = running and (row.alive_key is None or alive is None or row.alive_key in alive)
        rows.append(
            ServiceStatus(
                row.name, row.pid, running, live, None, row.alive_key, None, process=row.process
            )
        )
    return rows


def _stack_or_exit(endpoint: str | None, echo: Any) -> Any:
    from mobman.bus.config import stack_endpoints
    from mobman.runtime import stack_state

    endpoint = endpoint or stack_endpoints()[0]
    state = stack_state.read_state(endpoint)
    if state is None:
        echo(
            f"[red]error:[/] no stack started by `mobman up` runs on {endpoint} (no state in {stack_state.state_dir()})"
        )
        echo(
            "  start one with `mobman up --detach`, or name its endpoint with --endpoint / MOBMAN_CONNECT; "
            "a docker compose stack is stopped with `docker compose down`"
        )
        raise typer.Exit(1)
    return state


def register(app: typer.Typer) -> None:
    """Add ``mobman up``, ``status``, ``logs`` and ``down``."""
    EndpointOpt = typer.Option(
        None,
        "--endpoint",
        help="The stack's endpoint: where its router listens (default $MOBMAN_CONNECT or tcp/127.0.0.1:7447).",
    )

    @app.command("up")
    def up(
        config: Path | None = typer.Option(
            None,
            "--config",
            help="stack.toml ([stack] compose, prefix, world, robot, controllers, realtime, record, view, without, env).",
        ),
        world: str | None = typer.Option(
            None, "--world", help="The thesis world: twil, wam or twil_wam (default twil_wam)."
        ),
        robot: str | None = typer.Option(
            None,
            "--robot",
            help="Run this robot file instead (a YAML path or packaged name): the sim on it, one "
            "controller host <group>_ctrl per group, the supervisor.",
        ),
        controllers: Path | None = typer.Option(
            None,
            "--controllers",
            help="controllers.yaml of the hosts and the supervisor (default: the repository's; "
            "with --robot one generated for the robot, written to the log folder).",
        ),
        realtime: bool | None = typer.Option(
            None, "--realtime/--lockstep", help="Simulator pacing (default lockstep)."
        ),
        record: Path | None = typer.Option(
            None, "--record", help="Also run the recorder into this FILE.mcap."
        ),
        view: bool | None = typer.Option(
            None, "--view/--no-view", help="Also run the live Rerun viewer."
        ),
        prefix: str | None = typer.Option(
            None, "--prefix", help="Key prefix of this stack (default mobman)."
        ),
        compose: Path | None = typer.Option(
            None, "--compose", help="Topology file (default the repository's docker-compose.yml)."
        ),
        without: list[str] | None = typer.Option(
            None, "--without", help="A service not to start (repeatable)."
        ),
        placement: str | None = typer.Option(
            None,
            "--placement",
            help="Which services share a process (x-mobman.placements of the compose file): isolated, or colocated "
            "(controller hosts inside the simulator; the default).",
        ),
        log_dir: Path | None = typer.Option(
            None, "--log-dir", help="Service logs (default out/logs/up_<time>)."
        ),
        state_file: Path | None = typer.Option(
            None,
            "--state-file",
            help="Write prefix, router endpoint and pids as JSON here once up.",
        ),
        endpoint: str | None = EndpointOpt,
        detach: bool = typer.Option(
            False,
            "--detach",
            "-d",
            help="Run in the background: return once every service is live.",
        ),
    ) -> None:
        """Start the stack (router, sim, twil_ctrl, wam_ctrl, ident, supervisor; with --robot the robot's hosts) as local processes."""
        import sys

        from rich.console import Console

        from mobman.bus.config import endpoint_host_port, stack_endpoints

        file_cfg = read_stack_config(config) if config is not None else {}

        def pick(value: Any, key: str, default: Any) -> Any:
            return value if value is not None else file_cfg.get(key, default)

        def path(value: Any) -> Path | None:
            return None if value in (None, "") else Path(value)

        endpoint = endpoint or stack_endpoints()[0]
        endpoint_host_port(endpoint)  # a ConfigError before anything starts
        given_robot = robot
        robot = pick(robot, "robot", None)
        # --robot on the command line wins over the file's world; both at one level conflict
        if robot and (world is not None or (given_robot is None and "world" in file_cfg)):
            raise ConfigError(
                "--world",
                "no world with --robot (the robot file is the world)",
                world or file_cfg.get("world"),
            )
        if robot:
            from mobman.description import load_robot_file

            load_robot_file(robot, key="--robot")  # a ConfigError here, not in the background
        if detach:
            argv = (
                [a for a in sys.argv[2:] if a not in ("--detach", "-d")]
                if sys.argv[1:2] == ["up"]
                else []
            )
            chosen = (
                path(pick(log_dir, "log_dir", None))
                or Path("out") / "logs" / f"up_{time.strftime('%Y%m%d_%H%M%S')}"
            )
            raise typer.Exit(
                detach_up(
                    argv,
                    endpoint,
                    chosen.resolve(),
                    float(file_cfg.get("wait_s", 60.0)),
                    Console().print,
                )
            )
        code = run_up(
            compose=path(pick(compose, "compose", None)),
            prefix=str(pick(prefix, "prefix", "mobman")),
            world=str(pick(world, "world", "twil_wam")),
            realtime=bool(pick(realtime, "realtime", False)),
            record=path(pick(record, "record", None)),
            view=bool(pick(view, "view", False)),
            without=list(pick(without, "without", []) or []),
            log_dir=path(pick(log_dir, "log_dir", None)),
            controllers=path(pick(controllers, "controllers", None)),
            wait_s=float(file_cfg.get("wait_s", 60.0)),
            env={str(k): str(v) for k, v in (file_cfg.get("env") or {}).items()},
            placement=pick(placement, "placement", None),
            state_file=state_file,
            endpoint=endpoint,
            robot=None if robot in (None, "") else str(robot),
        )
        raise typer.Exit(code)

    @app.command("status")
    def status(
        endpoint: str | None = EndpointOpt,
        as_json: bool = typer.Option(False, "--json", help="One JSON object instead of the table."),
    ) -> None:
        """Show the stack started by ``mobman up``: services, pids, liveliness (exit 1 if one is down)."""
        from rich.console import Console

        from mobman.bus import Bus, BusConfig

        console = Console()
        state = _stack_or_exit(endpoint, console.print)
        alive: set[str] | None = None
        try:
            with Bus(BusConfig(connect=(state.endpoint,), prefix=state.prefix)) as bus:
                if bus.wait_connected(3.0, settle_s=0.0):
                    watcher = bus.liveliness_watcher(f"{state.prefix}/alive/**")
                    # Tokens arrive over a short while: wait for every running service's, at most
                    # LIVELINESS_WAIT_S (a loaded machine took more than 0.3 s).
                    expected = {
                        r.alive_key for r in status_rows(state, None) if r.running and r.alive_key
                    }
                    deadline = time.monotonic() + LIVELINESS_WAIT_S
                    while True:
                        alive = set(watcher.alive)
                        if expected <= alive or time.monotonic() >= deadline:
                            break
                        time.sleep(0.05)
        except Exception as exc:  # the table still says what runs
            console.print(f"[yellow]could not ask the stack's liveliness: {exc}[/]")
        rows = status_rows(state, alive if alive is not None else set())
        if as_json:
            typer.echo(
                json.dumps(
                    {
                        "endpoint": state.endpoint,
                        "prefix": state.prefix,
                        "up_pid": state.up_pid,
                        "log_dir": state.log_dir,
                        "placement": state.placement,
                        "services": [
                            {
                                "name": r.name,
                                "pid": r.pid,
                                "running": r.running,
                                "live": r.live,
                                "alive_key": r.alive_key,
                            }
                            for r in rows
                        ],
                    }
                )
            )
        else:
            console.print(_table(rows, state.prefix, state.endpoint))
            if alive is None:
                console.print(f"[red]the router at {state.endpoint} does not answer[/]")
        raise typer.Exit(0 if alive is not None and all(r.live for r in rows) else 1)

    @app.command("logs")
    def logs(
        service: str = typer.Argument(
            ...,
            help="A service of the stack (sim, twil_ctrl or <group>_ctrl, supervisor …; `up` for mobman up's own).",
        ),
        follow: bool = typer.Option(
            False, "--follow", "-f", help="Keep printing what it writes (Ctrl-C stops)."
        ),
        lines: int = typer.Option(
            50, "--tail", "-n", help="Print the last N lines first (0 = all)."
        ),
        endpoint: str | None = EndpointOpt,
    ) -> None:
        """Print a service's log (like ``docker compose logs SERVICE``)."""
        import sys

        from rich.console import Console

        from mobman.runtime import stack_state

        console = Console(stderr=True)
        state = _stack_or_exit(endpoint, console.print)
        names = ["up", *(r.name.split(" ")[0] for r in state.services)]
        if service not in names:
            console.print(
                f"[red]error:[/] no service {service!r} in the stack on {state.endpoint}; one of: {', '.join(names)}"
            )
            raise typer.Exit(2)
        log_path = Path(state.log_dir) / "up.log" if service == "up" else state.log_path(service)
        if not log_path.exists():
            console.print(
                f"[red]error:[/] {log_path} does not exist (the stack was started in the foreground: its output is in that terminal)"
                if service == "up"
                else f"[red]error:[/] {log_path} does not exist"
            )
            raise typer.Exit(1)
        with open(log_path, "rb") as f:
            text = f.read()
            out = text.splitlines(keepends=True)
            sys.stdout.buffer.write(b"".join(out[-lines:] if lines else out))
            sys.stdout.flush()
            if not follow:
                return
            try:
                while True:
                    chunk = f.read()
                    if chunk:
                        sys.stdout.buffer.write(chunk)
                        sys.stdout.flush()
                    elif not stack_state.pid_running(state.up_pid):
                        break
                    else:
                        time.sleep(0.2)
            except KeyboardInterrupt:
                pass

    @app.command("down")
    def down(
        endpoint: str | None = EndpointOpt,
        timeout_s: float = typer.Option(
            30.0, "--timeout", help="Seconds to wait for a clean stop before killing what is left."
        ),
    ) -> None:
        """Stop the stack started by ``mobman up`` (``--detach`` or not): every service, cleanly."""
        from rich.console import Console

        from mobman.runtime import stack_state
        from mobman.runtime.stack import marked_processes

        console = Console()
        state = _stack_or_exit(endpoint, console.print)
        console.print(f"stopping the stack on {state.endpoint} (mobman up pid {state.up_pid}) …")
        with contextlib.suppress(ProcessLookupError):
            os.kill(state.up_pid, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        while stack_state.pid_running(state.up_pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [pid for pid in marked_processes(state.up_id) if pid != state.up_pid]
        if stack_state.pid_running(state.up_pid):
            left.append(state.up_pid)
        for pid in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        stack_state.remove_state(state)
        if left:
            console.print(
                f"[yellow]killed {len(left)} process(es) that did not stop within {timeout_s:g} s: {left}[/]"
            )
        console.print(f"stack on {state.endpoint} stopped")


__all__ = ["detach_up", "read_stack_config", "register", "run_up", "status_rows"]
