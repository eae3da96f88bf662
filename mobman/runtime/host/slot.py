"""One controller on a host.

The controller, its bus endpoints, its pending reference, its last command and its update-time
statistics.
"""

from __future__ import annotations

import collections
from typing import Any

import numpy as np

from mobman.bus import Publisher, Subscriber
from mobman.control import Controller
from mobman.msgs import ControllerStatus, ControllerTiming, JointEffortCommand


class ControllerSlot:
    """A controller on a host with its bus endpoints, reference, last command and timing."""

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
        #: (goal_reached, accepted, rejected references) of the last status published
        self.last_goal: tuple[bool, int, int] = (False, 0, 0)
        #: The auxiliary robots' states last handed to the controller (by robot), and how many
        #: of them it failed to take (``Controller.accept_auxiliary_state`` raised).
        self.auxiliary_seen: dict[str, Any] = {}
        self.auxiliary_failures = 0
        self.durations_ns: collections.deque[int] = collections.deque(maxlen=timing_window)
        self.max_ns = 0
        self.overruns = 0
        self.ticks = 0
        self.updates = 0
        self.failed = 0

    @property
    def name(self) -> str:
        """The controller's name."""
        return self.controller.name

    def reset_timing(self) -> None:
        """Zero the update-duration statistics and the tick counters."""
        self.durations_ns.clear()
        self.max_ns = self.overruns = self.ticks = self.updates = self.failed = 0

    def close(self) -> None:
        """Undeclare the command and status publishers and the reference subscriber."""
        for endpoint in (self.cmd_pub, self.status_pub, self.ref_sub):
            if endpoint is not None:
                endpoint.close()
        self.cmd_pub = self.status_pub = self.ref_sub = None

    def timing(self, period_s: float) -> ControllerTiming:
        """Update-time statistics (``period_s``: the simulator's control period [s])."""
        if self.durations_ns:
            arr = np.fromiter(self.durations_ns, dtype=np.float64, count=len(self.durations_ns))
            p50, p99 = np.percentile(arr, (50.0, 99.0)) / 1000.0
        else:
            p50 = p99 = 0.0
        return ControllerTiming(
            name=self.name,
            ticks=self.ticks,
            updates=self.updates,
            rate_divisor=self.divisor,
            period_s=self.divisor * period_s,
            p50_us=float(p50),
            p99_us=float(p99),
            max_us=self.max_ns / 1000.0,
            overruns=self.overruns,
            failed_updates=self.failed,
            window=len(self.durations_ns),
        )


__all__ = ["ControllerSlot"]
