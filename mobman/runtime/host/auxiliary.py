"""Joint states of other robots for the controllers of a host (``Controller.auxiliary_robots``).

The base's gain-scheduled controllers read the arm's joint positions (``wam``) on the ``twil`` host.

One ring subscriber per robot on ``<prefix>/<robot>/joint_states``, drained at every tick of the
host. Before the update of tick k a controller gets the newest state of a tick **before k**: the
simulator publishes every robot's state of tick k−1 before the host's robot's state of tick k
(in the same order on one link, isolated; flushed at the end of tick k−1 when colocated, where
the states of tick k are handed over before they are flushed), so that state has arrived in
either placement, and a lockstep run stays deterministic, while one of tick k may or may not have.

Copies of a world (``--copies``): a host of ``twil_2`` reads ``wam_2`` for ``wam``.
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
    """

    def __init__(self, bus: Bus, keys: Keys, host_robot: str) -> None:
        self._bus = bus
        self._keys = keys
        self._host_robot = host_robot
        self._subs: dict[str, Subscriber[JointState]] = {}
        #: States of the current tick or later, by declared robot name (they wait for their tick).
        self._ahead: dict[str, list[JointState]] = {}
        #: The newest state of a tick before the current one, by declared robot name.
        self.latest: dict[str, JointStateView] = {}
        #: How many states each robot delivered to :attr:`latest`.
        self.received: dict[str, int] = {}

    @property
    def robots(self) -> tuple[str, ...]:
        """The robots subscribed to (declared names)."""
        return tuple(self._subs)

    def want(self, robots: Sequence[str]) -> None:
        """Subscribe to the robots not yet subscribed to."""
        for robot in robots:
            if robot not in self._subs:
                key = self._keys.joint_states(copy_robot(robot, self._host_robot))
                self._subs[robot] = self._bus.subscriber(
                    key, JointState, mode="ring", depth=QUEUE_DEPTH
                )
                self._ahead[robot] = []
                self.received[robot] = 0

    def advance(self, tick: int) -> None:
        """Take what arrived; :attr:`latest` becomes the newest state of a tick before ``tick``."""
        for robot, sub in self._subs.items():
            waiting = self._ahead[robot]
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
                old = self.latest.get(robot)
                if old is None or newest.tick != old.tick:
                    self.latest[robot] = JointStateView.from_msg(newest)
                    self.received[robot] += 1

    def reset(self) -> None:
        """Forget every state (the simulator's tick went back: a reset)."""
        self.latest.clear()
        for robot, sub in self._subs.items():
            sub.drain()
            self._ahead[robot] = []

    def close(self) -> None:
        """Undeclare the subscribers."""
        for sub in self._subs.values():
            sub.close()
        self._subs.clear()


__all__ = ["QUEUE_DEPTH", "AuxiliaryStates", "copy_robot"]
