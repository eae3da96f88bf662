"""The controller host: runs controller instances of the registered types for one robot.

A host is the process-side half of ros2_control's controller manager (thesis §4.2.5–4.2.6: "read
→ update every active controller → write" at 1 kHz). It owns any number of controllers of the
types registered in :mod:`mobman.control` (plus ``--plugin`` modules), for one robot
(``twil`` or ``wam``), and:

* **the loop** — on every new JointState of its robot (``<prefix>/<robot>/joint_states``,
  latest-value subscriber) it first applies, at this tick boundary, every lifecycle request and
  parameter change waiting; then it publishes the odometry (Twil); then each active controller
  answers the tick with one JointEffortCommand on ``<prefix>/<robot>/effort_command/<name>``
  tagged with the state's tick. Every active controller answers **every** tick (the lockstep
  simulator waits for its owners). A state re-sent by the simulator (same tick) is not answered
  twice.
* **update rates** — a controller with ``update_rate`` R on a simulator of rate S (S/R an integer
  N, ``controller_manager.update_rate`` in ``controllers.yaml``) recomputes on every N-th tick
  counted from its activation tick and, on the ticks between, publishes its last command again
  (a zero-order hold), tagged with the current tick. ``update_rate: 0`` = every tick.
* **references** — on ``<prefix>/<robot>/<name>/reference``, typed by the controller type's
  ``reference_type``, kept in a queue and drained at each tick boundary; the latest one is handed
  to the controller's next update. References that arrive while the controller is not active are
  discarded (a reference is for the active controller, never a stale goal for a later activation).
* **status** — ControllerStatus on ``<prefix>/<robot>/<name>/status`` every
  ``status_every_ticks`` updates, and at once whenever the update goes from ok to failed or back.
* **faults** — :meth:`Controller.update` never raises by contract; should a (third-party)
  controller raise anyway or return a bad command, the host sends the safe command (zero effort
  on its joints), publishes ``ok=False`` with the error and keeps the error in
  ``ControllerState.last_error`` (cleared when it recovers); an ActivityEvent of kind
  ``controller_error`` (``controller_recovered``) marks each transition. The controller stays
  active: whether to switch to a fallback is the supervisor's decision.
* **timing** — per controller: update duration p50/p99 over a window of recent updates, the
  maximum since activation, and overruns (an update longer than the controller's period); in
  the ``get_state`` and ``list`` replies (:class:`mobman.msgs.ControllerTiming`).
* **lifecycle queries** on ``<prefix>/host/<host>/<verb>``; see :mod:`mobman.msgs.host` for the
  table of verbs, request and reply types and error codes. Queries are received by
  :meth:`mobman.bus.Queryable.serve` worker threads, which hand the request to the loop and wait
  for its answer: every change is applied in the loop's thread at a tick boundary (or, when no
  state arrives for 50 ms — paused or absent simulator — between ticks). ``activate`` latches
  the newest joint state; it waits for the first one if none has arrived yet (up to
  ``query_wait_s``, then an Error ``no_state``).
* **liveliness** — token ``<prefix>/alive/host/<host>``; an ActivityEvent (kind
  ``controller_state``) on ``<prefix>/activity/<host>`` on every lifecycle change.
* **odometry** (robot ``twil``) — BasePose (frame ``odom``) on ``<prefix>/twil/odometry`` every
  tick from the wheel angles (:class:`mobman.control.Odometry`), whichever controller is active.
  Controller types taking an ``odometry`` constructor argument (``nonsmooth_backstepping``)
  share this integrator, so their goals are in the published odom frame. The odom frame is the
  pose at the first state received (and again after the simulator's tick goes backwards, i.e. a
  simulator reset).

Until the supervisor exists, the controllers named with ``--activate`` (or, without it, those with
``active: true`` in the configuration) are activated on the first joint state.
"""

from __future__ import annotations

import collections
import importlib
import importlib.util
import inspect
import logging
import math
import queue
import sys
import threading
import time
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from mobman.bus import Bus, Keys, Publisher, Subscriber
from mobman.control import Controller, JointStateView, Odometry, controller_types, create_controller
from mobman.control.config import DEFAULT_PATH, ControllerConfig, ControllersConfig, load_controllers_config
from mobman.errors import ConfigError, ControllerError, MobmanError
from mobman.msgs import (
    ActivateRequest,
    ActivityEvent,
    BasePose,
    CleanupRequest,
    ConfigureRequest,
    ControllerReport,
    ControllerState,
    ControllerStatus,
    ControllerTiming,
    ControllerTypeInfo,
    DeactivateRequest,
    Empty,
    Error,
    HostListReply,
    JointEffortCommand,
    JointState,
    LifecycleReply,
    ListControllersReply,
    ListControllerTypesReply,
    LoadRequest,
    Message,
    NameRequest,
    SetParametersRequest,
    UnloadRequest,
)

log = logging.getLogger("mobman.host")

#: Host verbs and their request types (replies: see :mod:`mobman.msgs.host`).
VERBS: dict[str, type[Message]] = {
    "load": LoadRequest,
    "configure": ConfigureRequest,
    "activate": ActivateRequest,
    "deactivate": DeactivateRequest,
    "cleanup": CleanupRequest,
    "unload": UnloadRequest,
    "set_parameters": SetParametersRequest,
    "get_state": NameRequest,
    "list": Empty,
    "list_controllers": Empty,
    "list_controller_types": Empty,
}

RIGHT_WHEEL_JOINT = "twil_wheel_right_joint"
LEFT_WHEEL_JOINT = "twil_wheel_left_joint"

#: Idle wait for a joint state before handling queries between ticks [s].
IDLE_S = 0.05
#: References that reach inactive controllers are discarded every this many ticks.
DISCARD_EVERY_TICKS = 100


class Refused(MobmanError):
    """A lifecycle request the host refuses; becomes an Error reply with ``code``."""

    def __init__(self, code: str, message: str, hint: str = "") -> None:
        super().__init__(message, hint=hint, code=code)
        self.code = code


@dataclass(frozen=True)
class HostConfig:
    """What a controller host runs.

    Attributes:
        host_name: Name of the host (``twil_ctrl``, ``wam_ctrl``): key of its queries and token.
        robot: Robot whose joint states it reads and whose joints its controllers command.
        controllers_file: ``controllers.yaml`` (its entries with ``host: <host_name>``).
        activate: Controllers to activate on the first joint state; ``None`` = those with
            ``active: true`` in the file.
        preload: Load and configure every controller of this host in the file at start (else only
            the ones to activate).
        status_every_ticks: Publish each controller's status every this many updates (>= 1).
        odometry: Publish wheel odometry; ``None`` = when the robot is ``twil``.
        timing_window: Updates kept for the p50/p99 statistics.
        query_wait_s: How long a query waits for the loop (and ``activate`` for a first state) [s].
        plugins: Modules (dotted names or ``.py`` paths) imported at start to register more
            controller types.
    """

    host_name: str
    robot: str
    controllers_file: Path = DEFAULT_PATH
    activate: tuple[str, ...] | None = None
    preload: bool = True
    status_every_ticks: int = 10
    odometry: bool | None = None
    timing_window: int = 2000
    query_wait_s: float = 30.0
    plugins: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.status_every_ticks < 1:
            raise ConfigError("status_every_ticks", "an integer >= 1", self.status_every_ticks)
        if self.timing_window < 1:
            raise ConfigError("timing_window", "an integer >= 1", self.timing_window)
        if not self.query_wait_s > 0:
            raise ConfigError("query_wait_s", "a number of seconds > 0", self.query_wait_s)


def import_plugin(spec: str) -> None:
    """Import a module that registers controller types: a dotted name or a ``.py`` file path.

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
    except Exception as exc:  # noqa: BLE001 - any import failure is a configuration error
        raise ConfigError("plugin", "an importable module or .py file", f"{spec}: {type(exc).__name__}: {exc}") from None
    _IMPORTED.add(spec)


_IMPORTED: set[str] = set()


# ---------------------------------------------------------------------- one controller


class _Slot:
    """A controller on this host with its bus endpoints, reference, last command and timing."""

    def __init__(
        self,
        controller: Controller,
        type_name: str,
        robot: str,
        configure_params: dict[str, Any],
        update_rate_hz: float,
        fallbacks: tuple[str, ...],
        timing_window: int,
    ) -> None:
        self.controller = controller
        self.type_name = type_name
        self.robot = robot
        self.configure_params = configure_params
        self.update_rate_hz = update_rate_hz
        self.fallbacks = fallbacks
        self.divisor = 1
        self.cmd_pub: Publisher[JointEffortCommand] | None = None
        self.status_pub: Publisher[ControllerStatus] | None = None
        self.ref_sub: Subscriber[Any] | None = None
        self.pending_reference: Any = None
        self.discarded_references = 0
        self.last_efforts: tuple[float, ...] = ()
        self.active_since_tick = -1
        self.last_tick = -1
        self.last_update_t_s: float | None = None
        self.ok = True
        self.last_error = ""
        self.durations_ns: collections.deque[int] = collections.deque(maxlen=timing_window)
        self.max_ns = 0
        self.overruns = 0
        self.ticks = 0
        self.updates = 0
        self.failed = 0

    @property
    def name(self) -> str:
        return self.controller.name

    def reset_timing(self) -> None:
        self.durations_ns.clear()
        self.max_ns = self.overruns = self.ticks = self.updates = self.failed = 0

    def close(self) -> None:
        for endpoint in (self.cmd_pub, self.status_pub, self.ref_sub):
            if endpoint is not None:
                endpoint.close()
        self.cmd_pub = self.status_pub = self.ref_sub = None


# ---------------------------------------------------------------------- the host


class ControllerHost:
    """Hosts controllers for one robot: the tick loop and the lifecycle queries.

    Args:
        config: What to host.
        bus: An open bus (the host does not close it).
        controllers: Parsed controllers configuration (default: read ``config.controllers_file``).
    """

    def __init__(
        self,
        config: HostConfig,
        bus: Bus,
        controllers: ControllersConfig | None = None,
        *,
        command_sink: Callable[[JointEffortCommand], None] | None = None,
    ) -> None:
        for plugin in config.plugins:
            import_plugin(plugin)
        self.config = config
        self.bus = bus
        self.keys = Keys(bus.prefix)
        self.name = config.host_name
        self.robot = config.robot
        self.controllers_config = controllers if controllers is not None else load_controllers_config(config.controllers_file)
        self.sim_rate_hz = self.controllers_config.controller_manager.update_rate
        self.period_s = 1.0 / self.sim_rate_hz
        self.slots: dict[str, _Slot] = {}
        self.tick = -1
        self.stamp_ns = 0
        self._state: JointStateView | None = None
        self._control: queue.SimpleQueue[tuple[str, Message, Future[Message] | None]] = queue.SimpleQueue()
        self._waiting: list[tuple[str, Message, Future[Message] | None, float]] = []
        self._event_seq = 0
        #: Colocated (placement ``colocated``): the simulator's loop calls :meth:`step` with each
        #: state and takes every command through this sink, in its own thread; the commands still go
        #: out on their keys, for the other processes only (observers), batched.
        self.command_sink = command_sink
        #: Called after a query is queued (colocated: wakes the simulator's loop while it is paused).
        self.on_request: Callable[[], None] | None = None
        self._states: Subscriber[JointState] | None = (
            None if command_sink is not None
            else bus.subscriber(self.keys.joint_states(self.robot), JointState, mode="latest")
        )
        self._activity = bus.publisher(self.keys.activity(self.name), ActivityEvent, express=False)
        want_odometry = config.odometry if config.odometry is not None else self.robot == "twil"
        self.odometry: Odometry | None = None
        self._odom_pub: Publisher[BasePose] | None = None
        self._wheel_index: tuple[int, int] | None = None
        self._wheel_names: tuple[str, ...] | None = None
        if want_odometry:
            from mobman import ROBOTS_DIR
            from mobman.models.twil import twil_parameters_from_urdf

            model = twil_parameters_from_urdf(ROBOTS_DIR / "twil.urdf")
            self.odometry = Odometry(model.radius_m, model.half_track_m)
            # batched: nothing waits on odometry within the tick (the command went out first)
            self._odom_pub = bus.publisher(self.keys.odometry(self.robot), BasePose, express=False)
        self._queryables = []
        for verb, request_type in VERBS.items():
            q = bus.queryable(self.keys.host(self.name, verb), request_type)
            q.serve(self._handler(verb), name=f"{self.name}:{verb}")
            self._queryables.append(q)
        self._startup()
        self._token = bus.liveliness_token(self.keys.alive(f"host/{self.name}"))

    # ------------------------------------------------------------------ startup
    def _startup(self) -> None:
        mine = self.controllers_config.for_host(self.name)
        if self.config.activate is None:
            to_activate = tuple(n for n, c in mine.items() if c.active)
        else:
            to_activate = self.config.activate
            for name in to_activate:
                if name not in mine:
                    raise ConfigError(
                        "activate", "controllers of host " + self.name + ": " + ", ".join(sorted(mine)), name
                    )
        names = list(mine) if self.config.preload else list(to_activate)
        for name in names:
            self._load(LoadRequest(name=name))
            self._configure(name)
        for name in to_activate:
            self._waiting.append(("activate", ActivateRequest(name=name), None, math.inf))

    # ------------------------------------------------------------------ queries (worker threads)
    def _handler(self, verb: str) -> Callable[[Message], Message]:
        def handle(request: Message) -> Message:
            future: Future[Message] = Future()
            self._control.put((verb, request, future))
            if self.on_request is not None:
                self.on_request()
            try:
                return future.result(timeout=self.config.query_wait_s)
            except FutureTimeout:
                future.cancel()
                return Error(
                    code="timeout",
                    message=f"host {self.name} did not handle {verb} within {self.config.query_wait_s:g} s",
                    hint="is the host's loop stuck? check its log",
                )

        return handle

    # ------------------------------------------------------------------ control (loop thread)
    def _handle_control(self) -> None:
        """Apply the requests waiting, at a tick boundary (loop thread only)."""
        while True:
            try:
                verb, request, future = self._control.get_nowait()
            except queue.Empty:
                break
            if future is not None and future.cancelled():
                continue
            deadline = time.monotonic() + 0.9 * self.config.query_wait_s
            self._waiting.append((verb, request, future, deadline))
        if not self._waiting:
            return
        still: list[tuple[str, Message, Future[Message] | None, float]] = []
        for verb, request, future, deadline in self._waiting:
            if future is not None and future.cancelled():
                continue
            if verb == "activate" and self._state is None:
                if time.monotonic() < deadline:
                    still.append((verb, request, future, deadline))
                    continue
                reply: Message = Error(
                    code="no_state",
                    message=f"host {self.name} has received no joint state of robot '{self.robot}'",
                    hint="start the simulator (or resume it) on the same prefix",
                )
            else:
                try:
                    reply = self._do(verb, request)
                except Refused as exc:
                    reply = Error(code=exc.code, message=exc.message, hint=exc.hint)
                except MobmanError as exc:
                    reply = Error(code=type(exc).__name__, message=exc.message, hint=exc.hint)
                except Exception as exc:  # noqa: BLE001 - a bug in a handler must not end the loop
                    log.exception("%s failed", verb)
                    reply = Error(code="internal", message=f"{type(exc).__name__}: {exc}")
            if future is None:
                if isinstance(reply, Error):
                    log.error("%s %s: %s: %s", verb, getattr(request, "name", ""), reply.code, reply.message)
                continue
            try:
                future.set_result(reply)
            except Exception:  # cancelled meanwhile (the querier timed out)
                pass
        self._waiting = still

    def _do(self, verb: str, request: Message) -> Message:
        if verb == "load":
            assert isinstance(request, LoadRequest)
            slot = self._load(request)
            return self._lifecycle_reply(slot, f"loaded '{slot.name}' of type {slot.type_name}")
        if verb == "list":
            return self.list_reply()
        if verb == "list_controllers":
            return ListControllersReply(controllers=tuple(self.controller_state(s) for s in self.slots.values()))
        if verb == "list_controller_types":
            return ListControllerTypesReply(types=self.type_infos())
        if verb == "set_parameters":
            assert isinstance(request, SetParametersRequest)
            name = request.name
            slot = self._slot(name)
            self._require(slot, "set parameters of", "inactive", "active")
            params = {k: list(v) if isinstance(v, tuple) else v for k, v in request.parameters.items()}
            try:
                slot.controller.set_parameters(params)
            except ControllerError as exc:
                raise Refused("invalid_parameters", exc.message, exc.hint) from None
            self._changed(slot, "set_parameters", parameters=",".join(sorted(params)))
            return self._lifecycle_reply(slot, f"set {', '.join(sorted(params))} of '{name}' at tick {self.tick + 1}")
        assert isinstance(request, NameRequest)
        name = request.name
        if verb == "configure":
            slot = self._configure(name)
            return self._lifecycle_reply(slot, f"configured '{name}' (inactive)")
        if verb == "activate":
            slot = self._activate(name)
            return self._lifecycle_reply(slot, f"activated '{name}' from tick {slot.active_since_tick}")
        if verb == "deactivate":
            slot = self._deactivate(name)
            return self._lifecycle_reply(slot, f"deactivated '{name}' after tick {slot.last_tick}")
        if verb == "cleanup":
            slot = self._slot(name)
            self._require(slot, "cleanup", "inactive")
            slot.controller.cleanup()
            self._changed(slot, "cleanup")
            return self._lifecycle_reply(slot, f"cleaned up '{name}' (unconfigured)")
        if verb == "unload":
            slot = self._slot(name)
            self._require(slot, "unload", "unconfigured", "inactive")
            slot.controller.shutdown()
            slot.close()
            del self.slots[name]
            self._changed(slot, "unload")
            return self._lifecycle_reply(slot, f"unloaded '{name}'")
        if verb == "get_state":
            return self.report(self._slot(name))
        raise Refused("unknown_verb", f"unknown host verb {verb!r}", "use one of " + ", ".join(VERBS))

    # ------------------------------------------------------------------ lifecycle
    def _slot(self, name: str) -> _Slot:
        slot = self.slots.get(name)
        if slot is None:
            loaded = ", ".join(sorted(self.slots)) or "none"
            raise Refused(
                "unknown_controller",
                f"no controller '{name}' on host {self.name} (loaded: {loaded})",
                "load it first, or use one of the loaded names",
            )
        return slot

    @staticmethod
    def _require(slot: _Slot, action: str, *states: str) -> None:
        state = slot.controller.state.value
        if state not in states:
            raise Refused(
                "invalid_state",
                f"cannot {action} '{slot.name}' in state {state}",
                f"{action} needs state " + " or ".join(states),
            )

    def _load(self, request: LoadRequest) -> _Slot:
        name = request.name
        if name in self.slots:
            raise Refused("exists", f"controller '{name}' is already loaded on host {self.name}", "unload it first or pick another name")
        if request.host and request.host != self.name:
            raise Refused("wrong_host", f"load of '{name}' is addressed to host '{request.host}', this is '{self.name}'", f"send it to host {request.host}")
        entry: ControllerConfig | None = self.controllers_config.controllers.get(name)
        types_ = controller_types()
        type_name = request.type or (entry.type if entry is not None else "")
        if not type_name:
            known = ", ".join(sorted(self.controllers_config.for_host(self.name))) or "none"
            raise Refused(
                "unknown_controller",
                f"controller '{name}' is not in the configuration of host {self.name} (configured: {known}) and no type was given",
                "give a type (one of " + ", ".join(sorted(types_)) + ") or use a configured name",
            )
        if type_name not in types_:
            raise Refused("unknown_type", f"unknown controller type '{type_name}'", "use one of: " + ", ".join(sorted(types_)))
        if entry is not None and entry.type != type_name:
            entry = None  # a different type under a configured name: the configuration does not apply
        robot = entry.robot if entry is not None else self.robot
        if robot != self.robot:
            raise Refused("wrong_robot", f"controller '{name}' commands robot '{robot}'; host {self.name} serves '{self.robot}'", "load it on a host of that robot")
        params: dict[str, Any] = dict(entry.params) if entry is not None else {}
        params.update({k: list(v) if isinstance(v, tuple) else v for k, v in request.parameters.items()})
        joints = request.joints or (entry.joints if entry is not None else ())
        if joints:
            params["joints"] = list(joints)
        cls = types_[type_name]
        kwargs: dict[str, Any] = {}
        if self.odometry is not None and "odometry" in inspect.signature(cls.__init__).parameters:
            kwargs["odometry"] = self.odometry
        try:
            controller = create_controller(type_name, name, **kwargs)
        except ControllerError as exc:
            raise Refused("unknown_type", exc.message, exc.hint) from None
        rate = entry.update_rate if entry is not None else 0.0
        slot = _Slot(
            controller, type_name, robot, params, rate,
            entry.fallback_controllers if entry is not None else (), self.config.timing_window,
        )
        slot.divisor = self._divisor(rate, name)
        colocated = self.command_sink is not None
        slot.cmd_pub = self.bus.publisher(
            self.keys.effort_command(self.robot, name), JointEffortCommand, express=not colocated, remote_only=colocated
        )
        slot.status_pub = self.bus.publisher(self.keys.status(self.robot, name), ControllerStatus, express=False)
        ref_type = controller.reference_type
        if isinstance(ref_type, type) and issubclass(ref_type, Message):
            slot.ref_sub = self.bus.subscriber(self.keys.reference(self.robot, name), ref_type, mode="queue", depth=1000)
        self.slots[name] = slot
        self._changed(slot, "load")
        return slot

    def _divisor(self, rate_hz: float, name: str) -> int:
        if rate_hz <= 0:
            return 1
        ratio = self.sim_rate_hz / rate_hz
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-9:
            raise Refused("invalid_parameters", f"update_rate {rate_hz:g} Hz of '{name}' does not divide {self.sim_rate_hz:g} Hz", f"use {self.sim_rate_hz:g}/N Hz")
        return n

    def _configure(self, name: str) -> _Slot:
        slot = self._slot(name)
        self._require(slot, "configure", "unconfigured")
        try:
            slot.controller.configure(slot.configure_params)
        except ControllerError as exc:
            raise Refused("invalid_parameters", exc.message, exc.hint) from None
        slot.last_efforts = (0.0,) * len(slot.controller.joints)
        self._changed(slot, "configure")
        return slot

    def _activate(self, name: str) -> _Slot:
        slot = self._slot(name)
        self._require(slot, "activate", "inactive")
        state = self._state
        assert state is not None
        try:
            slot.controller.activate(state)
        except ControllerError as exc:
            raise Refused("activation_failed", exc.message, exc.hint) from None
        # At a tick boundary before the updates the controller answers this state's tick; when idle
        # (the newest state was answered already) it answers the next one.
        slot.active_since_tick = state.tick if state.tick > self._answered_tick else state.tick + 1
        slot.last_update_t_s = None
        slot.last_efforts = (0.0,) * len(slot.controller.joints)
        slot.ok, slot.last_error = True, ""
        slot.pending_reference = None
        if slot.ref_sub is not None:
            slot.ref_sub.drain()
        slot.reset_timing()
        self._changed(slot, "activate")
        return slot

    def _deactivate(self, name: str) -> _Slot:
        slot = self._slot(name)
        self._require(slot, "deactivate", "active")
        slot.controller.deactivate()
        slot.active_since_tick = -1
        self._changed(slot, "deactivate")
        return slot

    # ------------------------------------------------------------------ reports
    def controller_state(self, slot: _Slot) -> ControllerState:
        """The ControllerState of a controller."""
        c = slot.controller
        active = c.state.value == "active"
        return ControllerState(
            name=c.name,
            type=slot.type_name,
            host=self.name,
            state=c.state.value,  # type: ignore[arg-type]
            claimed_interfaces=c.command_interfaces if active else (),
            required_command_interfaces=c.command_interfaces,
            required_state_interfaces=c.state_interfaces,
            update_rate_hz=self.sim_rate_hz / slot.divisor,
            robot=slot.robot,
            fallback_controllers=slot.fallbacks,
            last_error=slot.last_error[:4000],
        )

    def timing(self, slot: _Slot) -> ControllerTiming:
        """Update-time statistics of a controller."""
        if slot.durations_ns:
            arr = np.fromiter(slot.durations_ns, dtype=np.float64, count=len(slot.durations_ns))
            p50, p99 = np.percentile(arr, (50.0, 99.0)) / 1000.0
        else:
            p50 = p99 = 0.0
        return ControllerTiming(
            name=slot.name, ticks=slot.ticks, updates=slot.updates, rate_divisor=slot.divisor,
            period_s=slot.divisor * self.period_s, p50_us=float(p50), p99_us=float(p99),
            max_us=slot.max_ns / 1000.0, overruns=slot.overruns, failed_updates=slot.failed,
            window=len(slot.durations_ns),
        )

    def report(self, slot: _Slot) -> ControllerReport:
        """Everything about one controller."""
        c = slot.controller
        names = c.status_names
        values = tuple(float(v) if math.isfinite(v) else 0.0 for v in c.last_result.status)
        if len(values) != len(names):
            names, values = (), ()
        ref = c.reference_type
        return ControllerReport(
            controller=self.controller_state(slot),
            timing=self.timing(slot),
            active_since_tick=slot.active_since_tick,
            last_tick=slot.last_tick,
            status_names=names,
            status_values=values,
            rejected_references=c.rejected_references,
            last_reference_error=c.last_reference_error[:4000],
            reference_type=getattr(ref, "schema_name", "") if ref is not None else "",
        )

    def type_infos(self) -> tuple[ControllerTypeInfo, ...]:
        """The controller types this host can instantiate."""
        return tuple(
            ControllerTypeInfo(type=name, host=self.name, description=cls.description[:4000])
            for name, cls in sorted(controller_types().items())
        )

    def list_reply(self) -> HostListReply:
        """Types and controllers (with timing)."""
        return HostListReply(
            host=self.name, robot=self.robot, tick=self.tick, stamp_ns=self.stamp_ns,
            types=self.type_infos(), controllers=tuple(self.report(s) for s in self.slots.values()),
        )

    def _lifecycle_reply(self, slot: _Slot, message: str) -> LifecycleReply:
        return LifecycleReply(ok=True, message=message, controller=self.controller_state(slot))

    def _event(self, kind: str, message: str, controllers: tuple[ControllerState, ...] = (), **details: str) -> None:
        self._activity.put(
            ActivityEvent(
                seq=self._event_seq, source=self.name, kind=kind, message=message[:4000],
                tick=max(self.tick, -1), stamp_ns=self.stamp_ns, controllers=controllers,
                details={k: str(v)[:4000] for k, v in details.items()},
            )
        )
        self._event_seq += 1
        log.info("%s: %s", kind, message)

    def _changed(self, slot: _Slot, transition: str, **details: str) -> None:
        state = self.controller_state(slot)
        if transition == "unload":
            state = ControllerState(
                name=state.name, type=state.type, host=state.host, state="finalized", robot=state.robot,
                required_command_interfaces=state.required_command_interfaces,
                required_state_interfaces=state.required_state_interfaces,
                fallback_controllers=state.fallback_controllers,
            )
        self._event(
            "controller_state", f"{transition} {slot.name}: now {state.state}", (state,),
            controller=slot.name, transition=transition, **details,
        )

    # ------------------------------------------------------------------ the tick
    _answered_tick = -1
    _odom_restart = False

    def _odometry_step(self, view: JointStateView) -> None:
        odom = self.odometry
        if odom is None or self._odom_pub is None:
            return
        if self._wheel_names is not view.names:
            try:
                self._wheel_index = (view.names.index(RIGHT_WHEEL_JOINT), view.names.index(LEFT_WHEEL_JOINT))
            except ValueError:
                self._wheel_index = None
            self._wheel_names = view.names
        if self._wheel_index is None:
            return
        ir, il = self._wheel_index
        t_s = view.stamp_ns * 1e-9
        if self._odom_restart:
            odom.reset(float(view.position[ir]), float(view.position[il]), stamp_s=t_s)
            self._odom_restart = False
        x, y, th = odom.update(
            float(view.position[ir]), float(view.position[il]), float(view.velocity[ir]), float(view.velocity[il]), t_s
        )
        self._odom_pub.put(
            BasePose(
                robot=self.robot, frame="odom", tick=view.tick, stamp_ns=view.stamp_ns,
                x_m=x, y_m=y, theta_rad=th, v_m_s=odom.v_m_s, omega_rad_s=odom.omega_rad_s,
            )
        )

    def _answer(self, slot: _Slot, view: JointStateView) -> None:
        c = slot.controller
        tick = view.tick
        if slot.ref_sub is not None:
            for r in slot.ref_sub.drain():
                slot.pending_reference = r.message
        due = (tick - slot.active_since_tick) % slot.divisor == 0 or slot.last_update_t_s is None
        if due:
            t_s = view.stamp_ns * 1e-9
            dt_s = slot.divisor * self.period_s if slot.last_update_t_s is None else t_s - slot.last_update_t_s
            reference, slot.pending_reference = slot.pending_reference, None
            n = len(c.joints)
            t0 = time.perf_counter_ns()
            try:
                result = c.update(tick, t_s, dt_s, view, reference)
                efforts = result.efforts
                if type(efforts) is not np.ndarray or efforts.dtype != np.float64:
                    efforts = np.asarray(efforts, dtype=np.float64)
                ok, error, status = result.ok, result.error, result.status
                if efforts.shape != (n,) or not np.isfinite(efforts).all():
                    efforts, ok, error = np.zeros(n), False, f"bad command {result.efforts!r}"
            except Exception as exc:  # noqa: BLE001 - the contract says never; the host survives anyway
                efforts, ok, error, status = np.zeros(n), False, f"{type(exc).__name__}: {exc}", ()
            dt_ns = time.perf_counter_ns() - t0
            slot.durations_ns.append(dt_ns)
            slot.max_ns = max(slot.max_ns, dt_ns)
            if dt_ns > slot.divisor * self.period_s * 1e9:
                slot.overruns += 1
            slot.updates += 1
            slot.last_update_t_s = t_s
            slot.last_efforts = tuple(efforts.tolist())
            changed = ok != slot.ok
            if not ok:
                slot.failed += 1
                slot.last_error = error or "update failed"
            if changed:
                slot.ok = ok
                if ok:
                    slot.last_error = ""
                    self._event("controller_recovered", f"controller {slot.name} updates fine again at tick {tick}", (), controller=slot.name)
                else:
                    self._event("controller_error", f"controller {slot.name} failed at tick {tick}: {error}", (self.controller_state(slot),), controller=slot.name, error=error)
            if changed or slot.updates % self.config.status_every_ticks == 1 or self.config.status_every_ticks == 1:
                self._publish_status(slot, view, ok, error, status)
        assert slot.cmd_pub is not None
        command = JointEffortCommand(controller=slot.name, tick=tick, names=c.joints, effort=slot.last_efforts, stamp_ns=view.stamp_ns)
        if self.command_sink is not None:
            self.command_sink(command)
        slot.cmd_pub.put(command)
        slot.ticks += 1
        slot.last_tick = tick

    def _publish_status(self, slot: _Slot, view: JointStateView, ok: bool, error: str, status: Sequence[float]) -> None:
        names = slot.controller.status_names
        values = tuple(float(v) if math.isfinite(v) else 0.0 for v in status)
        if len(values) != len(names):
            names, values = (), ()
        assert slot.status_pub is not None
        slot.status_pub.put(
            ControllerStatus(
                controller=slot.name, tick=view.tick, stamp_ns=view.stamp_ns, ok=ok,
                error=error[:4000], names=names, values=values,
            )
        )

    def step(self, msg: JointState) -> None:
        """Handle one new joint state: boundary (requests), odometry, every active controller."""
        view = JointStateView.from_msg(msg)
        if msg.tick < self.tick:
            log.warning("tick went back from %d to %d (simulator reset): odometry restarts", self.tick, msg.tick)
            self._odom_restart = True
            for slot in self.slots.values():
                if slot.active_since_tick >= 0:
                    slot.active_since_tick = msg.tick
                    slot.last_update_t_s = None
            self._answered_tick = msg.tick - 1
        self.tick, self.stamp_ns = msg.tick, msg.stamp_ns
        self._state = view
        self._handle_control()
        sweep = msg.tick % DISCARD_EVERY_TICKS == 0
        for slot in self.slots.values():
            if slot.active_since_tick >= 0 and slot.controller.state.value == "active":
                self._answer(slot, view)
            elif sweep and slot.ref_sub is not None:
                # references for an inactive controller are discarded (activation drains the
                # rest); swept now and then, not polled every tick
                slot.discarded_references += len(slot.ref_sub.drain())
        # after the commands (the simulator waits for those, not for this); a controller sharing
        # the integrator has already advanced it to this state, so this adds nothing twice
        self._odometry_step(view)
        self._answered_tick = msg.tick

    def idle(self) -> None:
        """Between ticks (colocated, the simulator paused): apply the requests waiting."""
        self._handle_control()

    def run(self, stop: threading.Event | None = None) -> None:
        """Run until ``stop`` is set (isolated placement; colocated, the simulator calls :meth:`step`)."""
        if self._states is None:
            raise ControllerError(
                f"host {self.name} is colocated: the simulator's loop steps it",
                hint="call step() with each JointState instead of run()",
            )
        stop = stop or threading.Event()
        log.info(
            "host %s for robot %s on prefix %s: %s", self.name, self.robot, self.bus.prefix,
            ", ".join(f"{n} ({s.controller.state.value})" for n, s in self.slots.items()) or "no controllers",
        )
        states = self._states
        while not stop.is_set():
            received = states.recv(IDLE_S)
            if received is None:
                self._handle_control()
                continue
            msg = received.message
            if msg.tick == self._answered_tick:  # re-sent while the simulator waits: answered already
                self._handle_control()
                continue
            self.step(msg)

    def close(self) -> None:
        """Stop the query workers and undeclare the controllers' endpoints."""
        for q in self._queryables:
            q.close()
        for slot in self.slots.values():
            slot.close()


# ---------------------------------------------------------------------- CLI


def host_cli(default_host: str, default_robot: str) -> Any:
    """A typer app running a controller host (``python -m services.twil_ctrl``, ``mobman host …``).

    Args:
        default_host: Host name when ``--host-name`` is not given.
        default_robot: Robot when ``--robot`` is not given.
    """
    import typer

    from mobman.runtime.service import (
        BusOptions,
        setup_logging,
        stop_event_on_signals,
        with_bus_options,
    )

    @with_bus_options
    def run(
        config: Path = typer.Option(DEFAULT_PATH, "--config", help="controllers.yaml (its entries with host: HOST)."),
        activate: Optional[list[str]] = typer.Option(
            None, "--activate", help="Controller to activate on the first joint state (repeatable; default: active: true in the config)."
        ),
        host_name: str = typer.Option(default_host, "--host-name", help="Host name (queries under <prefix>/host/NAME/…)."),
        robot: str = typer.Option(default_robot, "--robot", help="Robot whose joint states to answer."),
        preload: bool = typer.Option(True, "--preload/--no-preload", help="Load and configure all this host's controllers at start."),
        status_every: int = typer.Option(10, "--status-every", help="Publish each controller's status every N updates."),
        odometry: Optional[bool] = typer.Option(None, "--odometry/--no-odometry", help="Publish wheel odometry (default: robot twil)."),
        plugin: Optional[list[str]] = typer.Option(None, "--plugin", help="Module or .py file registering controller types (repeatable)."),
        *, bus_options: BusOptions,
        log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
    ) -> None:
        """Run a controller host: lifecycle queries, one command per active controller per tick."""
        setup_logging(host_name, log_level)
        try:
            cfg, controllers = _host_config(
                config=config, activate=activate, host_name=host_name, robot=robot, preload=preload,
                status_every=status_every, odometry=odometry, plugin=plugin,
            )
            bus_cfg = bus_options.config()
        except MobmanError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        stop = stop_event_on_signals()
        with Bus(bus_cfg) as bus:
            try:
                host = ControllerHost(cfg, bus, controllers)
            except MobmanError as exc:
                typer.echo(f"error: {exc}", err=True)
                raise typer.Exit(2) from None
            try:
                host.run(stop)
            finally:
                host.close()

    app = typer.Typer(add_completion=False, help=f"Controller host ({default_host}, robot {default_robot}).")
    app.command()(run)
    return app


def _host_config(
    *, config: Path, activate: Sequence[str] | None, host_name: str, robot: str, preload: bool,
    status_every: int, odometry: bool | None, plugin: Sequence[str] | None, **_: Any,
) -> tuple[HostConfig, ControllersConfig]:
    """A host's configuration from its command-line values (plugins imported first: the
    controllers file may name their types).

    Raises:
        MobmanError: A bad value, plugin or controllers file.
    """
    cfg = HostConfig(
        host_name=host_name, robot=robot, controllers_file=Path(config),
        activate=tuple(activate) if activate else None, preload=preload,
        status_every_ticks=status_every, odometry=odometry, plugins=tuple(plugin or ()),
    )
    for spec in cfg.plugins:
        import_plugin(spec)
    return cfg, load_controllers_config(cfg.controllers_file)


def parse_host_command(argv: Sequence[str]) -> tuple[HostConfig, ControllersConfig]:
    """A controller host's configuration from its service command, to run it in another
    component's process (placement ``colocated``): ``services.twil_ctrl --config FILE --activate
    NAME …`` takes the same options as ``python -m services.twil_ctrl``. Bus options, if any, are
    ignored: a colocated host shares its process's session.

    Raises:
        ConfigError: Not a host service, or options it does not take.
        MobmanError: See :func:`_host_config`.
    """
    import typer

    if not argv:
        raise ConfigError("colocate", "a host service command: services.twil_ctrl [OPTIONS]", "(empty)")
    module_name = argv[0]
    try:
        module = importlib.import_module(module_name if module_name.endswith(".service") else module_name + ".service")
        app = module.cli_app
    except (ImportError, AttributeError):
        raise ConfigError("colocate", "a host service module (services.twil_ctrl, services.wam_ctrl)", module_name) from None
    command = typer.main.get_command(app)
    try:
        ctx = command.make_context(module_name, list(argv[1:]))
    except Exception as exc:  # typer's (vendored click) usage errors
        raise ConfigError("colocate", f"options of {module_name}", f"{' '.join(argv[1:])}: {getattr(exc, 'format_message', exc.__str__)()}") from None
    return _host_config(**ctx.params)


__all__ = [
    "HostConfig", "ControllerHost", "Refused", "VERBS", "host_cli", "import_plugin", "parse_host_command",
]
