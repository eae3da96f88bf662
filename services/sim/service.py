"""The simulator service: the hardware of the stack. It owns time and runs the tick protocol.

One tick k (the tick protocol; its realtime policies: ARCHITECTURE.md, "Timing of the control path"):

1. At the boundary, install the claim table due for tick k (if any) and answer the
   ``set_claims`` queries waiting for it with ``effective_tick = k``.
2. Publish one JointState per robot (tick k, ``stamp_ns = k·period``), then the Clock and the
   ground-truth BasePose.
3. Collect the JointEffortCommands of tick k (``<prefix>/<robot>/effort_command/<controller>``):
   lockstep waits until every owner whose watchdog has not tripped answered, or until the
   wall-clock deadline; realtime until a reserve before the next period starts (the rest of
   the tick must fit: :data:`services.sim.tick.WORK_RESERVE_MIN_S`). Entries from non-owners are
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

Control queries (``<prefix>/sim/<verb>``) are loop queries of the simulator component
(:mod:`services.sim.queries`): answered by the tick loop at a tick boundary, so every change
happens between two ticks, in the loop's thread.
"""

from __future__ import annotations

import logging
import os
import shlex
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import typer

from mobman.bus import Bus, Keys, Outbox
from mobman.control.config import ControllersConfig
from mobman.msgs import (
    ActivityEvent,
    BasePose,
    BaseState,
    ClaimsReply,
    Clock,
    JointEffortCommand,
    JointState,
    SimStats,
)
from mobman.runtime.component import ComponentBase, Deferred, ErrorCode, run_component
from mobman.runtime.config import parse_override
from mobman.runtime.host import HostConfig, parse_host_command
from mobman.runtime.pacing import Pacer, RealTimeFactor
from mobman.runtime.service import BusOptions, apply_realtime_priority, with_bus_options
from services.sim.apply_log import ApplyLog
from services.sim.backend import Backend, make_backend
from services.sim.claims import ClaimTable, CommandMixer, PendingClaims, effort_interface
from services.sim.colocated import Colocation
from services.sim.config import SimConfig, load_sim_config
from services.sim.queries import VERBS, SimQueries
from services.sim.tick import STATISTICS_EVERY_TICKS, WORK_RESERVE_MIN_S, TickProtocol
from services.sim.watchdog import Watchdog

log = logging.getLogger("mobman.sim")

#: How long the paused loop waits for a query before looking again [s].
PAUSED_WAIT_S = 0.05
#: A realtime simulator under SCHED_FIFO that misses its period this many ticks in a row (it never
#: sleeps: overloaded) drops to the ordinary scheduler for the rest of the run.
FIFO_GIVE_UP_TICKS = 1000


class SimService(TickProtocol, SimQueries, Colocation, ComponentBase):
    """The tick loop and the control queries of one simulated world.

    Args:
        config: Simulator configuration.
        bus: An open bus (the service does not close it).
        apply_log: Write the per-tick applied-owner log here (:mod:`services.sim.apply_log`).
        hosts: Controller hosts to run in this process (placement colocated): their configuration
            and controllers (:func:`mobman.runtime.host.parse_host_command`).
        backend: The hardware to run (a driver, a test's backend); None: the one ``config``
            names (:func:`services.sim.backend.make_backend`). The service closes it.
    """

    name = "sim"

    def __init__(
        self,
        config: SimConfig,
        bus: Bus,
        apply_log: str | Path | None = None,
        hosts: Sequence[tuple[HostConfig, ControllersConfig]] = (),
        backend: Backend | None = None,
    ) -> None:
        self.config = config
        self.bus = bus
        self.keys = Keys(bus.prefix)
        #: The hardware (:class:`services.sim.backend.Backend`), in its initial state: everything
        #: below talks to it only through the protocol.
        self.world: Backend = backend if backend is not None else make_backend(config)
        w = self.world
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
        self._step_waiters: list[Deferred] = []
        self._claim_waiters: list[tuple[PendingClaims, Deferred]] = []
        self.rtf = RealTimeFactor()
        self.pacer = Pacer(config.period_s)
        self._event_seq = 0
        self._hold_age = config.max_command_age_ticks if config.mode == "realtime" else 0
        # realtime: how long the rest of a tick takes after the commands are in (mixing, events,
        # the physics step), a running estimate; the collection stops that long before the
        # period ends, so waiting for a late owner never makes the tick itself late
        self._work_reserve_s = WORK_RESERVE_MIN_S

        #: The tick's messages nobody waits for within it (observers' topics), sent together at the
        #: end of the tick (:class:`mobman.bus.Outbox`); colocated hosts put theirs here too.
        self.outbox = Outbox()
        # robots: (name, publisher, joint slots or None when the robot has every joint in order, names)
        all_slots = tuple(range(len(w.joint_names)))
        self._robots: list[tuple[str, Any, tuple[int, ...] | None, tuple[str, ...]]] = []
        # The states go out with the clock and the ground truth in one burst (the outbox, flushed
        # as soon as they are published): on loopback a non-express put leaves as soon as Zenoh's
        # transmit task is free, as fast as an express one (measured: ping-pong p50 153-169 µs
        # either way), and the burst shares the writes to the observers.
        for robot, slots in w.robots.items():
            pub = bus.publisher(
                self.keys.joint_states(robot), JointState, express=False, outbox=self.outbox
            )
            names = tuple(
                w.joints[i].urdf_name for i in slots
            )  # copies k >= 2: plain URDF names too
            self._robots.append((robot, pub, None if slots == all_slots else slots, names))
        #: robots of copies k >= 2: their commands name plain URDF joints → the simulator's names
        self._qualified: dict[str, dict[str, str]] = {}
        for j in w.joints:
            if j.name != j.urdf_name:
                self._qualified.setdefault(j.robot, {})[j.urdf_name] = j.name
        # Clock and ground truth: nothing waits on these within the tick.
        self._clock_pub = bus.publisher(self.keys.clock(), Clock, express=False, outbox=self.outbox)
        self._truth_pubs = [
            (
                robot,
                copy,
                bus.publisher(
                    self.keys.ground_truth(robot), BasePose, express=False, outbox=self.outbox
                ),
            )
            for robot, copy in w.bases.items()
        ]
        self._base_state_pubs = (
            [
                (
                    robot,
                    copy,
                    bus.publisher(
                        self.keys.base_state(robot), BaseState, express=False, outbox=self.outbox
                    ),
                )
                for robot, copy in w.bases.items()
            ]
            if self.config.publish_base_state
            else []
        )
        self._activity_pub = bus.publisher(self.keys.activity("sim"), ActivityEvent, express=False)
        self._stats_pub = bus.publisher(
            self.keys.sim("statistics"), SimStats, express=False, outbox=self.outbox
        )
        self._commands = bus.subscriber(
            self.keys.effort_command("*", "*"), JointEffortCommand, mode="queue"
        )
        self._last_states: list[tuple[Any, JointState]] = []
        self._apply_log = ApplyLog(apply_log, self.interfaces) if apply_log else None
        self.open_queries(
            bus, self.keys.sim, idle_s=PAUSED_WAIT_S
        )  # the paused loop blocks on its arrivals
        self._start_hosts(bus, hosts)
        self._token = bus.liveliness_token(self.keys.alive("sim"))

    # ------------------------------------------------------------------ the loop
    def _between_ticks(self, wait_s: float = 0.0) -> None:
        """Answer the queries waiting (the simulator's, then the colocated hosts'), at a boundary.

        ``wait_s`` > 0 (paused): first wait up to that long for one. Running, the hosts with a
        robot answer theirs at their own step; only the robotless ones are served here.
        """
        dispatch = self.dispatch
        assert dispatch is not None
        if wait_s > 0:
            self.outbox.flush()  # what the last step or query published (a clock) leaves before the wait
            dispatch.wait(wait_s, self._host_dispatches())
            dispatch.poll()
            if self.hosts:
                self._idle_hosts()
        else:
            if dispatch.waiting():
                dispatch.poll()
            if self.hosts and (
                any(d.waiting() for d in self._host_dispatches(robotless_only=True))
                or any(h.has_waiting for h, i in self.hosts if i < 0)  # an activation to time out
            ):
                self._idle_hosts(robotless_only=True)
        self.outbox.flush()

    def run(self, stop: threading.Event | None = None) -> None:
        """Run until ``stop`` is set or ``max_ticks`` ticks have run."""
        stop = stop or threading.Event()
        realtime = self.config.mode == "realtime"
        max_ticks = self.config.max_ticks
        log.info(
            "sim %s on %s (%s, period %.3g ms) on prefix %s%s%s",
            self.config.world,
            getattr(self.world, "backend", type(self.world).__name__),
            self.config.mode,
            self.period_ns / 1e6,
            self.bus.prefix,
            " [paused]" if self.paused else "",
            "; colocated hosts " + ", ".join(h.name for h, _ in self.hosts) if self.hosts else "",
        )
        self._publish_clock()
        if not self.paused:
            self.rtf.start()
        self.pacer.reset()
        fifo = realtime and os.sched_getscheduler(0) == os.SCHED_FIFO
        late_in_row = 0
        while not stop.is_set():
            if max_ticks and self.ticks >= max_ticks:
                break
            if self.paused and self.step_budget == 0:
                self.rtf.stop()
                if self._apply_log is not None:
                    self._apply_log.flush()
                self._between_ticks(PAUSED_WAIT_S)
                if not self.paused:
                    self.rtf.start()
                continue
            self._between_ticks()
            if self.paused and self.step_budget == 0:
                continue
            if self.paused:
                self.rtf.start()
            self.run_tick()
            if self.paused:
                self.step_budget -= 1
                if self.step_budget == 0:
                    if self._apply_log is not None:  # complete on disk when the step returns
                        self._apply_log.flush()
                    reply = self._reply(True, f"stepped to tick {self.tick}")
                    for d in self._step_waiters:
                        d.reply(reply)
                    self._step_waiters.clear()
                    self.rtf.stop()
                    self._publish_clock()
                elif (
                    realtime
                ):  # stepped ticks keep the period too: remote owners get theirs to answer
                    self.pacer.wait()
            elif realtime:
                late_in_row = late_in_row + 1 if self.pacer.wait() else 0
                if late_in_row >= FIFO_GIVE_UP_TICKS and fifo:
                    # a SCHED_FIFO loop that never sleeps would keep a core from everything else
                    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
                    fifo = False
                    log.warning(
                        "the simulator missed its period %d ticks in a row: it leaves SCHED_FIFO for the rest of the run",
                        late_in_row,
                    )
        self.rtf.stop()
        # answer whatever still waits
        self._between_ticks()
        for d in self._step_waiters:
            d.reply(self._reply(False, "simulator stopped"))
        self._step_waiters.clear()
        for _, d in self._claim_waiters:
            d.reply(ClaimsReply(claims=dict(self.table.claims), effective_tick=-1))
        self._claim_waiters.clear()
        final = self.stats()
        self._stats_pub.put(final)
        self.outbox.flush()
        log.info("sim stopped: %s", final)

    def close(self) -> None:
        """Stop the colocated hosts and the queries, and disconnect the physics client."""
        self._close_hosts()
        super().close()
        if self._apply_log is not None:
            self._apply_log.close()
        self.world.close()


# ---------------------------------------------------------------------- CLI


@with_bus_options
def run(
    world: str | None = typer.Option(
        None,
        "--world",
        help="The robot file simulated: a packaged robot (twil, wam, twil_wam; default twil_wam) or a YAML path (mobman robot init).",
    ),
    backend: str | None = typer.Option(
        None,
        "--backend",
        help="The hardware: pybullet (the PyBullet world, default), model (the project's own "
        "models at a fixed step: fast, deterministic, no contacts) or an installed mobman.backends "
        "entry point; also MOBMAN_SIM_BACKEND.",
    ),
    mode: str | None = typer.Option(
        None, "--mode", help="lockstep or realtime (default lockstep)."
    ),
    gui: bool | None = typer.Option(None, "--gui/--no-gui", help="Open the PyBullet GUI."),
    config: Path | None = typer.Option(
        None, "--config", help="Stack config file (its sim section)."
    ),
    claim: list[str] | None = typer.Option(
        None, "--claim", help="Initial claim INTERFACE=CONTROLLER (repeatable)."
    ),
    copies: int | None = typer.Option(
        None, "--copies", help="Copies of the world's robots (groups base, base_2, …; default 1)."
    ),
    payload_kg: float | None = typer.Option(
        None,
        "--payload-kg",
        help="A point-mass payload at the WAM's tool in kg, unknown to the controllers (payload.mass_kg).",
    ),
    payload_com: tuple[float, float, float] | None = typer.Option(
        None,
        "--payload-com",
        help="The payload's centre of mass X Y Z in metres in the tool frame wam_tool (DH frame 7: joint 7's axes, "
        "0.06 m beyond joint 7's origin along its z) (payload.com_in_tool_m).",
    ),
    max_ticks: int | None = typer.Option(None, "--max-ticks", help="Stop after this many ticks."),
    start_paused: bool | None = typer.Option(
        None, "--start-paused/--no-start-paused", help="Start paused."
    ),
    set_: list[str] | None = typer.Option(
        None, "--set", help="Override any config key: KEY=VALUE (repeatable)."
    ),
    apply_log: Path | None = typer.Option(
        None, "--apply-log", help="Write a per-tick JSON-lines log of the applied owners."
    ),
    colocate: list[str] | None = typer.Option(
        None,
        "--colocate",
        help="Run a controller host in this process (placement colocated): its service command, e.g. "
        "'services.twil_ctrl --config config/controllers.yaml' (repeatable).",
    ),
    *,
    bus_options: BusOptions,
    log_level: str = typer.Option("INFO", "--log-level", help="Logging level."),
) -> None:
    """Run the simulator: the hardware of the stack (joint states out, efforts in)."""

    def prepare() -> tuple[Any, Callable[[Bus], SimService]]:
        overrides: dict[str, Any] = dict(parse_override(s) for s in (set_ or []))
        overrides.update(
            {
                "world": world,
                "backend": backend,
                "mode": mode,
                "gui": gui,
                "max_ticks": max_ticks,
                "start_paused": start_paused,
                "copies": copies,
            }
        )
        if claim:
            overrides["claims"] = dict(c.split("=", 1) for c in claim)
        if payload_kg is not None:
            overrides["payload.mass_kg"] = payload_kg
        if payload_com is not None:
            overrides["payload.com_in_tool_m"] = list(payload_com)
        cfg = load_sim_config(config, overrides)
        hosts = [parse_host_command(shlex.split(spec)) for spec in (colocate or [])]
        if (
            cfg.mode == "realtime"
        ):  # lockstep never sleeps: it must not hold a core at real-time priority
            apply_realtime_priority("sim")
        # A lone simulator is a hub: with no endpoint it listens on the stack's (when free), so
        # `mobman topic echo …` in another terminal finds it with no flags.
        bus_config = bus_options.config(base=cfg.bus, find="hub")
        if (
            cfg.mode == "realtime"
        ):  # the clock is the wall's: never wait for a subscriber's full link
            bus_config = bus_config.with_overrides(congestion_control="drop")
        return bus_config, lambda bus: SimService(cfg, bus, apply_log=apply_log, hosts=hosts)

    run_component("sim", prepare, log_level=log_level)


cli_app = typer.Typer(
    add_completion=False, help="The simulator service (PyBullet or model backend)."
)
cli_app.command()(run)


__all__ = ["SimService", "run", "cli_app", "VERBS", "STATISTICS_EVERY_TICKS", "ErrorCode"]
