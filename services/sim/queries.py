"""The simulator's control queries (``<prefix>/sim/<verb>``).

Loop queries of its component, each answered by the tick loop at a tick boundary, so every change
happens between two ticks. ``step`` and ``set_claims`` answer later (a
:class:`~mobman.runtime.component.Deferred`): once the ticks have run, once the claim table is
installed. The message types are in :mod:`mobman.msgs.sim`.

:class:`SimQueries` is a mixin of :class:`services.sim.service.SimService`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from mobman.msgs import (
    ClaimsReply,
    Empty,
    HardwareInterface,
    ListHardwareInterfacesReply,
    Message,
    SetClaimsRequest,
    SetInitialStateRequest,
    SimControlReply,
    SimStats,
    StepRequest,
)
from mobman.runtime.component import Deferred, Query
from services.sim.claims import ClaimTable, PendingClaims, effort_interface
from services.sim.watchdog import Watchdog

#: Control verbs and their request types.
VERBS: dict[str, type[Message]] = {
    "pause": Empty,
    "resume": Empty,
    "step": StepRequest,
    "reset": Empty,
    "set_initial_state": SetInitialStateRequest,
    "list_interfaces": Empty,
    "set_claims": SetClaimsRequest,
    "get_claims": Empty,
    "stats": Empty,
}


class SimQueries:
    """The control verbs of the simulator (mixin)."""

    table: ClaimTable
    tick: int
    paused: bool
    step_budget: int
    _step_waiters: list[Deferred]
    _claim_waiters: list[tuple[PendingClaims, Deferred]]

    def queries(self) -> Sequence[Query[Any]]:
        """Every control verb, answered by the tick loop."""
        handlers: dict[str, Callable[[Any], Message | Deferred]] = {
            "pause": self._q_pause,
            "resume": self._q_resume,
            "step": self._q_step,
            "reset": self._q_reset,
            "set_initial_state": self._q_set_initial_state,
            "list_interfaces": lambda _: self.list_interfaces(),
            "set_claims": self._q_set_claims,
            "get_claims": self._q_get_claims,
            "stats": lambda _: self.stats(),
        }
        return tuple(Query(verb, VERBS[verb], handlers[verb], runs_in="loop") for verb in VERBS)

    def _reply(self, ok: bool, message: str) -> SimControlReply:
        return SimControlReply(
            ok=ok,
            message=message,
            tick=self.tick,
            stamp_ns=self.tick * self.period_ns,
            paused=self.paused,
        )

    def _q_pause(self, _: Empty) -> Message:
        if not self.paused:
            self.paused = True
            self.rtf.stop()
            self._publish_clock()
        return self._reply(True, "paused")

    def _q_resume(self, _: Empty) -> Message:
        if self.paused:
            self.paused = False
            self.pacer.reset()
        return self._reply(True, "running")

    def _q_step(self, request: StepRequest) -> Message | Deferred:
        if not self.paused:
            return self._reply(False, "step needs a paused simulator (pause first)")
        if self.step_budget == 0:
            self.pacer.reset()  # realtime: the stepped ticks are paced from now
        self.step_budget += request.ticks
        deferred = Deferred()
        self._step_waiters.append(deferred)
        return deferred

    def _q_reset(self, _: Empty) -> Message:
        self.world.reset()
        self.tick = 0
        self.watchdog = Watchdog(self.config.watchdog_ticks)
        self.mixer.tick = -1
        self.mixer.forget_commands()
        return self._reply(True, "reset to the initial state at tick 0")

    def _q_set_initial_state(self, request: SetInitialStateRequest) -> Message:
        base = request.base_pose
        self.world.set_initial_state(
            request.joint_positions,
            None if base is None or self.world.fixed_base else (base.x_m, base.y_m, base.theta_rad),
        )
        return self._reply(True, "initial state set and applied")

    def _q_set_claims(self, request: SetClaimsRequest) -> Message | Deferred:
        pending = self.table.request(
            request.claims, request.at_tick
        )  # raises ControllerError: an Error reply
        deferred = Deferred()
        self._claim_waiters.append((pending, deferred))
        if self.paused and pending.at_tick <= self.tick:
            self._boundary()  # install now: the paused loop stands at the boundary before self.tick
        return deferred

    def _q_get_claims(self, _: Empty) -> Message:
        return ClaimsReply(claims=dict(self.table.claims), effective_tick=self.table.effective_tick)

    def list_interfaces(self) -> ListHardwareInterfacesReply:
        """Command interfaces (with owners and limits) and state interfaces of the world."""
        w = self.world
        robot_of = {j.name: j.robot for j in w.joints}
        commands = tuple(
            HardwareInterface(
                name=effort_interface(j.name),
                robot=j.robot,
                kind="command",
                owner=self.table.owner(effort_interface(j.name)) or "",
                limit=j.effort_limit,
            )
            for j in w.actuated
        )
        states = tuple(
            HardwareInterface(name=f"{name}/{kind}", robot=robot_of[name], kind="state")
            for name in w.joint_names
            for kind in ("position", "velocity", "effort")
        )
        return ListHardwareInterfacesReply(command_interfaces=commands, state_interfaces=states)

    def stats(self) -> SimStats:
        """A snapshot of the counters."""
        malformed = sum(
            n for key, n in self.bus.rejects.snapshot().items() if "/effort_command/" in key
        )
        return SimStats(
            world=self.config.world,
            mode=self.config.mode,
            tick=self.tick,
            stamp_ns=self.tick * self.period_ns,
            paused=self.paused,
            ticks=self.ticks,
            physics_steps=self.physics_steps,
            wall_s=self.rtf.wall_s,
            real_time_factor=self.rtf.factor,
            misses=self.watchdog.misses,
            misses_by_controller=dict(self.watchdog.misses_by_controller),
            late_commands=self.mixer.late,
            rejected_commands=self.mixer.rejected,
            malformed=malformed,
            watchdog_trips=self.watchdog.trips,
            tripped=tuple(sorted(self.watchdog.tripped)),
            republished=self.republished,
            fresh_by_controller=dict(self.mixer.fresh_by_controller),
            stale_by_controller=dict(self.mixer.stale_by_controller),
            safe_by_controller=dict(self.mixer.safe_by_controller),
            host_faults=self.host_faults,
            overruns=self.pacer.overruns,
        )

    # the rest is the service's (typed here for the mixin)
    world: Any
    mixer: Any
    watchdog: Watchdog
    config: Any
    bus: Any
    rtf: Any
    pacer: Any
    period_ns: int
    ticks: int
    physics_steps: int
    republished: int
    host_faults: int
    pacer: Any
    _publish_clock: Callable[[], None]
    _boundary: Callable[[], None]


__all__ = ["SimQueries", "VERBS"]
