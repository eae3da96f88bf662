"""``mobman control …``: the supervisor's queries from the command line (like ``ros2 control``).

    mobman control list [-v] | types | interfaces
    mobman control load NAME [--configure|--activate] [--type T] [--host H]
    mobman control configure NAME | cleanup NAME | unload NAME
    mobman control switch --activate A … --deactivate B … [--strict|--best-effort] [--timeout S] [--timeout-ticks N]
    mobman control set-state NAME {active,inactive}
    mobman control set-param NAME KEY=VALUE …
    mobman control goal NAME ARGS… [--wait] [--timeout S] [--json]   (mobman.cli.control_goal)

Human-readable tables by default, ``--json`` for scripts (the reply message as JSON). Exit code 0
on success; 1 with a one-line ``error: …`` on stderr when the supervisor refuses or is not there
(``goal`` has more, see :data:`mobman.cli.control_goal.EXIT_CODES_HELP`). Bus options as for every
service (``--prefix``, ``--connect`` …, or ``MOBMAN_BUS_*``); with none, the command connects to
the local stack (:func:`mobman.runtime.service.cli_bus`) and waits until it is linked.
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Iterator
from typing import Any, NoReturn

import typer

from mobman.runtime.service import BusOptions, with_bus_options

control_app = typer.Typer(
    help="Controller manager: list, load, switch … controllers through the supervisor.",
    no_args_is_help=True,
)

JsonOpt = typer.Option(False, "--json", help="Print the reply as JSON.")
WaitOpt = typer.Option(
    3.0, "--wait", help="How long to wait for the stack's link and the supervisor [s]."
)


def _fail(message: str, code: int = 1) -> NoReturn:
    typer.secho(f"error: {' '.join(message.split())}", fg="red", err=True)
    raise typer.Exit(code)


class _Supervisor:
    """The supervisor's queries over one open bus (the command's session)."""

    def __init__(self, bus: Any, wait_s: float) -> None:
        from mobman.bus import Keys

        self.bus = bus
        self.keys = Keys(bus.prefix)
        self.wait_s = wait_s
        self._seen = False

    def query(self, verb: str, request: Any, reply_type: type, timeout_s: float = 10.0) -> Any:
        """One supervisor query; exits 1 with a one-line reason on an Error or no supervisor."""
        from mobman.errors import MobmanError
        from mobman.msgs import Error

        if not self._seen:
            watcher = self.bus.liveliness_watcher(self.keys.alive("supervisor"))
            if not watcher.wait_for(self.keys.alive("supervisor"), True, self.wait_s):
                _fail(
                    f"no supervisor on prefix '{self.bus.prefix}' (start it: python -m services.supervisor; check --prefix/--connect)"
                )
            watcher.close()
            self._seen = True
        try:
            reply = self.bus.query(
                self.keys.supervisor(verb), request, reply_type, timeout_s=timeout_s
            )
        except MobmanError as exc:
            _fail(str(exc))
        if isinstance(reply, Error):
            _fail(
                f"{reply.code}: {reply.message}" + (f" (hint: {reply.hint})" if reply.hint else "")
            )
        return reply


@contextlib.contextmanager
def _supervisor(options: BusOptions, wait_s: float) -> Iterator[_Supervisor]:
    """The command's bus; exits 1 with the reason when there is none.

    :func:`mobman.runtime.service.cli_bus`: the local stack unless told otherwise, linked before the
    first query.
    """
    from mobman.errors import MobmanError
    from mobman.runtime.service import cli_bus

    try:
        with cli_bus(options, wait_s=max(wait_s, 0.5)) as bus:
            yield _Supervisor(bus, wait_s)
    except MobmanError as exc:
        _fail(str(exc))


def _query(
    opts: _Supervisor, verb: str, request: Any, reply_type: type, timeout_s: float = 10.0
) -> Any:
    """One supervisor query (see :meth:`_Supervisor.query`)."""
    return opts.query(verb, request, reply_type, timeout_s)


def _print_json(message: Any) -> None:
    from mobman.msgs import encode

    typer.echo(json.dumps(json.loads(encode(message)), indent=2))


def _table(title: str, columns: list[str], rows: list[list[str]]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    for c in columns:
        table.add_column(c)
    for r in rows:
        table.add_row(*r)
    Console(width=200).print(table)


def _lifecycle(opts: _Supervisor, verb: str, request: Any, as_json: bool) -> Any:
    from mobman.msgs import LifecycleReply

    reply = _query(opts, verb, request, LifecycleReply)
    if not reply.ok:
        _fail(reply.message)
    if as_json:
        _print_json(reply)
    else:
        typer.echo(reply.message)
    return reply


def _switch(
    opts: _Supervisor,
    activate: list[str],
    deactivate: list[str],
    strict: bool,
    timeout_s: float,
    timeout_ticks: int,
    as_json: bool,
) -> None:
    from mobman.msgs import SwitchReply, SwitchRequest

    request = SwitchRequest(
        activate=tuple(activate),
        deactivate=tuple(deactivate),
        strictness="STRICT" if strict else "BEST_EFFORT",
        timeout_s=timeout_s,
        timeout_ticks=timeout_ticks,
    )
    reply = _query(opts, "switch", request, SwitchReply, timeout_s=(timeout_s or 60.0) + 5.0)
    if as_json:
        _print_json(reply)
    if not reply.ok:
        _fail(reply.message)
    if not as_json:
        typer.echo(reply.message)


def _state_of(opts: _Supervisor, name: str) -> Any:
    from mobman.msgs import Empty, ListControllersReply

    reply = _query(opts, "list_controllers", Empty(), ListControllersReply)
    for c in reply.controllers:
        if c.name == name:
            return c
    _fail(
        f"unknown controller '{name}' (loaded: {', '.join(c.name for c in reply.controllers) or 'none'})"
    )


def _parse_value(text: str) -> Any:
    import yaml

    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if isinstance(value, list):
        return tuple(value)
    return text if value is None else value


# ---------------------------------------------------------------------- commands


@control_app.command("list")
@with_bus_options
def list_cmd(
    verbose: bool = typer.Option(
        False, "-v", "--verbose", help="Interfaces, rates, fallbacks and errors too."
    ),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """List the controllers: name, type, host, state (like ros2 control list_controllers)."""
    from mobman.msgs import Empty, ListControllersReply

    with _supervisor(bus_options, wait) as opts:
        reply = _query(opts, "list_controllers", Empty(), ListControllersReply)
    if as_json:
        _print_json(reply)
        return
    columns = ["name", "type", "host", "state"]
    if verbose:
        columns += ["claimed", "required", "rate [Hz]", "fallbacks", "last error"]
    rows = []
    for c in reply.controllers:
        row = [c.name, c.type, c.host, c.state]
        if verbose:
            row += [
                ", ".join(c.claimed_interfaces),
                ", ".join(c.required_command_interfaces),
                f"{c.update_rate_hz:g}",
                ", ".join(c.fallback_controllers),
                c.last_error,
            ]
        rows.append(row)
    _table("controllers", columns, rows)


@control_app.command("types")
@with_bus_options
def types_cmd(
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """List the controller types the hosts can instantiate."""
    from mobman.msgs import Empty, ListControllerTypesReply

    with _supervisor(bus_options, wait) as opts:
        reply = _query(opts, "list_controller_types", Empty(), ListControllerTypesReply)
    if as_json:
        _print_json(reply)
        return
    _table("controller types", ["type", "host"], [[t.type, t.host] for t in reply.types])


@control_app.command("interfaces")
@with_bus_options
def interfaces_cmd(
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """List the hardware's command interfaces (with owners) and state interfaces."""
    from mobman.msgs import Empty, ListHardwareInterfacesReply

    with _supervisor(bus_options, wait) as opts:
        reply = _query(opts, "list_hardware_interfaces", Empty(), ListHardwareInterfacesReply)
    if as_json:
        _print_json(reply)
        return
    _table(
        "command interfaces",
        ["interface", "robot", "owner", "limit"],
        [[i.name, i.robot, i.owner or "-", f"{i.limit:g}"] for i in reply.command_interfaces],
    )
    _table(
        "state interfaces",
        ["interface", "robot"],
        [[i.name, i.robot] for i in reply.state_interfaces],
    )


@control_app.command("load")
@with_bus_options
def load_cmd(
    name: str = typer.Argument(
        ..., help="Controller name (configured in controllers.yaml, or give --type)."
    ),
    configure: bool = typer.Option(False, "--configure", help="Configure it too (inactive)."),
    activate: bool = typer.Option(
        False, "--activate", help="Configure and activate it (STRICT switch)."
    ),
    type_: str = typer.Option(
        "", "--type", help="Controller type (default: from the configuration)."
    ),
    host: str = typer.Option(
        "", "--host", help="Host to load it on (default: from the configuration)."
    ),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """Load a controller (unconfigured); --configure / --activate go further, like the spawner."""
    from mobman.msgs import ConfigureRequest, LoadRequest

    with _supervisor(bus_options, wait) as opts:
        _lifecycle(opts, "load", LoadRequest(name=name, type=type_, host=host), as_json)
        if configure or activate:
            _lifecycle(opts, "configure", ConfigureRequest(name=name), as_json)
        if activate:
            _switch(opts, [name], [], True, 5.0, 0, as_json)


@control_app.command("configure")
@with_bus_options
def configure_cmd(
    name: str = typer.Argument(..., help="Controller name."),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """Configure a loaded controller (unconfigured → inactive)."""
    from mobman.msgs import ConfigureRequest

    with _supervisor(bus_options, wait) as opts:
        _lifecycle(opts, "configure", ConfigureRequest(name=name), as_json)


@control_app.command("cleanup")
@with_bus_options
def cleanup_cmd(
    name: str = typer.Argument(..., help="Controller name."),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """Clean up an inactive controller (inactive → unconfigured)."""
    from mobman.msgs import CleanupRequest

    with _supervisor(bus_options, wait) as opts:
        _lifecycle(opts, "cleanup", CleanupRequest(name=name), as_json)


@control_app.command("unload")
@with_bus_options
def unload_cmd(
    name: str = typer.Argument(..., help="Controller name."),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """Unload a controller (refused while it is active)."""
    from mobman.msgs import UnloadRequest

    with _supervisor(bus_options, wait) as opts:
        _lifecycle(opts, "unload", UnloadRequest(name=name), as_json)


@control_app.command("switch")
@with_bus_options
def switch_cmd(
    activate: list[str] | None = typer.Option(
        None, "--activate", help="Controller to activate (repeatable)."
    ),
    deactivate: list[str] | None = typer.Option(
        None, "--deactivate", help="Controller to deactivate (repeatable)."
    ),
    strict: bool = typer.Option(
        True, "--strict/--best-effort", help="All or nothing (default), or the valid subset."
    ),
    timeout: float = typer.Option(5.0, "--timeout", help="Wall-clock limit [s] (0 = 60 s)."),
    timeout_ticks: int = typer.Option(
        0, "--timeout-ticks", help="Simulation-time limit [ticks] (0 = none)."
    ),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """Switch controllers as one transaction at a tick boundary; prints the effective tick."""
    if not activate and not deactivate:
        _fail("nothing to switch: give --activate and/or --deactivate")
    with _supervisor(bus_options, wait) as opts:
        _switch(
            opts,
            list(activate or []),
            list(deactivate or []),
            strict,
            timeout,
            timeout_ticks,
            as_json,
        )


@control_app.command("set-state")
@with_bus_options
def set_state_cmd(
    name: str = typer.Argument(..., help="Controller name."),
    state: str = typer.Argument(..., help="active or inactive."),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """Bring a controller to the active or inactive state (configuring it if needed)."""
    from mobman.msgs import ConfigureRequest

    if state not in ("active", "inactive"):
        _fail(f"unknown state '{state}': use active or inactive")
    with _supervisor(bus_options, wait) as opts:
        current = _state_of(opts, name)
        if current.state == "unconfigured":
            _lifecycle(opts, "configure", ConfigureRequest(name=name), as_json)
            if state == "inactive":
                return
        if state == "active":
            if current.state == "active" and current.claimed_interfaces:
                typer.echo(f"'{name}' is already active")
                return
            _switch(opts, [name], [], True, 5.0, 0, as_json)
        elif current.state == "active":
            _switch(opts, [], [name], True, 5.0, 0, as_json)
        else:
            typer.echo(f"'{name}' is already {current.state}")


@control_app.command("set-param")
@with_bus_options
def set_param_cmd(
    name: str = typer.Argument(..., help="Controller name."),
    assignments: list[str] = typer.Argument(
        ..., help="KEY=VALUE (YAML values: 1.5, true, [1, 2])."
    ),
    as_json: bool = JsonOpt,
    wait: float = WaitOpt,
    *,
    bus_options: BusOptions,
) -> None:
    """Set parameters of a controller (applied at a tick boundary)."""
    from mobman.msgs import SetParametersRequest

    params: dict[str, Any] = {}
    for a in assignments:
        if "=" not in a:
            _fail(f"'{a}' is not KEY=VALUE")
        key, value = a.split("=", 1)
        params[key.strip()] = _parse_value(value)
    try:
        request = SetParametersRequest(name=name, parameters=params)
    except Exception as exc:
        _fail(f"bad parameter values: {exc}")
    with _supervisor(bus_options, wait) as opts:
        _lifecycle(opts, "set_parameters", request, as_json)


@control_app.command(
    "goal",
    context_settings={"ignore_unknown_options": True, "allow_interspersed_args": True},
)
@with_bus_options
def goal_cmd(
    name: str = typer.Argument(..., help="Controller name (its type says what the goal is)."),
    values: list[str] | None = typer.Argument(
        None,
        metavar="ARGS...",
        help="nonsmooth_backstepping: X Y THETA [m, m, rad] (odom frame); linearizing: V_DOT OMEGA_DOT "
        "[m/s², rad/s²]; computed_torque, joint_trajectory: one position per joint [rad] or a pose "
        "(home, home_libbarrett, initial, zero); cartesian_goal: X Y Z QX QY QZ QW or X Y Z ROLL PITCH YAW "
        "(shoulder frame). Angles may end in 'deg'.",
    ),
    wait: bool = typer.Option(
        False,
        "--wait",
        help="Follow the controller's status until the goal is reached (feedback on the way).",
    ),
    timeout: float = typer.Option(
        60.0, "--timeout", help="Wall-clock limit of --wait [s] (0 = none)."
    ),
    arm_angle: float | None = typer.Option(
        None, "--arm-angle", help="cartesian_goal: arm angle φ of the IK [rad] (default: keep)."
    ),
    duration: float = typer.Option(
        0.0, "--duration", help="cartesian_goal: minimum duration of the motion [s]."
    ),
    as_json: bool = typer.Option(
        False,
        "--json",
        help="Print a final JSON result (goal, outcome, reached, errors, elapsed_s).",
    ),
    *,
    bus_options: BusOptions,
) -> None:
    """Send a controller its goal (like ros2 action send_goal).

    A base pose, accelerations, joint positions or a named pose, or a tool pose, checked against the
    controller's type. With --wait, print the distance/heading or joint error once a second (a live
    line on a terminal) until the controller reports the goal reached within its tolerances (its
    parameters).

    Exit codes: 0 reached (with --wait) or taken; 1 no stack/supervisor, refused, not active or no
    status; 2 arguments do not fit the type; 3 --timeout; 4 switched away or deactivated while
    waiting; 5 controller error status or goal rejected.
    """
    from mobman.cli import control_goal as g
    from mobman.msgs import Empty, ListControllersReply

    args = list(values or [])
    if args and args[0] == "--":
        args = args[1:]
    with _supervisor(bus_options, 3.0) as opts:
        reply = _query(opts, "list_controllers", Empty(), ListControllersReply)
        state = next((c for c in reply.controllers if c.name == name), None)
        if state is None:
            _fail(
                f"unknown controller '{name}' (loaded: {', '.join(c.name for c in reply.controllers) or 'none'})"
            )
        joints = tuple(i.rsplit("/", 1)[0] for i in state.required_command_interfaces)
        try:
            reference = g.build_reference(
                name, state.type, args, joints, arm_angle_rad=arm_angle, duration_s=duration
            )
        except g.GoalArgumentError as exc:
            _fail(str(exc), g.EXIT_USAGE)
        kind = g.GOAL_KINDS[state.type]
        if wait and not kind.has_goal:
            _fail(
                f"'{name}' ({state.type}) takes {kind.meaning}, which are applied, not reached: drop --wait",
                g.EXIT_USAGE,
            )
        if state.state != "active":
            _fail(
                f"'{name}' is {state.state}: a goal goes to an active controller "
                f"(activate it: mobman control switch --activate {name} --deactivate <the current owner>)"
            )
        robot = state.robot or (joints[0].split("_", 1)[0] if joints else "")

        def controller_state() -> Any:
            from mobman.errors import MobmanError
            from mobman.msgs import Error

            try:
                now = opts.bus.query(
                    opts.keys.supervisor("list_controllers"),
                    Empty(),
                    ListControllersReply,
                    timeout_s=2.0,
                )
            except MobmanError:
                return None
            if isinstance(now, Error):
                return None
            return next((c for c in now.controllers if c.name == name), None)

        stream = sys.stderr if as_json else sys.stdout
        live = stream.isatty()
        printed: list[int] = [0]

        def feedback(line: str) -> None:
            if live:
                stream.write("\r" + line.ljust(printed[0]))
                printed[0] = len(line)
            else:
                stream.write(line + "\n")
            stream.flush()

        outcome = g.send_goal(
            opts.bus,
            robot,
            name,
            state.type,
            reference,
            wait=wait,
            timeout_s=timeout,
            controller_state=controller_state,
            feedback=feedback,
            feedback_every_s=0.2 if live else 1.0,
        )
        if live and printed[0]:
            stream.write("\n")
    if as_json:
        import msgspec

        typer.echo(
            json.dumps(
                {
                    "controller": name,
                    "type": state.type,
                    "robot": robot,
                    "goal": {
                        "message": type(reference).schema_name,
                        **msgspec.to_builtins(reference),
                    },
                    "outcome": outcome.outcome,
                    "reached": outcome.reached,
                    "errors": g.goal_errors(state.type, outcome.status),
                    "elapsed_s": round(outcome.elapsed_s, 3),
                    "sim_elapsed_s": round(outcome.sim_elapsed_s, 3),
                    "exit_code": outcome.code,
                    "message": outcome.message,
                },
                indent=2,
            )
        )
    if outcome.code != g.EXIT_REACHED:
        if as_json:
            raise typer.Exit(outcome.code)
        _fail(outcome.message, outcome.code)
    if not as_json:
        typer.echo(outcome.message)


def register(app: typer.Typer) -> None:
    """Add ``mobman control`` to the top-level app."""
    app.add_typer(control_app, name="control")


__all__ = ["control_app", "register"]
