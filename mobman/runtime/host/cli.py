"""The controller host's command line.

``python -m services.twil_ctrl …`` (isolated), and the same command parsed for a host that runs
inside another component's process (colocated).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mobman.bus import Bus
from mobman.control.config import DEFAULT_PATH, ControllersConfig, load_controllers_config
from mobman.errors import ConfigError
from mobman.runtime.component import run_component
from mobman.runtime.host.config import HostConfig, import_plugin
from mobman.runtime.host.service import ControllerHost


def host_cli(default_host: str, default_robot: str) -> Any:
    """A typer app running a controller host (``python -m services.twil_ctrl``, ``mobman host …``).

    Args:
        default_host: Host name when ``--host-name`` is not given ('': ``<robot>_ctrl``).
        default_robot: Robot when ``--robot`` is not given.
    """
    import typer

    from mobman.runtime.service import BusOptions, apply_realtime_priority, with_bus_options

    @with_bus_options
    def run(
        config: Path = typer.Option(
            DEFAULT_PATH, "--config", help="controllers.yaml (its entries with host: HOST)."
        ),
        activate: list[str] | None = typer.Option(
            None,
            "--activate",
            help="Controller to activate on the first joint state, for a stack without a supervisor (repeatable; default: none: the supervisor's start-up list activates the active: true ones).",
        ),
        host_name: str = typer.Option(
            default_host, "--host-name", help="Host name (queries under <prefix>/host/NAME/…)."
        ),
        robot: str = typer.Option(
            default_robot, "--robot", help="Robot whose joint states to answer."
        ),
        preload: bool = typer.Option(
            True,
            "--preload/--no-preload",
            help="Load and configure all this host's controllers at start.",
        ),
        status_every: int = typer.Option(
            10, "--status-every", help="Publish each controller's status every N updates."
        ),
        odometry: bool | None = typer.Option(
            None,
            "--odometry/--no-odometry",
            help="Publish wheel odometry (default: when the robot is a diff_drive group).",
        ),
        plugin: list[str] | None = typer.Option(
            None, "--plugin", help="Module or .py file registering controller types (repeatable)."
        ),
        robot_file: str = typer.Option(
            "",
            "--robot-file",
            help="Robot file (packaged name or YAML path) whose group --robot is (default: the packaged one with that group).",
        ),
        robot_description: str = typer.Option(
            "",
            "--robot-description",
            help="URDF of the simulated robot (robots/ file name or path): the model of controllers whose config sets no 'urdf'.",
        ),
        *,
        bus_options: BusOptions,
        log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
    ) -> None:
        """Run a controller host: lifecycle queries, one command per active controller per tick."""

        def prepare() -> tuple[Any, Callable[[Bus], ControllerHost]]:
            cfg, controllers = _host_config(
                config=config,
                activate=activate,
                host_name=host_name,
                robot=robot,
                preload=preload,
                status_every=status_every,
                odometry=odometry,
                plugin=plugin,
                robot_description=robot_description,
                robot_file=robot_file,
            )
            apply_realtime_priority(cfg.host_name)  # a host blocks between states
            return bus_options.config(), lambda bus: ControllerHost(cfg, bus, controllers)

        run_component(host_name or f"{robot}_ctrl", prepare, log_level=log_level)

    app = typer.Typer(
        add_completion=False, help=f"Controller host ({default_host}, robot {default_robot})."
    )
    app.command()(run)
    return app


def _host_config(
    *,
    config: Path,
    activate: Sequence[str] | None,
    host_name: str,
    robot: str,
    preload: bool,
    status_every: int,
    odometry: bool | None,
    plugin: Sequence[str] | None,
    robot_description: str = "",
    robot_file: str = "",
    **_: Any,
) -> tuple[HostConfig, ControllersConfig]:
    """A host's configuration from its command-line values.

    Plugins imported first: the controllers file may name their types.

    Raises:
        MobmanError: A bad value, plugin or controllers file.
    """
    cfg = HostConfig(
        host_name=host_name or f"{robot}_ctrl",
        robot=robot,
        controllers_file=Path(config),
        activate=tuple(activate or ()),
        preload=preload,
        status_every_ticks=status_every,
        odometry=odometry,
        plugins=tuple(plugin or ()),
        robot_description=robot_description,
        robot_file=robot_file,
    )
    for spec in cfg.plugins:
        import_plugin(spec)
    return cfg, load_controllers_config(cfg.controllers_file)


def parse_host_command(argv: Sequence[str]) -> tuple[HostConfig, ControllersConfig]:
    """A controller host's configuration from its service command, to run it colocated.

    In another component's process (placement ``colocated``): ``services.twil_ctrl --config FILE
    --activate NAME …`` takes the same options as ``python -m services.twil_ctrl``.

    Bus options, if any, are ignored: a colocated host shares its process's session.

    Raises:
        ConfigError: Not a host service, or options it does not take.
        MobmanError: See :func:`_host_config`.
    """
    import typer

    if not argv:
        raise ConfigError(
            "colocate", "a host service command: services.twil_ctrl [OPTIONS]", "(empty)"
        )
    module_name = argv[0]
    try:
        module = importlib.import_module(
            module_name if module_name.endswith(".service") else module_name + ".service"
        )
        app = module.cli_app
    except (ImportError, AttributeError):
        raise ConfigError(
            "colocate", "a host service module (services.ctrl, services.twil_ctrl, …)", module_name
        ) from None
    command = typer.main.get_command(app)
    try:
        ctx = command.make_context(module_name, list(argv[1:]))
    except Exception as exc:  # typer's (vendored click) usage errors
        raise ConfigError(
            "colocate",
            f"options of {module_name}",
            f"{' '.join(argv[1:])}: {getattr(exc, 'format_message', exc.__str__)()}",
        ) from None
    return _host_config(**ctx.params)


__all__ = ["host_cli", "parse_host_command"]
