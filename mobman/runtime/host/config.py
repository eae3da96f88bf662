"""What a controller host runs (:class:`HostConfig`) and the plugins registering controller types."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path

from mobman.control.config import DEFAULT_PATH
from mobman.errors import ConfigError


@dataclass(frozen=True)
class HostConfig:
    """What a controller host runs.

    Attributes:
        host_name: Name of the host (``twil_ctrl``, ``wam_ctrl``): key of its queries and token.
        robot: Robot whose joint states it reads and whose joints its controllers command.
        controllers_file: ``controllers.yaml`` (its entries with ``host: <host_name>``).
        activate: Controllers to activate on the first joint state, for a stack without a
            supervisor (the scenarios' harness, benchmarks, tests): none by default. The host
            never activates the file's ``active: true`` controllers on its own: the supervisor's
            start-up list does, through a switch, so start-up activation happens once.
        preload: Load and configure every controller of this host in the file at start (else only
            the ones to activate).
        status_every_ticks: Publish each controller's status every this many updates (>= 1).
        odometry: Publish wheel odometry; ``None`` = when the robot is a ``diff_drive`` group of
            the robot file.
        timing_window: Updates kept for the p50/p99 statistics.
        query_wait_s: How long a query waits for the loop (and ``activate`` for a first state) [s].
        plugins: Modules (dotted names or ``.py`` paths) imported at start to register more
            controller types (``--plugin``: a single file). Installed distributions need none:
            their ``mobman.controllers`` entry points are loaded by
            :func:`mobman.control.controller_types`.
        robot_description: URDF of the robot as it is simulated (a file in ``robots/`` or a
            path; ros2_control's ``robot_description``): a controller whose parameters take a
            ``urdf`` and whose configuration sets none computes its model from it, if it has the
            controller's joints ('' = each controller's own default). ``mobman up`` and compose
            give the world's URDF, so on ``twil_wam`` the base controllers use K5…K8 of the
            base with the arm (at the arm's zero pose, where the simulator starts it) rather
            than of the bare base.
        robot_file: The robot file (:mod:`mobman.description.robot_file`: a packaged robot's
            name or a YAML path) whose group ``robot`` is (or is a copy of); '' = the first
            packaged robot file with such a group. Its controllers get it in their
            :class:`~mobman.control.context.ControllerContext`.
    """

    host_name: str
    robot: str
    controllers_file: Path = DEFAULT_PATH
    activate: tuple[str, ...] = ()
    preload: bool = True
    status_every_ticks: int = 10
    odometry: bool | None = None
    timing_window: int = 2000
    query_wait_s: float = 30.0
    plugins: tuple[str, ...] = ()
    robot_description: str = ""
    robot_file: str = ""

    def __post_init__(self) -> None:
        if self.status_every_ticks < 1:
            raise ConfigError("status_every_ticks", "an integer >= 1", self.status_every_ticks)
        if self.timing_window < 1:
            raise ConfigError("timing_window", "an integer >= 1", self.timing_window)
        if not self.query_wait_s > 0:
            raise ConfigError("query_wait_s", "a number of seconds > 0", self.query_wait_s)


def import_plugin(spec: str) -> None:
    """Import a module that registers controller types: a dotted name or a ``.py`` file path.

    For a module or file not installed as a distribution; an installed one declares its types as
    ``mobman.controllers`` entry points instead (:mod:`mobman.control.interface`).

    Raises:
        ConfigError: It cannot be imported.
    """
    if spec in _IMPORTED:
        return
    try:
        if spec.endswith(".py"):
            path = Path(spec).resolve()
            name = f"mobman_plugin_{path.stem}"
            module_spec = importlib.util.spec_from_file_location(name, path)
            if module_spec is None or module_spec.loader is None:
                raise ImportError(f"cannot load {path}")
            module = importlib.util.module_from_spec(module_spec)
            sys.modules[name] = module
            module_spec.loader.exec_module(module)
        else:
            importlib.import_module(spec)
    except Exception as exc:
        raise ConfigError(
            "plugin", "an importable module or .py file", f"{spec}: {type(exc).__name__}: {exc}"
        ) from None
    _IMPORTED.add(spec)


_IMPORTED: set[str] = set()


__all__ = ["HostConfig", "import_plugin"]
