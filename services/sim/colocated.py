"""Placement ``colocated``.

Controller hosts inside the simulator's process, as gz_ros2_control runs the controller manager
inside Gazebo. At step 2 of the tick the loop hands each host its robot's JointState and takes the
commands the host returns directly (no wake-up of another process or thread); the hosts keep their
queries, liveliness tokens, statuses, events and references on the bus, and their commands still go
out on their keys (to the other processes only), so the supervisor, the claim table, the watchdog
and every observer see what they see with isolated hosts. A host that raises is counted
(``host_faults``) and its owners miss the tick: the safe command and the watchdog, as when a host
process dies.

:class:`Colocation` is a mixin of :class:`services.sim.service.SimService`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

from mobman.bus import Bus
from mobman.control.config import ControllersConfig
from mobman.msgs import JointEffortCommand
from mobman.runtime.host import ControllerHost, HostConfig

log = logging.getLogger("mobman.sim")


class Colocation:
    """The colocated hosts of the simulator (mixin)."""

    #: Colocated controller hosts, with the index of their robot in ``self._robots`` (-1: the
    #: world has no such robot; the host answers its queries, as an isolated one would, but
    #: never gets a state).
    hosts: list[tuple[ControllerHost, int]]
    host_faults: int

    def _start_hosts(self, bus: Bus, hosts: Sequence[tuple[HostConfig, ControllersConfig]]) -> None:
        self.hosts = []
        self.host_faults = 0
        self._local_key: tuple[int, int] = (-1, -1)
        self._local = False
        robot_index = {name: i for i, (name, *_rest) in enumerate(self._robots)}
        try:
            for host_config, controllers in hosts:
                if host_config.robot not in robot_index:
                    log.warning(
                        "colocated host %s serves robot %r, which world %r does not have (robots: %s): it gets no state",
                        host_config.host_name,
                        host_config.robot,
                        self.config.world,
                        ", ".join(robot_index),
                    )
                host = ControllerHost(
                    host_config,
                    bus,
                    controllers,
                    command_sink=self._offer_local,
                    outbox=self.outbox,
                    arrivals=self.dispatch.loop_arrivals,  # a query to a host wakes the paused loop
                    # every robot's state is handed over (_step_hosts), none subscribed to
                    local_robots=frozenset(robot_index),
                )
                self.hosts.append((host, robot_index.get(host_config.robot, -1)))
        except BaseException:
            self._close_hosts()
            raise

    def _close_hosts(self) -> None:
        for host, _ in self.hosts:
            host.close()
        self.hosts = []

    def _host_dispatches(self, robotless_only: bool = False) -> list:  # type: ignore[type-arg]
        return [
            h.dispatch
            for h, i in self.hosts
            if h.dispatch is not None and (i < 0 or not robotless_only)
        ]

    def _all_local(self, owners: frozenset[str]) -> bool:
        """Whether every owner is a controller of a colocated host.

        Recomputed when the claim table changes, and every second for controllers loaded or unloaded
        meanwhile.
        """
        key = (self.table.version, self.tick // 1000)
        if key != self._local_key:
            hosts = self.hosts
            self._local_key = key
            self._local = bool(hosts) and all(any(o in h.slots for h, _ in hosts) for o in owners)
        return self._local

    def _offer_local(self, msg: JointEffortCommand) -> None:
        """A command from a colocated host (the loop's thread, inside :meth:`_step_hosts`)."""
        self._heard(msg)
        self.mixer.offer(msg.controller, msg.tick, msg.names, msg.effort)

    def _step_hosts(self) -> None:
        """Hand each colocated host its robot's JointState of this tick.

        It answers through :meth:`_offer_local`. A host that raises misses the tick; the loop goes
        on.
        """
        states = self._last_states
        for host, index in self.hosts:
            if index < 0:
                continue
            try:
                host.step(states[index][1])
            except Exception:
                self.host_faults += 1
                if self.host_faults <= 10 or self.host_faults % 1000 == 0:
                    log.exception(
                        "colocated host %s failed at tick %d (fault %d)",
                        host.name,
                        self.tick,
                        self.host_faults,
                    )
            # then this tick's states of the other robots, for its next step, whether this one
            # failed or not: when a subscription would have had them (at the flush after the
            # step), so a reset at this step or a robot wanted from this step on misses none
            if host.auxiliary.robots:
                for _, msg in states:
                    host.auxiliary.offer(msg)

    def _idle_hosts(self, robotless_only: bool = False) -> None:
        for host, index in self.hosts:
            if robotless_only and index >= 0:
                continue
            try:
                host.idle()
            except Exception:
                self.host_faults += 1
                log.exception("colocated host %s failed while idle", host.name)


__all__ = ["Colocation"]
