"""Messages of the simulator's control queries (``<prefix>/sim/<verb>``).

The data plane of the simulator uses the shared types of :mod:`mobman.msgs.types` (JointState,
JointEffortCommand, Clock, BasePose, ActivityEvent, ListHardwareInterfacesReply); the types here
are the requests and replies that only ``services/sim`` answers:

| verb | request | reply |
|---|---|---|
| ``pause``, ``resume``, ``reset`` | Empty | SimControlReply |
| ``step`` | StepRequest | SimControlReply (after the ticks ran) |
| ``set_initial_state`` | SetInitialStateRequest | SimControlReply |
| ``list_interfaces`` | Empty | ListHardwareInterfacesReply |
| ``set_claims`` | SetClaimsRequest | ClaimsReply (after the table is installed) |
| ``get_claims`` | Empty | ClaimsReply |
| ``stats`` | Empty | SimStats |
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from mobman.msgs.base import MAX_ARRAY_LEN, Message, check_finite
from mobman.msgs.types import Name, Text, Tick

Count = Annotated[int, msgspec.Meta(ge=0)]
Claims = Annotated[dict[Name, Name], msgspec.Meta(max_length=MAX_ARRAY_LEN)]


class SetClaimsRequest(Message, frozen=True):
    """Install a new claim table (command interface → owning controller) at a tick boundary.

    The whole table is replaced atomically: interfaces left out become unowned (safe command).

    Attributes:
        claims: ``<joint>/effort`` → controller name.
        at_tick: First tick the table applies to; -1 (or a tick already passed) = the next
            tick boundary.
    """

    claims: Claims
    at_tick: Tick = -1


class ClaimsReply(Message, frozen=True):
    """The claim table in force and the tick from which it applies.

    Attributes:
        claims: ``<joint>/effort`` → controller name.
        effective_tick: First tick whose commands are taken from these owners.
    """

    claims: Claims
    effective_tick: Tick


class StepRequest(Message, frozen=True):
    """Advance a paused simulator by ``ticks`` control ticks, then pause again.

    Attributes:
        ticks: Number of control ticks (each ``control_period_ticks`` physics steps).
    """

    ticks: Annotated[int, msgspec.Meta(ge=1, le=10_000_000)] = 1


class PlanarPose(Message, frozen=True):
    """A planar pose of a mobile base's axle-centre frame in the world.

    Attributes:
        x_m, y_m: Position [m].
        theta_rad: Heading [rad].
    """

    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0

    def __post_init__(self) -> None:
        check_finite("pose", (self.x_m, self.y_m, self.theta_rad))


class SetInitialStateRequest(Message, frozen=True):
    """Set the state the simulator starts from (and returns to on ``reset``).

    Applied at once, at the next tick boundary, with zero velocities.

    Attributes:
        joint_positions: Joint name → position [rad]; joints left out keep the configured
            initial position.
        base_pose: Pose of the mobile base (ignored for a fixed-base world); None = keep it.
    """

    joint_positions: Annotated[dict[Name, float], msgspec.Meta(max_length=MAX_ARRAY_LEN)] = {}
    base_pose: PlanarPose | None = None

    def __post_init__(self) -> None:
        check_finite("joint_positions", self.joint_positions.values())


class SimControlReply(Message, frozen=True):
    """Outcome of a control query.

    Attributes:
        ok: Whether the request took effect.
        message: Human-readable outcome.
        tick: The next tick to be published (the boundary the simulator stands at).
        stamp_ns: Simulation time of that tick [ns].
        paused: Whether the simulator is paused now.
    """

    ok: bool
    message: Text
    tick: Tick
    stamp_ns: Annotated[int, msgspec.Meta(ge=0)] = 0
    paused: bool = False


class SimStats(Message, frozen=True):
    """Counters of the simulator since start.

    Attributes:
        world: World simulated (``twil``, ``wam``, ``twil_wam``).
        mode: Pacing mode (``lockstep`` or ``realtime``).
        tick: Next tick to be published.
        stamp_ns: Simulation time [ns].
        paused: Whether it is paused.
        ticks: Control ticks stepped.
        physics_steps: Physics steps taken.
        wall_s: Wall-clock time spent running (not paused) [s].
        real_time_factor: Simulated time / wall-clock running time.
        misses: Owner-ticks on which an owner's command was missing (safe command applied).
        misses_by_controller: The same per controller.
        late_commands: Commands whose tick was not the current one (late or stale).
        rejected_commands: Command entries refused (sender does not own the interface, unknown
            joint, or controller name not matching the key).
        malformed: Payloads the bus rejected on the effort-command keys.
        watchdog_trips: Times an owner's watchdog tripped.
        tripped: Controllers whose watchdog is tripped now.
        republished: JointStates sent again while waiting in lockstep.
        fresh_by_controller: Owner-ticks given the owner's command of that tick.
        stale_by_controller: Owner-ticks given the owner's newest earlier command (realtime,
            at most ``max_command_age_ticks`` old: the stale-command policy).
        safe_by_controller: Owner-ticks given the safe command (no command young enough, or
            the watchdog tripped).
        host_faults: Exceptions raised by colocated controller hosts while stepping (the
            owner then misses the tick; the simulator goes on).
        overruns: Realtime ticks that ended after their period (the loop's own work, not an
            owner's lateness: the simulator stops waiting for commands in time to step).
    """

    world: Name
    mode: Literal["lockstep", "realtime"]
    tick: Tick
    stamp_ns: Annotated[int, msgspec.Meta(ge=0)]
    paused: bool
    ticks: Count
    physics_steps: Count
    wall_s: float
    real_time_factor: float
    misses: Count
    misses_by_controller: dict[Name, Count] = {}
    late_commands: Count = 0
    rejected_commands: Count = 0
    malformed: Count = 0
    watchdog_trips: Count = 0
    tripped: tuple[Name, ...] = ()
    republished: Count = 0
    fresh_by_controller: dict[Name, Count] = {}
    stale_by_controller: dict[Name, Count] = {}
    safe_by_controller: dict[Name, Count] = {}
    host_faults: Count = 0
    overruns: Count = 0


__all__ = [
    "SetClaimsRequest",
    "ClaimsReply",
    "StepRequest",
    "PlanarPose",
    "SetInitialStateRequest",
    "SimControlReply",
    "SimStats",
]
