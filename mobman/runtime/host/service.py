"""The controller host component.

Its queries, its start-up, its loop (isolated) or its steps from the simulator's loop (colocated).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mobman import ROBOTS_DIR
from mobman.bus import Arrivals, Bus, Keys, Outbox, Publisher, Subscriber
from mobman.control import JointStateView, Odometry
from mobman.control.config import ControllersConfig, load_controllers_config
from mobman.description import DiffDriveGroup, RobotFile, load_robot_file
from mobman.description.robot_file import packaged_robot_with_group
from mobman.errors import ConfigError, ControllerError, MobmanError
from mobman.msgs import (
    ActivateRequest,
    ActivityEvent,
    BasePose,
    JointEffortCommand,
    JointState,
    LoadRequest,
    Message,
)
from mobman.runtime.component import ComponentBase, Deferred, ErrorCode, Query, Refused, code_of
from mobman.runtime.host.auxiliary import AuxiliaryStates
from mobman.runtime.host.config import HostConfig, import_plugin
from mobman.runtime.host.lifecycle import VERBS, Lifecycle
from mobman.runtime.host.slot import ControllerSlot
from mobman.runtime.host.tick import Tick

log = logging.getLogger("mobman.host")

#: Idle wait for a joint state before handling queries between ticks [s].
IDLE_S = 0.05


class ControllerHost(Lifecycle, Tick, ComponentBase):
    """Hosts controllers for one robot: the tick and the lifecycle queries.

    Args:
        config: What to host.
        bus: An open bus (the host does not close it).
        controllers: Parsed controllers configuration (default: read ``config.controllers_file``).
        command_sink: Colocated placement: the simulator's loop calls :meth:`step` with each state
            and takes every command through this sink, in its own thread; the commands still go
            out on their keys for the other processes only (observers), batched. None: isolated,
            the host subscribes to its robot's states and runs its own loop (:meth:`run`).
        outbox: Where the per-tick messages nobody waits for (statuses, odometry; colocated also
            the commands) go until the tick ends: the simulator's when colocated (it flushes once
            per tick); by default the host's own, flushed at the end of each step.
        arrivals: Colocated: the simulator's dispatch arrivals, so a query to this host wakes the
            simulator's paused loop (:class:`mobman.runtime.component.QueryDispatch`).
    """

    def __init__(
        self,
        config: HostConfig,
        bus: Bus,
        controllers: ControllersConfig | None = None,
        *,
        command_sink: Callable[[JointEffortCommand], None] | None = None,
        outbox: Outbox | None = None,
        arrivals: Arrivals | None = None,
        local_robots: frozenset[str] = frozenset(),
    ) -> None:
        for plugin in config.plugins:
            import_plugin(plugin)
        self.config = config
        self.bus = bus
        self.keys = Keys(bus.prefix)
        self.name = config.host_name
        self.robot = config.robot
        self.robot_file, group = host_robot_file(config)
        self.group = group
        self.controllers_config = (
            controllers
            if controllers is not None
            else load_controllers_config(config.controllers_file)
        )
        self.sim_rate_hz = self.controllers_config.controller_manager.update_rate
        self.period_s = 1.0 / self.sim_rate_hz
        self.slots: dict[str, ControllerSlot] = {}
        self.tick = -1
        self.stamp_ns = 0
        self._state: JointStateView | None = None
        #: Activations waiting for a first joint state: (request, deferred reply or None at
        #: start-up, monotonic deadline).
        self._waiting: list[tuple[ActivateRequest, Deferred | None, float]] = []
        self._event_seq = 0
        self.command_sink = command_sink
        self._own_outbox = outbox is None
        self.outbox = outbox if outbox is not None else Outbox()
        self._states: Subscriber[JointState] | None = (
            None
            if command_sink is not None
            else bus.subscriber(self.keys.joint_states(self.robot), JointState, mode="latest")
        )
        self._activity = bus.publisher(self.keys.activity(self.name), ActivityEvent, express=False)
        #: Other robots' joint states the controllers read (``Controller.auxiliary_robots``).
        # (those of ``local_robots`` handed over by the simulator that hosts this host)
        self.auxiliary = AuxiliaryStates(bus, self.keys, self.robot, local_robots)
        base = self.robot_file.group(group) if self.robot_file is not None and group else None
        is_base = isinstance(base, DiffDriveGroup)
        want_odometry = config.odometry if config.odometry is not None else is_base
        self.odometry: Odometry | None = None
        self._odom_pub: Publisher[BasePose] | None = None
        self._wheels: tuple[str, str] | None = (
            base.wheels if isinstance(base, DiffDriveGroup) else None
        )
        if want_odometry:
            if self._wheels is None:
                raise ConfigError(
                    "odometry", f"false: robot {self.robot} is no diff_drive group", True
                )
            radius_m, half_track_m = odometry_parameters(
                self.robot_file,
                self._wheels,
                config.robot_description,  # type: ignore[arg-type]
            )
            # the host's own: a controller sharing it (``odometry`` constructor argument) never
            # changes these, whatever its own wheel parameters
            self.odometry = Odometry(radius_m, half_track_m)
            # batched: nothing waits on odometry within the tick (the command went out first)
            self._odom_pub = bus.publisher(
                self.keys.odometry(self.robot), BasePose, express=False, outbox=self.outbox
            )
        self.open_queries(
            bus, lambda verb: self.keys.host(self.name, verb), idle_s=IDLE_S, arrivals=arrivals
        )
        self._startup()
        self._token = bus.liveliness_token(self.keys.alive(f"host/{self.name}"))

    # ------------------------------------------------------------------ queries
    def queries(self) -> Sequence[Query[Any]]:
        """Every lifecycle verb, answered by the loop at a tick boundary."""
        return tuple(
            Query(verb, request_type, self._handler(verb), runs_in="loop")
            for verb, request_type in VERBS.items()
        )

    def _handler(self, verb: str) -> Callable[[Message], Message | Deferred]:
        def handle(request: Message) -> Message | Deferred:
            if verb == "activate" and self._state is None:
                assert isinstance(request, ActivateRequest)
                deferred = Deferred()
                self._waiting.append(
                    (request, deferred, time.monotonic() + 0.9 * self.config.query_wait_s)
                )
                return deferred
            return self._do(verb, request)

        return handle

    # ------------------------------------------------------------------ startup
    def _startup(self) -> None:
        mine = self.controllers_config.for_host(self.name)
        # only what it is told to (no supervisor); ``active: true`` is the supervisor's start-up list
        to_activate = self.config.activate
        for name in to_activate:
            if name not in mine:
                raise ConfigError(
                    "activate",
                    "controllers of host " + self.name + ": " + ", ".join(sorted(mine)),
                    name,
                )
        names = list(mine) if self.config.preload else list(to_activate)
        for name in names:
            self._load(LoadRequest(name=name))
            self._configure(name)
        for name in to_activate:
            self._waiting.append((ActivateRequest(name=name), None, math.inf))

    # ------------------------------------------------------------------ the boundary
    def _boundary(self) -> None:
        """At a tick boundary (loop thread only).

        The activations that waited for a state, then every query waiting.
        """
        if self._waiting:
            self._retry_waiting()
        if self.dispatch is not None:
            self.dispatch.poll()

    def _retry_waiting(self) -> None:
        still = []
        now = time.monotonic()
        for request, deferred, deadline in self._waiting:
            if self._state is None:
                if now < deadline:
                    still.append((request, deferred, deadline))
                    continue
                code, message, hint = (
                    ErrorCode.NO_STATE,
                    f"host {self.name} has received no joint state of robot '{self.robot}'",
                    "start the simulator (or resume it) on the same prefix",
                )
            else:
                try:
                    reply = self._do("activate", request)
                except MobmanError as exc:
                    code, message, hint = code_of(exc), exc.message, exc.hint
                else:
                    if deferred is not None:
                        deferred.reply(reply)
                    continue
            if deferred is None:
                log.error("activate %s: %s: %s", request.name, code, message)
            else:
                deferred.fail(code, message, hint)
        self._waiting = still

    @property
    def has_waiting(self) -> bool:
        """Whether activations wait for a first joint state (they time out in :meth:`idle`)."""
        return bool(self._waiting)

    def idle(self) -> None:
        """Between ticks (no state for a while, or colocated with the simulator paused).

        Apply the requests waiting.
        """
        self._boundary()
        if self._own_outbox:
            self.outbox.flush()

    def step(self, msg: JointState) -> None:
        """Handle one new joint state (:meth:`Tick.step`), then send the tick's statuses and odometry.

        Together, through the host's own outbox (colocated, the simulator flushes its outbox).
        """
        super().step(msg)
        if self._own_outbox:
            self.outbox.flush()

    # ------------------------------------------------------------------ the loop (isolated)
    def run(self, stop: threading.Event | None = None) -> None:
        """Run until ``stop`` is set (isolated placement; colocated, the simulator calls :meth:`step`)."""
        if self._states is None:
            raise ControllerError(
                f"host {self.name} is colocated: the simulator's loop steps it",
                hint="call step() with each JointState instead of run()",
            )
        stop = stop or threading.Event()
        log.info(
            "host %s for robot %s on prefix %s: %s",
            self.name,
            self.robot,
            self.bus.prefix,
            ", ".join(f"{n} ({s.controller.state.value})" for n, s in self.slots.items())
            or "no controllers",
        )
        states = self._states
        while not stop.is_set():
            received = states.recv(IDLE_S)
            if received is None:
                self._boundary()
                continue
            msg = received.message
            if (
                msg.tick == self._answered_tick
            ):  # re-sent while the simulator waits: answered already
                self._boundary()
                continue
            self.step(msg)

    def close(self) -> None:
        """Stop answering queries and undeclare the controllers' endpoints."""
        for _, deferred, _ in self._waiting:
            if deferred is not None:
                deferred.fail(
                    ErrorCode.NO_STATE, f"host {self.name} stopped before a joint state arrived"
                )
        self._waiting = []
        super().close()
        for slot in self.slots.values():
            slot.close()
        self.auxiliary.close()


def host_robot_file(config: HostConfig) -> tuple[RobotFile | None, str]:
    """The robot file of a host and the group its robot is (a copy of).

    ``config.robot_file``, else the first packaged robot file with that group (none: (None, '')).

    Raises:
        ConfigError: The robot file does not load, or has no such group.
    """
    spec = config.robot_file or packaged_robot_with_group(config.robot)
    if not spec:
        return None, ""
    robot = load_robot_file(spec, key="robot_file")
    group = robot.group_of_robot(config.robot)
    if group is None:
        raise ConfigError(
            "robot",
            "a group of robot file " + str(spec) + " (" + ", ".join(robot.groups) + ")",
            config.robot,
        )
    return robot, group


def odometry_parameters(
    robot: RobotFile, wheels: tuple[str, str], robot_description: str = ""
) -> tuple[float, float]:
    """Wheel radius r [m] and half track b [m] of the host's odometry (eqs. (113)–(114)).

    From the robot description (a ``robots/`` file name or a path) when it has the base's wheel
    joints, else from the robot file's URDF; never from a controller's parameters.
    """
    from mobman.models.twil import diff_drive_parameters_from_urdf
    from mobman.runtime.host.lifecycle import urdf_has_joints

    path = robot.urdf_path
    if robot_description and urdf_has_joints(robot_description, wheels):
        path = (
            Path(robot_description)
            if Path(robot_description).is_absolute()
            else ROBOTS_DIR / robot_description
        )
    model = diff_drive_parameters_from_urdf(path, wheels)
    return model.radius_m, model.half_track_m


__all__ = ["ControllerHost", "IDLE_S", "VERBS", "Refused", "host_robot_file", "odometry_parameters"]
