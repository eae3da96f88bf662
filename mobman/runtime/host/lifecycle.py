"""The controller lifecycle on a host, applied at tick boundaries, and what the host reports.

ros2_control's lifecycle: unconfigured → inactive ⇄ active → finalized.

:class:`Lifecycle` is a mixin of :class:`mobman.runtime.host.service.ControllerHost`: it holds
``slots`` and turns each lifecycle verb into a transition or a :class:`Refused` with its
:class:`~mobman.runtime.component.ErrorCode`.
"""

from __future__ import annotations

import functools
import logging
import math
from collections.abc import Sequence
from typing import Any

from mobman.control import controller_types, create_controller
from mobman.control.config import ControllerConfig
from mobman.control.context import ControllerContext
from mobman.errors import ControllerError
from mobman.msgs import (
    ActivateRequest,
    ActivityEvent,
    CleanupRequest,
    ConfigureRequest,
    ControllerReport,
    ControllerState,
    ControllerStatus,
    ControllerTiming,
    ControllerTypeInfo,
    DeactivateRequest,
    Empty,
    HostListReply,
    JointEffortCommand,
    LifecycleReply,
    ListControllersReply,
    ListControllerTypesReply,
    LoadRequest,
    Message,
    NameRequest,
    SetParametersRequest,
    UnloadRequest,
)
from mobman.runtime.component import ErrorCode, Refused
from mobman.runtime.host.slot import ControllerSlot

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


class Lifecycle:
    """Lifecycle transitions, reports and events of a host's controllers (mixin)."""

    slots: dict[str, ControllerSlot]
    robot_file: Any
    group: str
    odometry: Any
    period_s: float

    def _do(self, verb: str, request: Message) -> Message:
        if verb == "load":
            assert isinstance(request, LoadRequest)
            slot = self._load(request)
            return self._lifecycle_reply(slot, f"loaded '{slot.name}' of type {slot.type_name}")
        if verb == "list":
            return self.list_reply()
        if verb == "list_controllers":
            return ListControllersReply(
                controllers=tuple(self.controller_state(s) for s in self.slots.values())
            )
        if verb == "list_controller_types":
            return ListControllerTypesReply(types=self.type_infos())
        if verb == "set_parameters":
            assert isinstance(request, SetParametersRequest)
            name = request.name
            slot = self._slot(name)
            self._require(slot, "set parameters of", "inactive", "active")
            params = {
                k: list(v) if isinstance(v, tuple) else v for k, v in request.parameters.items()
            }
            try:
                slot.controller.set_parameters(params)
            except ControllerError as exc:
                raise Refused(ErrorCode.INVALID_PARAMETERS, exc.message, exc.hint) from None
            self.auxiliary.want(slot.controller.auxiliary_robots)
            self._changed(slot, "set_parameters", parameters=",".join(sorted(params)))
            return self._lifecycle_reply(
                slot, f"set {', '.join(sorted(params))} of '{name}' at tick {self.tick + 1}"
            )
        assert isinstance(request, NameRequest)
        name = request.name
        if verb == "configure":
            slot = self._configure(name)
            return self._lifecycle_reply(slot, f"configured '{name}' (inactive)")
        if verb == "activate":
            slot = self._activate(name)
            return self._lifecycle_reply(
                slot, f"activated '{name}' from tick {slot.active_since_tick}"
            )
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
        raise Refused(
            ErrorCode.UNKNOWN_VERB, f"unknown host verb {verb!r}", "use one of " + ", ".join(VERBS)
        )

    # ------------------------------------------------------------------ lifecycle

    def _slot(self, name: str) -> ControllerSlot:
        slot = self.slots.get(name)
        if slot is None:
            loaded = ", ".join(sorted(self.slots)) or "none"
            raise Refused(
                ErrorCode.UNKNOWN_CONTROLLER,
                f"no controller '{name}' on host {self.name} (loaded: {loaded})",
                "load it first, or use one of the loaded names",
            )
        return slot

    @staticmethod
    def _require(slot: ControllerSlot, action: str, *states: str) -> None:
        state = slot.controller.state.value
        if state not in states:
            raise Refused(
                ErrorCode.INVALID_STATE,
                f"cannot {action} '{slot.name}' in state {state}",
                f"{action} needs state " + " or ".join(states),
            )

    def _load(self, request: LoadRequest) -> ControllerSlot:
        name = request.name
        if name in self.slots:
            raise Refused(
                ErrorCode.EXISTS,
                f"controller '{name}' is already loaded on host {self.name}",
                "unload it first or pick another name",
            )
        if request.host and request.host != self.name:
            raise Refused(
                ErrorCode.WRONG_HOST,
                f"load of '{name}' is addressed to host '{request.host}', this is '{self.name}'",
                f"send it to host {request.host}",
            )
        entry: ControllerConfig | None = self.controllers_config.controllers.get(name)
        types_ = controller_types()
        type_name = request.type or (entry.type if entry is not None else "")
        if not type_name:
            known = ", ".join(sorted(self.controllers_config.for_host(self.name))) or "none"
            raise Refused(
                ErrorCode.UNKNOWN_CONTROLLER,
                f"controller '{name}' is not in the configuration of host {self.name} (configured: {known}) and no type was given",
                "give a type (one of " + ", ".join(sorted(types_)) + ") or use a configured name",
            )
        if type_name not in types_:
            raise Refused(
                ErrorCode.UNKNOWN_TYPE,
                f"unknown controller type '{type_name}'",
                "use one of: " + ", ".join(sorted(types_)),
            )
        if entry is not None and entry.type != type_name:
            entry = (
                None  # a different type under a configured name: the configuration does not apply
            )
        robot = entry.robot if entry is not None else self.robot
        if robot != self.robot:
            raise Refused(
                ErrorCode.WRONG_ROBOT,
                f"controller '{name}' commands robot '{robot}'; host {self.name} serves '{self.robot}'",
                "load it on a host of that robot",
            )
        params: dict[str, Any] = dict(entry.params) if entry is not None else {}
        params.update(
            {k: list(v) if isinstance(v, tuple) else v for k, v in request.parameters.items()}
        )
        joints = request.joints or (entry.joints if entry is not None else ())
        if joints:
            params["joints"] = list(joints)
        try:
            controller = create_controller(type_name, name)
        except ControllerError as exc:
            raise Refused(ErrorCode.UNKNOWN_TYPE, exc.message, exc.hint) from None
        rate = entry.update_rate if entry is not None else 0.0
        slot = ControllerSlot(
            controller,
            type_name,
            robot,
            params,
            rate,
            entry.fallback_controllers if entry is not None else (),
            self.config.timing_window,
        )
        slot.divisor = self._divisor(rate, name)
        colocated = self.command_sink is not None
        # in the outbox with the tick's status and odometry: isolated, the host flushes it at the
        # end of its step (one burst), colocated the simulator does
        slot.cmd_pub = self.bus.publisher(
            self.keys.effort_command(self.robot, name),
            JointEffortCommand,
            express=False,
            remote_only=colocated,
            outbox=self.outbox,
        )
        slot.status_pub = self.bus.publisher(
            self.keys.status(self.robot, name), ControllerStatus, express=False, outbox=self.outbox
        )
        ref_type = controller.reference_type
        if isinstance(ref_type, type) and issubclass(ref_type, Message):
            slot.ref_sub = self.bus.subscriber(
                self.keys.reference(self.robot, name), ref_type, mode="queue", depth=1000
            )
        self.slots[name] = slot
        self._changed(slot, "load")
        return slot

    def controller_context(self) -> ControllerContext:
        """What this host tells its controllers at configure (robot file, group, odometry, period)."""
        return ControllerContext(
            robot=self.robot_file,
            group=self.group,
            odometry=self.odometry,
            robot_description=self.config.robot_description,
            period_s=self.period_s,
            logger=logging.getLogger(f"mobman.host.{self.name}"),
        )

    def _divisor(self, rate_hz: float, name: str) -> int:
        if rate_hz <= 0:
            return 1
        ratio = self.sim_rate_hz / rate_hz
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-9:
            raise Refused(
                ErrorCode.INVALID_PARAMETERS,
                f"update_rate {rate_hz:g} Hz of '{name}' does not divide {self.sim_rate_hz:g} Hz",
                f"use {self.sim_rate_hz:g}/N Hz",
            )
        return n

    def _configure(self, name: str) -> ControllerSlot:
        slot = self._slot(name)
        self._require(slot, "configure", "unconfigured")
        try:
            slot.controller.configure(slot.configure_params, self.controller_context())
        except ControllerError as exc:
            raise Refused(ErrorCode.INVALID_PARAMETERS, exc.message, exc.hint) from None
        slot.last_efforts = (0.0,) * len(slot.controller.joints)
        self.auxiliary.want(slot.controller.auxiliary_robots)
        self._changed(slot, "configure")
        return slot

    def _activate(self, name: str) -> ControllerSlot:
        slot = self._slot(name)
        self._require(slot, "activate", "inactive")
        state = self._state
        assert state is not None
        try:
            slot.controller.activate(state)
        except ControllerError as exc:
            raise Refused(ErrorCode.ACTIVATION_FAILED, exc.message, exc.hint) from None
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

    def _deactivate(self, name: str) -> ControllerSlot:
        slot = self._slot(name)
        self._require(slot, "deactivate", "active")
        slot.controller.deactivate()
        slot.active_since_tick = -1
        self._changed(slot, "deactivate")
        return slot

    # ------------------------------------------------------------------ reports
    def controller_state(self, slot: ControllerSlot) -> ControllerState:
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

    def timing(self, slot: ControllerSlot) -> ControllerTiming:
        """Update-time statistics of a controller."""
        return slot.timing(self.period_s)

    def report(self, slot: ControllerSlot) -> ControllerReport:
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
            host=self.name,
            robot=self.robot,
            tick=self.tick,
            stamp_ns=self.stamp_ns,
            types=self.type_infos(),
            controllers=tuple(self.report(s) for s in self.slots.values()),
        )

    def _lifecycle_reply(self, slot: ControllerSlot, message: str) -> LifecycleReply:
        return LifecycleReply(ok=True, message=message, controller=self.controller_state(slot))

    def _event(
        self, kind: str, message: str, controllers: tuple[ControllerState, ...] = (), **details: str
    ) -> None:
        self._activity.put(
            ActivityEvent(
                seq=self._event_seq,
                source=self.name,
                kind=kind,
                message=message[:4000],
                tick=max(self.tick, -1),
                stamp_ns=self.stamp_ns,
                controllers=controllers,
                details={k: str(v)[:4000] for k, v in details.items()},
            )
        )
        self._event_seq += 1
        log.info("%s: %s", kind, message)

    def _changed(self, slot: ControllerSlot, transition: str, **details: str) -> None:
        state = self.controller_state(slot)
        if transition == "unload":
            state = ControllerState(
                name=state.name,
                type=state.type,
                host=state.host,
                state="finalized",
                robot=state.robot,
                required_command_interfaces=state.required_command_interfaces,
                required_state_interfaces=state.required_state_interfaces,
                fallback_controllers=state.fallback_controllers,
            )
        self._event(
            "controller_state",
            f"{transition} {slot.name}: now {state.state}",
            (state,),
            controller=slot.name,
            transition=transition,
            **details,
        )


__all__ = ["Lifecycle", "VERBS"]


@functools.lru_cache(maxsize=16)
def _urdf_joint_names(urdf: str) -> frozenset[str]:
    from pathlib import Path

    from mobman import ROBOTS_DIR
    from mobman.errors import ModelError
    from mobman.models.urdf_kinematics import UrdfKinematics

    path = Path(urdf) if Path(urdf).is_absolute() else ROBOTS_DIR / urdf
    try:
        return frozenset(j.name for j in UrdfKinematics.from_file(path).joints)
    except ModelError:
        return frozenset()


def urdf_has_joints(urdf: str, joints: Sequence[str]) -> bool:
    """Whether the URDF (a ``robots/`` file name or a path) declares every joint in ``joints``.

    And, with none given, exists and has joints.
    """
    names = _urdf_joint_names(urdf)
    return bool(names) and all(j in names for j in joints)
