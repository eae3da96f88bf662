"""The simulator service: the hardware of the stack. It owns time and runs the tick protocol.

One tick k (DESIGN.md, "The data path: one tick"):

1. At the boundary, install the claim table due for tick k (if any) and answer the
   ``set_claims`` queries waiting for it with ``effective_tick = k``.
2. Publish one JointState per robot (tick k, ``stamp_ns = k·period``), then the Clock and the
   ground-truth BasePose.
3. Collect the JointEffortCommands of tick k (``<prefix>/<robot>/effort_command/<controller>``):
   lockstep waits until every owner whose watchdog has not tripped answered, or until the
   wall-clock deadline; realtime until the next period starts. Entries from non-owners are
   rejected, commands of another tick are late (both counted); the bus counts malformed ones.
4. Unowned interfaces and owners that missed get the safe command (zero effort); the watchdog
   counts the misses, trips an owner after ``watchdog_ticks`` in a row (ActivityEvent on
   ``<prefix>/activity/sim``) and recovers it when its commands return (another event).
   Realtime: an owner that did not answer gets its newest command again if it is at most
   ``max_command_age_ticks`` old (the stale-command policy; counted fresh / stale / safe per
   owner in ``sim/stats`` and in the SimStats published on ``<prefix>/sim/statistics``).
5. Step physics ``control_period_ticks`` times with the efforts, k ← k+1.

Placement ``colocated`` (``--colocate "services.twil_ctrl --config …"``, repeatable): the
controller hosts run in this process, as gz_ros2_control runs the controller manager inside
Gazebo. At step 2 the loop hands each host its robot's JointState and takes the commands it
returns directly (no wake-up of another process or thread); the hosts still declare their
queries, liveliness tokens, statuses, events and references on the bus, and their commands still
go out on their keys (to the other processes only), so the supervisor, the claim table, the
watchdog and every observer see exactly what they see with ``isolated`` hosts. A host or a
controller that raises is counted (``host_faults``) and its owner misses the tick: the safe
command and the watchdog, as when a process dies.

Control queries (``<prefix>/sim/<verb>``) are answered by worker threads that hand the request
to the tick loop and wait for its answer, so every change happens at a tick boundary, in the
loop's thread; the message types are in :mod:`mobman.msgs.sim`.
"""

from __future__ import annotations

import logging
import queue
import shlex
import threading
import time
from concurrent.futures import Future
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import typer

from mobman.bus import Bus, Keys
from mobman.errors import ControllerError, MobmanError
from mobman.msgs import (
    ActivityEvent,
    BasePose,
    ClaimsReply,
    Clock,
    Empty,
    HardwareInterface,
    JointEffortCommand,
    JointState,
    ListHardwareInterfacesReply,
    Message,
    SetClaimsRequest,
    SetInitialStateRequest,
    SimControlReply,
    SimStats,
    StepRequest,
)
from mobman.runtime.config import parse_override
from mobman.runtime.pacing import Pacer, RealTimeFactor
from mobman.runtime.service import (
    BusOptions,
    setup_logging,
    stop_event_on_signals,
    with_bus_options,
)
from mobman.control.config import ControllersConfig
from mobman.runtime.host import ControllerHost, HostConfig, parse_host_command
from services.sim.apply_log import ApplyLog
from services.sim.claims import ClaimTable, CommandMixer, PendingClaims, effort_interface
from services.sim.config import SimConfig, load_sim_config
from services.sim.watchdog import Watchdog
from services.sim.world import World

log = logging.getLogger("mobman.sim")

#: How long a control query waits for the tick loop [s] (set_claims at a far tick, long steps).
QUERY_WAIT_S = 60.0
#: SimStats on ``<prefix>/sim/statistics`` every this many ticks (and once at the end).
STATISTICS_EVERY_TICKS = 1000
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


class SimService:
    """The tick loop and the control queries of one simulated world.

    Args:
        config: Simulator configuration.
        bus: An open bus (the service does not close it).
        apply_log: Write the per-tick applied-owner log here (:mod:`services.sim.apply_log`).
    """

    def __init__(
        self,
        config: SimConfig,
        bus: Bus,
        apply_log: str | Path | None = None,
        hosts: Sequence[tuple[HostConfig, ControllersConfig]] = (),
    ) -> None:
        self.config = config
        self.bus = bus
        self.keys = Keys(bus.prefix)
        self.world = World(
            config.world, physics_dt_s=config.physics_dt_s, gui=config.gui, contacts=config.contacts,
            copies=config.copies, copy_spacing_m=config.copy_spacing_m,
        )
        w = self.world
        self.world.set_initial_state(
            config.initial_joint_positions, config.initial_base_pose if not w.fixed_base else None
        )
        self.interfaces = tuple(effort_interface(n) for n in w.actuated_names)
        self.table = ClaimTable(self.interfaces, dict(config.claims))
        self.mixer = CommandMixer(w.actuated_names, w.effort_limits, self.table)
        self.watchdog = Watchdog(config.watchdog_ticks)
        self.period_ns = config.period_ns
        self.tick = 0
        self.ticks = 0
        self.physics_steps = 0
        self.republished = 0
        self.paused = config.start_paused
        self.step_budget = 0
        self._step_waiters: list[Future[Message]] = []
        self._claim_waiters: list[tuple[PendingClaims, Future[Message]]] = []
        self._control: queue.SimpleQueue[tuple[str, Message, Future[Message]]] = queue.SimpleQueue()
        self.rtf = RealTimeFactor()
        self.pacer = Pacer(config.period_s)
        self._event_seq = 0

        # robots: (name, publisher, joint slots or None when the robot has every joint in order, names)
        all_slots = tuple(range(len(w.joint_names)))
        self._robots: list[tuple[str, Any, tuple[int, ...] | None, tuple[str, ...]]] = []
        #: Per robot, a batched JointState publisher, used while every owner is a colocated
        #: controller: then no process waits for the states within the tick (observers only), and
        #: Zenoh sends the tick's messages in one batch instead of one write each.
        self._batched_states: list[Any] = []
        for robot, slots in w.robots.items():
            pub = bus.publisher(self.keys.joint_states(robot), JointState)
            names = tuple(w.joints[i].urdf_name for i in slots)  # copies k >= 2: plain URDF names too
            self._robots.append((robot, pub, None if slots == all_slots else slots, names))
            if hosts:
                self._batched_states.append(bus.publisher(self.keys.joint_states(robot), JointState, express=False))
        #: robots of copies k >= 2: their commands name plain URDF joints → the simulator's names
        self._qualified: dict[str, dict[str, str]] = {}
        for j in w.joints:
            if j.name != j.urdf_name:
                self._qualified.setdefault(j.robot, {})[j.urdf_name] = j.name
        # Clock and ground truth are batched (express=False): an express put costs ~20 µs, a batched
        # one ~2 µs, and nothing waits on these topics within the tick.
        self._clock_pub = bus.publisher(self.keys.clock(), Clock, express=False)
        self._truth_pubs = [
            (robot, copy, bus.publisher(self.keys.ground_truth(robot), BasePose, express=False))
            for robot, copy in w.bases.items()
        ]
        self._activity_pub = bus.publisher(self.keys.activity("sim"), ActivityEvent, express=False)
        self._commands = bus.subscriber(self.keys.effort_command("*", "*"), JointEffortCommand, mode="queue")
        self._queryables = []
        for verb, request_type in VERBS.items():
            q = bus.queryable(self.keys.sim(verb), request_type)
            q.serve(self._handler(verb), name=f"sim:{verb}")
            self._queryables.append(q)
        self._stats_pub = bus.publisher(self.keys.sim("statistics"), SimStats, express=False)
        self._last_states: list[tuple[Any, JointState]] = []
        self._apply_log = ApplyLog(apply_log, self.interfaces) if apply_log else None
        self.host_faults = 0
        self._local_key: tuple[int, int] = (-1, -1)
        self._local = False
        self._hold_age = config.max_command_age_ticks if config.mode == "realtime" else 0
        #: Colocated controller hosts, with the index of their robot in ``self._robots`` (-1: the
        #: world has no such robot; the host answers its queries, as an isolated one would, but
        #: never gets a state).
        self.hosts: list[tuple[ControllerHost, int]] = []
        robot_index = {name: i for i, (name, *_rest) in enumerate(self._robots)}
        try:
            for host_config, controllers in hosts:
                if host_config.robot not in robot_index:
                    log.warning(
                        "colocated host %s serves robot %r, which world %r does not have (robots: %s): it gets no state",
                        host_config.host_name, host_config.robot, config.world, ", ".join(robot_index),
                    )
                host = ControllerHost(host_config, bus, controllers, command_sink=self._offer_local)
                host.on_request = self._wake
                self.hosts.append((host, robot_index.get(host_config.robot, -1)))
        except BaseException:
            for host, _ in self.hosts:
                host.close()
            raise
        self._token = bus.liveliness_token(self.keys.alive("sim"))

    # ------------------------------------------------------------------ queries (worker threads)
    def _handler(self, verb: str) -> Callable[[Message], Message]:
        def handle(request: Message) -> Message:
            future: Future[Message] = Future()
            self._control.put((verb, request, future))
            return future.result(timeout=QUERY_WAIT_S)

        return handle

    # ------------------------------------------------------------------ control (loop thread)
    def _reply(self, ok: bool, message: str) -> SimControlReply:
        return SimControlReply(
            ok=ok, message=message, tick=self.tick, stamp_ns=self.tick * self.period_ns, paused=self.paused
        )

    def _wake(self) -> None:
        """A colocated host has a query waiting: wake the paused loop (it idles the hosts)."""
        self._control.put(("_wake", Empty(), Future()))

    def _handle_control(self, block_s: float) -> None:
        while True:
            try:
                verb, request, future = self._control.get(timeout=block_s) if block_s > 0 else self._control.get_nowait()
            except queue.Empty:
                return
            block_s = 0.0
            if verb == "_wake":
                continue
            try:
                reply = self._do(verb, request, future)
            except MobmanError as exc:
                future.set_exception(exc)
                continue
            except Exception as exc:  # a bug in a handler must not end the loop
                log.exception("control %s failed", verb)
                future.set_exception(exc)
                continue
            if reply is not None:
                future.set_result(reply)

    def _do(self, verb: str, request: Message, future: Future[Message]) -> Message | None:
        if verb == "pause":
            if not self.paused:
                self.paused = True
                self.rtf.stop()
                self._publish_clock()
            return self._reply(True, "paused")
        if verb == "resume":
            if self.paused:
                self.paused = False
                self.pacer.reset()
            return self._reply(True, "running")
        if verb == "step":
            assert isinstance(request, StepRequest)
            if not self.paused:
                return self._reply(False, "step needs a paused simulator (pause first)")
            self.step_budget += request.ticks
            self._step_waiters.append(future)
            return None
        if verb == "reset":
            self.world.reset()
            self.tick = 0
            self.watchdog = Watchdog(self.config.watchdog_ticks)
            self.mixer.tick = -1
            self.mixer.forget_commands()
            return self._reply(True, "reset to the initial state at tick 0")
        if verb == "set_initial_state":
            assert isinstance(request, SetInitialStateRequest)
            base = request.base_pose
            self.world.set_initial_state(
                request.joint_positions,
                None if base is None or self.world.fixed_base else (base.x_m, base.y_m, base.theta_rad),
            )
            return self._reply(True, "initial state set and applied")
        if verb == "list_interfaces":
            return self.list_interfaces()
        if verb == "set_claims":
            assert isinstance(request, SetClaimsRequest)
            pending = self.table.request(request.claims, request.at_tick)
            self._claim_waiters.append((pending, future))
            if self.paused and pending.at_tick <= self.tick:
                self._boundary()  # install now: the paused loop stands at the boundary before self.tick
            return None
        if verb == "get_claims":
            return ClaimsReply(claims=dict(self.table.claims), effective_tick=self.table.effective_tick)
        if verb == "stats":
            return self.stats()
        raise ControllerError(f"unknown sim verb {verb!r}", hint="use one of " + ", ".join(VERBS))

    def list_interfaces(self) -> ListHardwareInterfacesReply:
        """Command interfaces (with owners and limits) and state interfaces of the world."""
        w = self.world
        robot_of = {j.name: j.robot for j in w.joints}
        commands = tuple(
            HardwareInterface(
                name=effort_interface(j.name), robot=j.robot, kind="command",
                owner=self.table.owner(effort_interface(j.name)) or "", limit=j.effort_limit,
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
        malformed = sum(n for key, n in self.bus.rejects.snapshot().items() if "/effort_command/" in key)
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
        )

    # ------------------------------------------------------------------ events and outputs
    def _event(self, kind: str, message: str, **details: str) -> None:
        self._activity_pub.put(
            ActivityEvent(
                seq=self._event_seq, source="sim", kind=kind, message=message, tick=self.tick,
                stamp_ns=self.tick * self.period_ns, details=details,
            )
        )
        self._event_seq += 1
        log.info("%s: %s", kind, message)

    def _publish_clock(self) -> None:
        self._clock_pub.put(
            Clock(tick=self.tick, stamp_ns=self.tick * self.period_ns, period_ns=self.period_ns, paused=self.paused)
        )

    def _boundary(self) -> None:
        installed = self.table.boundary(self.tick)
        if not installed:
            return
        reply = ClaimsReply(claims=dict(self.table.claims), effective_tick=self.tick)
        done = [(p, f) for p, f in self._claim_waiters if p.installed]
        self._claim_waiters = [(p, f) for p, f in self._claim_waiters if not p.installed]
        for _, future in done:
            future.set_result(reply)
        self.watchdog.forget(self.table.owners())
        self._event(
            "claims", f"claim table installed at tick {self.tick}",
            **{k: v for k, v in sorted(self.table.claims.items())},
        )

    def _all_local(self, owners: frozenset[str]) -> bool:
        """Whether every owner is a controller of a colocated host (recomputed when the claim
        table changes, and every second for controllers loaded or unloaded meanwhile)."""
        key = (self.table.version, self.tick // 1000)
        if key != self._local_key:
            hosts = self.hosts
            self._local_key = key
            self._local = bool(hosts) and all(any(o in h.slots for h, _ in hosts) for o in owners)
        return self._local

    def _publish_states(self, tick: int, stamp_ns: int, batched: bool = False) -> None:
        position, velocity, effort = self.world.read_joints()
        last = self._last_states
        last.clear()
        for index, (robot, pub, slots, names) in enumerate(self._robots):
            if batched:
                pub = self._batched_states[index]
            if slots is None:
                msg = JointState(
                    robot=robot, tick=tick, stamp_ns=stamp_ns, names=names,
                    position=tuple(position), velocity=tuple(velocity), effort=tuple(effort),
                )
            else:
                msg = JointState(
                    robot=robot, tick=tick, stamp_ns=stamp_ns, names=names,
                    position=tuple([position[i] for i in slots]),
                    velocity=tuple([velocity[i] for i in slots]),
                    effort=tuple([effort[i] for i in slots]),
                )
            pub.put(msg)
            last.append((pub, msg))

    def _publish_truth(self, tick: int, stamp_ns: int) -> None:
        self._publish_clock()
        for robot, copy, pub in self._truth_pubs:
            x, y, theta, v, omega = self.world.base_pose(copy)
            pub.put(
                BasePose(
                    robot=robot, frame="world", tick=tick, stamp_ns=stamp_ns,
                    x_m=x, y_m=y, theta_rad=theta, v_m_s=v, omega_rad_s=omega,
                )
            )

    # ------------------------------------------------------------------ the tick
    def _accept(self, received: Any) -> None:
        msg: JointEffortCommand = received.message
        key_controller = received.key_expr.rsplit("/", 1)[-1]
        if msg.controller != key_controller:
            self.mixer.rejected += len(msg.names) or 1
            return
        if self.watchdog.heard(msg.controller):
            self._event(
                "watchdog", f"controller {msg.controller} answers again: its commands are applied",
                controller=msg.controller, state="recovered",
            )
        names = msg.names
        if self._qualified:  # <prefix>/<robot>/effort_command/<controller>
            table = self._qualified.get(received.key_expr.rsplit("/", 3)[-3])
            if table is not None:  # a name the robot does not have maps to "" (rejected by the mixer)
                names = tuple(table.get(n, "") for n in names)
        self.mixer.offer(msg.controller, msg.tick, names, msg.effort)

    def _offer_local(self, msg: JointEffortCommand) -> None:
        """A command from a colocated host (the loop's thread, inside :meth:`_step_hosts`)."""
        if self.watchdog.heard(msg.controller):
            self._event(
                "watchdog", f"controller {msg.controller} answers again: its commands are applied",
                controller=msg.controller, state="recovered",
            )
        self.mixer.offer(msg.controller, msg.tick, msg.names, msg.effort)

    def _step_hosts(self) -> None:
        """Hand each colocated host its robot's JointState of this tick (it answers through
        :meth:`_offer_local`). A host that raises misses the tick; the loop goes on."""
        states = self._last_states
        for host, index in self.hosts:
            if index < 0:
                continue
            try:
                host.step(states[index][1])
            except Exception:  # noqa: BLE001 - a colocated component must not take the simulator down
                self.host_faults += 1
                if self.host_faults <= 10 or self.host_faults % 1000 == 0:
                    log.exception("colocated host %s failed at tick %d (fault %d)", host.name, self.tick, self.host_faults)

    def _idle_hosts(self, robotless_only: bool = False) -> None:
        for host, index in self.hosts:
            if robotless_only and index >= 0:
                continue
            try:
                host.idle()
            except Exception:  # noqa: BLE001
                self.host_faults += 1
                log.exception("colocated host %s failed while idle", host.name)

    def _collect(self, owners: frozenset[str]) -> None:
        """Take commands until every awaited owner answered tick k or the deadline passed."""
        lockstep = self.config.mode == "lockstep"
        answered = self.mixer.answered
        tripped = self.watchdog.tripped
        waiting = [o for o in owners if o not in tripped]
        commands = self._commands
        now = time.monotonic()
        if lockstep:
            deadline = now + self.config.lockstep_deadline_s
            republish_s = self.config.republish_s
            next_republish = now + republish_s if republish_s > 0 else float("inf")
        else:
            deadline = self.pacer.next_deadline_ns / 1e9
            next_republish = float("inf")
        # take what has already arrived (late ones are counted, early ones applied)
        while (r := commands.poll()) is not None:
            self._accept(r)
        while True:
            if all(o in answered for o in waiting):
                return
            now = time.monotonic()
            if now >= deadline:
                return
            if now >= next_republish:
                for pub, msg in self._last_states:
                    pub.put(msg)
                self.republished += 1
                next_republish = now + self.config.republish_s
            r = commands.recv(min(deadline, next_republish) - now)
            if r is not None:
                self._accept(r)

    def run_tick(self) -> None:
        """One tick of the protocol (boundary, publish, collect, apply, step)."""
        self._boundary()
        tick = self.tick
        stamp_ns = tick * self.period_ns
        self.mixer.begin(tick)
        owners = self.table.owners()
        self._publish_states(tick, stamp_ns, batched=self._all_local(owners))
        if self.hosts:
            self._step_hosts()
        if tick % self.config.publish_every_ticks == 0:
            self._publish_truth(tick, stamp_ns)
        self._collect(owners)
        self.mixer.hold(owners, self._hold_age, self.watchdog.tripped)
        if tick % STATISTICS_EVERY_TICKS == 0 and tick > 0:
            self._stats_pub.put(self.stats())
        if self._apply_log is not None:
            self._apply_log.write(tick, self.mixer.slot_owners, self.mixer.applied_by)
        newly, recovered = self.watchdog.end_tick(owners, self.mixer.answered)
        for name in newly:
            self._event(
                "watchdog",
                f"controller {name} missed {self.config.watchdog_ticks} ticks: safe command on "
                + ", ".join(self.table.interfaces_of(name)),
                controller=name, state="tripped", interfaces=",".join(self.table.interfaces_of(name)),
            )
        for name in recovered:
            self._event("watchdog", f"controller {name} answers again", controller=name, state="recovered")
        self.world.step(self.mixer.effort, self.config.control_period_ticks)
        self.physics_steps += self.config.control_period_ticks
        self.rtf.advance(self.period_ns)
        self.ticks += 1
        self.tick = tick + 1

    def run(self, stop: threading.Event | None = None) -> None:
        """Run until ``stop`` is set or ``max_ticks`` ticks have run."""
        stop = stop or threading.Event()
        realtime = self.config.mode == "realtime"
        max_ticks = self.config.max_ticks
        log.info(
            "sim %s (%s, period %.3g ms) on prefix %s%s", self.config.world, self.config.mode,
            self.period_ns / 1e6, self.bus.prefix, " [paused]" if self.paused else "",
        )
        self._publish_clock()
        if not self.paused:
            self.rtf.start()
        self.pacer.reset()
        control = self._control
        while not stop.is_set():
            if max_ticks and self.ticks >= max_ticks:
                break
            if self.paused and self.step_budget == 0:
                self.rtf.stop()
                if self._apply_log is not None:
                    self._apply_log.flush()
                self._handle_control(0.05)
                if self.hosts:
                    self._idle_hosts()
                if not self.paused:
                    self.rtf.start()
                continue
            if not control.empty():
                self._handle_control(0.0)
                if self.hosts:  # a host without a robot never steps: its queries are answered here
                    self._idle_hosts(robotless_only=True)
                if self.paused and self.step_budget == 0:
                    continue
            if self.paused:
                self.rtf.start()
            self.run_tick()
            if self.paused:
                self.step_budget -= 1
                if self.step_budget == 0:
                    reply = self._reply(True, f"stepped to tick {self.tick}")
                    for f in self._step_waiters:
                        f.set_result(reply)
                    self._step_waiters.clear()
                    self.rtf.stop()
                    self._publish_clock()
            elif realtime:
                self.pacer.wait()
        self.rtf.stop()
        # answer whatever still waits
        self._handle_control(0.0)
        for f in self._step_waiters:
            f.set_result(self._reply(False, "simulator stopped"))
        for _, f in self._claim_waiters:
            f.set_result(ClaimsReply(claims=dict(self.table.claims), effective_tick=-1))
        final = self.stats()
        self._stats_pub.put(final)
        log.info("sim stopped: %s", final)

    def close(self) -> None:
        """Stop the query workers and the colocated hosts, and disconnect the physics client."""
        for host, _ in self.hosts:
            host.close()
        for q in self._queryables:
            q.close()
        if self._apply_log is not None:
            self._apply_log.close()
        self.world.close()


# ---------------------------------------------------------------------- CLI


@with_bus_options
def run(
    world: Optional[str] = typer.Option(None, "--world", help="twil, wam or twil_wam (default twil_wam)."),
    mode: Optional[str] = typer.Option(None, "--mode", help="lockstep or realtime (default lockstep)."),
    gui: Optional[bool] = typer.Option(None, "--gui/--no-gui", help="Open the PyBullet GUI."),
    config: Optional[Path] = typer.Option(None, "--config", help="Stack config file (its sim section)."),
    claim: Optional[list[str]] = typer.Option(None, "--claim", help="Initial claim INTERFACE=CONTROLLER (repeatable)."),
    copies: Optional[int] = typer.Option(None, "--copies", help="Copies of the world's robots (twil, twil_2, …; default 1)."),
    max_ticks: Optional[int] = typer.Option(None, "--max-ticks", help="Stop after this many ticks."),
    start_paused: Optional[bool] = typer.Option(None, "--start-paused/--no-start-paused", help="Start paused."),
    set_: Optional[list[str]] = typer.Option(None, "--set", help="Override any config key: KEY=VALUE (repeatable)."),
    apply_log: Optional[Path] = typer.Option(None, "--apply-log", help="Write a per-tick JSON-lines log of the applied owners."),
    colocate: Optional[list[str]] = typer.Option(
        None, "--colocate",
        help="Run a controller host in this process (placement colocated): its service command, e.g. "
        "'services.twil_ctrl --config config/controllers.yaml' (repeatable).",
    ),
    *, bus_options: BusOptions,
    log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
) -> None:
    """Run the PyBullet simulator: the hardware of the stack (joint states out, efforts in)."""
    setup_logging("sim", log_level)
    overrides: dict[str, Any] = dict(parse_override(s) for s in (set_ or []))
    overrides.update({"world": world, "mode": mode, "gui": gui, "max_ticks": max_ticks, "start_paused": start_paused, "copies": copies})
    if claim:
        overrides["claims"] = dict(c.split("=", 1) for c in claim)
    try:
        cfg = load_sim_config(config, overrides)
        bus_cfg = bus_options.config(base=cfg.bus)
        hosts = [parse_host_command(shlex.split(spec)) for spec in (colocate or [])]
    except MobmanError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    stop = stop_event_on_signals()
    with Bus(bus_cfg) as bus:
        try:
            service = SimService(cfg, bus, apply_log=apply_log, hosts=hosts)
        except MobmanError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        try:
            service.run(stop)
        finally:
            service.close()


cli_app = typer.Typer(add_completion=False, help="The PyBullet simulator service.")
cli_app.command()(run)

__all__ = ["SimService", "run", "cli_app", "VERBS"]
