"""Joint states of other robots for the controllers of a host (``Controller.auxiliary_robots``).

The base's gain-scheduled controllers read the arm's joint positions (``wam``) on the ``twil`` host.

One ring subscriber per robot on ``<prefix>/<robot>/joint_states``, drained at every tick of the
host. Before the update of tick k a controller gets the newest state of a tick **before k**: the
simulator publishes every robot's state of tick k−1 before the host's robot's state of tick k
(in the same order on one link, isolated; flushed at the end of tick k−1 when colocated, where
the states of tick k are handed over before they are flushed), so that state has arrived in
either placement, and a lockstep run stays deterministic, while one of tick k may or may not have.

Copies of a world (``--copies``): a host of ``twil_2`` reads ``wam_2`` for ``wam``.

A host colocated in the simulator is handed the other robots' states by the simulator's loop
(:meth:`AuxiliaryStates.offer`, the robots of ``local_robots``) instead of subscribing to them:
the same states in the same order, without a trip through Zenoh and a decode inside the
simulator's own process. The view of a state is built when a controller asks for it, not at
every tick.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from mobman.bus import Bus, Keys, Subscriber
from mobman.control import JointStateView
from mobman.msgs import JointState

#: Depth of each robot's ring (drained every tick; states of ticks to come wait in it). A ring, not
#: a FIFO queue: a host that does not tick (a robotless host colocated in the simulator) never
#: drains it, and a full FIFO blocked the simulator's put of that robot's state at tick 10,001.
QUEUE_DEPTH = 10000


def copy_robot(robot: str, host_robot: str) -> str:
    """The robot ``robot`` of the same world copy as ``host_robot``.

    ``wam`` for ``twil``, ``wam_2`` for ``twil_2``.
    """
    m = re.fullmatch(r".+(_\d+)", host_robot)
    return robot + m.group(1) if m else robot


class AuxiliaryStates:
    """The newest joint state before the current tick of each auxiliary robot.

    Args:
        bus: The host's bus.
        keys: Its keys.
        host_robot: The host's robot (for the copy suffix).
        local_robots: Robots (their names in the world) whose states the owner hands over with
            :meth:`offer`, so none is subscribed to (a host colocated in their simulator).
    """

    def __init__(
        self, bus: Bus, keys: Keys, host_robot: str, local_robots: frozenset[str] = frozenset()
    ) -> None:
        self._bus = bus
        self._keys = keys
        self._host_robot = host_robot
        self._local_robots = local_robots
        self._subs: dict[str, Subscriber[JointState] | None] = {}
        #: Declared robot name by world robot name, for the robots handed over by :meth:`offer`.
        self._offered: dict[str, str] = {}
        #: States of the current tick or later, by declared robot name (they wait for their tick).
        self._ahead: dict[str, list[JointState]] = {}
        #: The newest state of a tick before the current one, by declared robot name.
        self._newest: dict[str, JointState] = {}
        self._views: dict[str, JointStateView] = {}
        #: How many states each robot delivered (a new newest state before the tick).
        self.received: dict[str, int] = {}

    @property
    def robots(self) -> tuple[str, ...]:
        """The robots wanted (declared names), subscribed to or handed over."""
        return tuple(self._subs)

    @property
    def latest(self) -> dict[str, JointStateView]:
        """The newest state of a tick before the current one, as a view, by declared robot name."""
        return {robot: view for robot in self._newest if (view := self.view(robot)) is not None}

    def view(self, robot: str) -> JointStateView | None:
        """The newest state of ``robot`` (declared name) before the current tick, or None.

        The same object until a newer state arrives (built once per state, when asked for).
        """
        msg = self._newest.get(robot)
        if msg is None:
            return None
        view = self._views.get(robot)
        if view is None or view.tick != msg.tick:
            view = self._views[robot] = JointStateView.from_msg(msg)
        return view

    def want(self, robots: Sequence[str]) -> None:
        """Subscribe to (or expect an :meth:`offer` of) the robots not yet wanted."""
        for robot in robots:
            if robot in self._subs:
                continue
            actual = copy_robot(robot, self._host_robot)
            if actual in self._local_robots:
                self._subs[robot] = None
                self._offered[actual] = robot
            else:
                self._subs[robot] = self._bus.subscriber(
                    self._keys.joint_states(actual), JointState, mode="ring", depth=QUEUE_DEPTH
                )
            self._ahead[robot] = []
            self.received[robot] = 0

    def offer(self, msg: JointState) -> None:
        """A state handed over by the owner (its robot in ``local_robots``); others are ignored."""
        robot = self._offered.get(msg.robot)
        if robot is not None:
            self._ahead[robot].append(msg)

    def advance(self, tick: int) -> None:
        """Take what arrived; the newest state becomes that of a tick before ``tick``."""
        for robot, sub in self._subs.items():
            waiting = self._ahead[robot]
            if sub is not None:
                waiting.extend(r.message for r in sub.drain())
            if not waiting:
                continue
            newest: JointState | None = None
            ahead = []
            for msg in waiting:
                if msg.tick < tick:
                    if newest is None or msg.tick >= newest.tick:
                        newest = msg
                else:
                    ahead.append(msg)
            self._ahead[robot] = ahead
            if newest is not None:
                old = self._newest.get(robot)
                if old is None or newest.tick != old.tick:
                    self._newest[robot] = newest
                    self.received[robot] += 1

    def reset(self) -> None:
        """Forget every state (the simulator's tick went back: a reset)."""
        self._newest.clear()
        self._views.clear()
        for robot, sub in self._subs.items():
            if sub is not None:
                sub.drain()
            self._ahead[robot] = []

    def close(self) -> None:
        """Undeclare the subscribers."""
        for sub in self._subs.values():
            if sub is not None:
                sub.close()
        self._subs.clear()
        self._offered.clear()


__all__ = ["QUEUE_DEPTH", "AuxiliaryStates", "copy_robot"]
