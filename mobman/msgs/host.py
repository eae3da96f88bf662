"""Messages of the controller hosts' lifecycle queries (``<prefix>/host/<host>/<verb>``).

A controller host (:mod:`mobman.runtime.host`, services ``twil_ctrl`` and ``wam_ctrl``) answers:

| verb | request | reply |
|---|---|---|
| ``load`` | LoadRequest | LifecycleReply (controller unconfigured) |
| ``configure`` | ConfigureRequest | LifecycleReply (inactive) |
| ``activate`` | ActivateRequest | LifecycleReply (active; applied at the next tick boundary) |
| ``deactivate`` | DeactivateRequest | LifecycleReply (inactive) |
| ``cleanup`` | CleanupRequest | LifecycleReply (unconfigured) |
| ``unload`` | UnloadRequest | LifecycleReply (``controller`` is the last state, finalized) |
| ``set_parameters`` | SetParametersRequest | LifecycleReply |
| ``get_state`` | NameRequest | ControllerReport |
| ``list`` | Empty | HostListReply (types, controllers with timing) |
| ``list_controllers`` | Empty | ListControllersReply |
| ``list_controller_types`` | Empty | ListControllerTypesReply |

A refused request (unknown controller or type, wrong lifecycle state, bad parameters, a name
already loaded) gets an :class:`mobman.msgs.Error` reply whose ``code`` is one of
``unknown_controller``, ``unknown_type``, ``exists``, ``invalid_state``, ``invalid_parameters``,
``wrong_robot``, ``no_state`` and whose message/hint list what exists.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from mobman.msgs.base import Message
from mobman.msgs.types import (
    ControllerState,
    ControllerTypeInfo,
    Floats,
    Name,
    NameRequest,
    Names,
    StampNs,
    Text,
    Tick,
)

Count = Annotated[int, msgspec.Meta(ge=0)]
Micros = Annotated[float, msgspec.Meta(ge=0.0)]


class ActivateRequest(NameRequest, frozen=True):
    """Activate a configured controller (inactive → active) at the next tick boundary.

    The controller latches the first joint state of that tick and answers it.
    """


class DeactivateRequest(NameRequest, frozen=True):
    """Deactivate an active controller (active → inactive) at the next tick boundary."""


class ControllerTiming(Message, frozen=True):
    """Update-time statistics of one controller on its host (wall clock).

    Attributes:
        name: Controller name.
        ticks: Ticks answered while active (a command published).
        updates: Updates computed (every ``rate_divisor``-th answered tick).
        rate_divisor: Simulator ticks per update (1 = every tick).
        period_s: The controller's period [s] (``rate_divisor`` · simulator period).
        p50_us, p99_us, max_us: Update duration percentiles over the last updates (at most
            ``window``) and the maximum since activation [µs].
        overruns: Updates that took longer than ``period_s``.
        failed_updates: Updates that failed (safe command sent).
        window: How many recent updates the percentiles cover.
    """

    name: Name
    ticks: Count = 0
    updates: Count = 0
    rate_divisor: Annotated[int, msgspec.Meta(ge=1)] = 1
    period_s: Annotated[float, msgspec.Meta(ge=0.0)] = 0.0
    p50_us: Micros = 0.0
    p99_us: Micros = 0.0
    max_us: Micros = 0.0
    overruns: Count = 0
    failed_updates: Count = 0
    window: Count = 0


class ControllerReport(Message, frozen=True):
    """Everything a host knows of one controller (reply to ``get_state``, entries of ``list``).

    Attributes:
        controller: Lifecycle state, claims, rate, fallbacks, last error.
        timing: Update-time statistics.
        active_since_tick: First tick it answered in its current activation (-1 if not active).
        last_tick: Last tick it answered (-1 if none).
        status_names, status_values: Its status values after the last update.
        rejected_references: References it refused (wrong type, joints, unreachable …).
        last_reference_error: Why the last one was refused (empty when fine).
        reference_type: Schema name of the reference it accepts (empty: none).
    """

    controller: ControllerState
    timing: ControllerTiming
    active_since_tick: Tick = -1
    last_tick: Tick = -1
    status_names: Names = ()
    status_values: Floats = ()
    rejected_references: Count = 0
    last_reference_error: Text = ""
    reference_type: Text = ""


class HostListReply(Message, frozen=True):
    """Reply to ``list``: what a host can run and what it runs.

    Attributes:
        host: Host name.
        robot: Robot whose joints its controllers command.
        tick: Last joint-state tick it received (-1 if none yet).
        stamp_ns: Simulation time of that tick [ns].
        types: Controller types it can instantiate.
        controllers: Its controllers (any lifecycle state but finalized).
    """

    host: Name
    robot: Name
    tick: Tick
    stamp_ns: StampNs
    types: tuple[ControllerTypeInfo, ...]
    controllers: tuple[ControllerReport, ...]


__all__ = [
    "ActivateRequest",
    "DeactivateRequest",
    "ControllerTiming",
    "ControllerReport",
    "HostListReply",
]
