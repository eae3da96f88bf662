"""The message types of the stack. ``schemas/<Type>.json`` is generated from these.

Units are SI and part of each field's name or docstring: positions in rad (revolute) or m,
velocities in rad/s or m/s, efforts in N·m, times in ns since the simulation's epoch (``stamp_ns``).
``tick`` is the simulator's control tick the data belongs to (or answers).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from mobman.msgs.base import (
    MAX_ARRAY_LEN,
    MAX_STRING_LEN,
    Message,
    check_finite,
    check_finite_scalar,
    check_parallel,
    check_unique,
)

Name = Annotated[str, msgspec.Meta(min_length=1, max_length=256)]
Text = Annotated[str, msgspec.Meta(max_length=MAX_STRING_LEN)]
Names = Annotated[tuple[Name, ...], msgspec.Meta(max_length=MAX_ARRAY_LEN)]
Floats = Annotated[tuple[float, ...], msgspec.Meta(max_length=MAX_ARRAY_LEN)]
Tick = Annotated[int, msgspec.Meta(ge=-1, le=2**62)]
StampNs = Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)]
#: A parameter value: a scalar, or a list of numbers and/or strings (gains per joint, joint names).
ParamValue = (
    float
    | int
    | bool
    | str
    | Annotated[tuple[float | str, ...], msgspec.Meta(max_length=MAX_ARRAY_LEN)]
)

LifecycleState = Literal["unconfigured", "inactive", "active", "finalized", "dead"]
Strictness = Literal["STRICT", "BEST_EFFORT"]


# --------------------------------------------------------------------------- data plane


class JointState(Message, frozen=True):
    """State of one robot's joints at a tick (parallel arrays, one entry per joint).

    Attributes:
        robot: Robot name (``twil``, ``wam``).
        tick: Simulator tick k this state belongs to.
        stamp_ns: Simulation time of the state [ns].
        names: Joint names.
        position: Joint positions [rad or m].
        velocity: Joint velocities [rad/s or m/s].
        effort: Measured joint efforts [N·m or N].
    """

    robot: Name
    tick: Tick
    stamp_ns: StampNs
    names: Names
    position: Floats
    velocity: Floats
    effort: Floats

    def __post_init__(self) -> None:
        check_unique("names", self.names)
        n = len(self.names)
        if len(self.position) != n or len(self.velocity) != n or len(self.effort) != n:
            raise ValueError(
                f"position/velocity/effort have {len(self.position)}/{len(self.velocity)}/"
                f"{len(self.effort)} elements for {n} names"
            )
        check_finite("position", self.position)
        check_finite("velocity", self.velocity)
        check_finite("effort", self.effort)


class JointEffortCommand(Message, frozen=True):
    """Efforts one controller commands for the joints it claims, answering a tick.

    Attributes:
        controller: Name of the commanding controller (the claim-table owner).
        tick: The JointState tick this command answers.
        names: Joint names (command interfaces are ``<joint>/effort``).
        effort: Commanded efforts [N·m].
        stamp_ns: Simulation time of the state answered [ns].
    """

    controller: Name
    tick: Tick
    names: Names
    effort: Floats
    stamp_ns: StampNs = 0

    def __post_init__(self) -> None:
        check_unique("names", self.names)
        if len(self.effort) != len(self.names):
            raise ValueError(f"effort has {len(self.effort)} elements for {len(self.names)} names")
        check_finite("effort", self.effort)


class Clock(Message, frozen=True):
    """Simulation clock.

    Attributes:
        tick: Current control tick.
        stamp_ns: Simulation time [ns].
        period_ns: Control period [ns].
        paused: Whether the simulation is paused.
    """

    tick: Tick
    stamp_ns: StampNs
    period_ns: Annotated[int, msgspec.Meta(gt=0)] = 1_000_000
    paused: bool = False


class BasePose(Message, frozen=True):
    """Planar pose and velocity of a mobile base.

    Attributes:
        robot: Robot name.
        frame: Frame the pose is expressed in (``world`` for ground truth, ``odom`` for odometry).
        tick: Tick of the data.
        stamp_ns: Simulation time [ns].
        x_m, y_m: Position of the axle centre in ``frame`` [m].
        theta_rad: Heading (chassis x axis w.r.t. frame x axis) [rad].
        v_m_s: Forward velocity [m/s].
        omega_rad_s: Yaw rate [rad/s].
    """

    robot: Name
    frame: Name
    tick: Tick
    stamp_ns: StampNs
    x_m: float
    y_m: float
    theta_rad: float
    v_m_s: float = 0.0
    omega_rad_s: float = 0.0

    def __post_init__(self) -> None:
        check_finite("pose", (self.x_m, self.y_m, self.theta_rad, self.v_m_s, self.omega_rad_s))


Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]


class BaseState(Message, frozen=True):
    """Ground truth of a mobile base's whole rigid-body motion (6 DOF), as Gazebo's p3d plugin.

    :class:`BasePose` is the planar part; this one also carries the chassis's height, pitch and
    roll and their rates, which a base on wheels and a castor shows when the arm it carries swings
    (the payload identifier on ``twil_wam`` reads it, :mod:`mobman.ident.payload`). Published by
    the simulator only when ``publish_base_state`` is on (``mobman sim --set
    publish_base_state=true``).

    Attributes:
        robot: Robot name.
        frame: Frame of every field (``world``).
        tick: Tick of the data.
        stamp_ns: Simulation time [ns].
        position_m: Origin of the root link frame (Twil: ``twil_base_link``, the axle centre) in
            ``frame`` [m].
        orientation_xyzw: Rotation of the root link frame to ``frame``, unit quaternion (x, y, z, w).
        linear_velocity_m_s: Velocity of that origin in ``frame`` [m/s].
        angular_velocity_rad_s: Angular velocity of the root link in ``frame`` [rad/s].
    """

    robot: Name
    frame: Name
    tick: Tick
    stamp_ns: StampNs
    position_m: Vector3
    orientation_xyzw: Quaternion
    linear_velocity_m_s: Vector3
    angular_velocity_rad_s: Vector3

    def __post_init__(self) -> None:
        check_finite(
            "base state",
            (
                *self.position_m,
                *self.orientation_xyzw,
                *self.linear_velocity_m_s,
                *self.angular_velocity_rad_s,
            ),
        )
        norm = sum(v * v for v in self.orientation_xyzw)
        if not 0.98 <= norm <= 1.02:
            raise ValueError(f"orientation_xyzw has squared norm {norm}, not a unit quaternion")


class BaseGoal(Message, frozen=True):
    """Goal pose for the base's pose controller (thesis 3.2.2, x_r).

    Attributes:
        x_m, y_m: Goal position in ``frame`` [m].
        theta_rad: Goal heading [rad].
        frame: Frame of the goal (``odom`` by default).
    """

    x_m: float
    y_m: float
    theta_rad: float
    frame: Name = "odom"

    def __post_init__(self) -> None:
        check_finite("goal", (self.x_m, self.y_m, self.theta_rad))


class BaseAcceleration(Message, frozen=True):
    """Acceleration reference of the linearized base, u̇ = v (thesis 195).

    Attributes:
        v_dot_m_s2: Linear acceleration [m/s²].
        omega_dot_rad_s2: Angular acceleration [rad/s²].
    """

    v_dot_m_s2: float
    omega_dot_rad_s2: float

    def __post_init__(self) -> None:
        check_finite("acceleration", (self.v_dot_m_s2, self.omega_dot_rad_s2))


class EffortReference(Message, frozen=True):
    """Effort reference of a forwarding controller (held until its timeout).

    Attributes:
        names: Joint names.
        effort: Efforts [N·m].
    """

    names: Names
    effort: Floats

    def __post_init__(self) -> None:
        check_unique("names", self.names)
        if len(self.effort) != len(self.names):
            raise ValueError(f"effort has {len(self.effort)} elements for {len(self.names)} names")
        check_finite("effort", self.effort)


class JointTarget(Message, frozen=True):
    """Joint-space reference (q, q̇, q̈) for the arm.

    Attributes:
        names: Joint names; empty means the controller's joints in order.
        position: Target positions [rad].
        velocity: Target velocities [rad/s] (empty = zero).
        acceleration: Target accelerations [rad/s²] (empty = zero).
    """

    position: Floats
    velocity: Floats = ()
    acceleration: Floats = ()
    names: Names = ()

    def __post_init__(self) -> None:
        n = len(self.position)
        check_parallel(
            "position", n, velocity=self.velocity, acceleration=self.acceleration, names=self.names
        )
        check_unique("names", self.names)
        check_finite("position", self.position)
        check_finite("velocity", self.velocity)
        check_finite("acceleration", self.acceleration)


class CartesianTarget(Message, frozen=True):
    """Cartesian tool goal for the arm.

    In the WAM's shoulder frame (DH frame 0); for other arms in their URDF's root frame (the
    world for a fixed-base arm).

    Attributes:
        position_m: Tool position (x, y, z) [m].
        quaternion_xyzw: Tool orientation as a unit quaternion (x, y, z, w).
        arm_angle_rad: Redundancy parameter φ of the WAM's IK; omitted = keep the current one.
        duration_s: Requested duration of the motion [s]; 0 = as fast as the limits allow.
    """

    position_m: Annotated[tuple[float, ...], msgspec.Meta(min_length=3, max_length=3)]
    quaternion_xyzw: Annotated[tuple[float, ...], msgspec.Meta(min_length=4, max_length=4)]
    arm_angle_rad: float | None = None
    duration_s: Annotated[float, msgspec.Meta(ge=0.0)] = 0.0

    def __post_init__(self) -> None:
        check_finite("position_m", self.position_m)
        check_finite("quaternion_xyzw", self.quaternion_xyzw)
        if self.arm_angle_rad is not None:
            check_finite_scalar("arm_angle_rad", self.arm_angle_rad)
        if abs(sum(v * v for v in self.quaternion_xyzw) - 1.0) > 1e-3:
            raise ValueError("quaternion_xyzw is not a unit quaternion")


class ControllerStatus(Message, frozen=True):
    """Controller internals at a tick (e, ψ, α, η, u for the base; tracking errors for the arm).

    Attributes:
        controller: Controller name.
        tick: Tick of the update.
        stamp_ns: Simulation time [ns].
        ok: False when the last update failed and the safe command was sent.
        error: Why the last update failed (empty when ok).
        names: Names of the values.
        values: Values (units in the controller type's documentation).
        goal_reached: The controller's goal is reached: its errors are within the tolerances of
            its parameters and the robot has settled, held for its ``settle_time_s`` (see
            ``mobman.control.goal``); False for controllers without a goal and when not ok.
        accepted_references: References (goals) the controller has taken since it was created:
            a client that sent one knows it was taken when this count passes the one it saw
            before sending (and that ``goal_reached`` is about its goal from then on).
        rejected_references: References it has refused (wrong type or joints, unreachable …).
        reference_error: Why the last one was refused (empty when the last one was taken).
    """

    controller: Name
    tick: Tick
    stamp_ns: StampNs
    ok: bool = True
    error: Text = ""
    names: Names = ()
    values: Floats = ()
    goal_reached: bool = False
    accepted_references: Annotated[int, msgspec.Meta(ge=0)] = 0
    rejected_references: Annotated[int, msgspec.Meta(ge=0)] = 0
    reference_error: Text = ""

    def __post_init__(self) -> None:
        if len(self.values) != len(self.names):
            raise ValueError(f"values has {len(self.values)} elements for {len(self.names)} names")
        check_finite("values", self.values)


class ParameterEstimate(Message, frozen=True):
    """On-line parameter estimate with its uncertainty (thesis 3.2.5).

    Attributes:
        robot: Robot the parameters describe.
        tick: Last tick used.
        stamp_ns: Simulation time [ns].
        names: Parameter names (``K5``…``K8``).
        values: Estimates (units of the model, see mobman.models.twil).
        covariance: Diagonal of the estimate covariance.
        samples: Samples that updated the estimate.
        rejected: Samples refused by the guards (NaN, stale, unexciting).
        converged: Whether covariance and estimates satisfy the convergence test.
        flags: Guard flags raised since the last estimate (``nan``, ``stale``, ``unexciting``).
    """

    robot: Name
    tick: Tick
    stamp_ns: StampNs
    names: Names
    values: Floats
    covariance: Floats
    samples: Annotated[int, msgspec.Meta(ge=0)] = 0
    rejected: Annotated[int, msgspec.Meta(ge=0)] = 0
    converged: bool = False
    flags: Names = ()

    def __post_init__(self) -> None:
        n = len(self.names)
        if len(self.values) != n or len(self.covariance) != n:
            raise ValueError("values and covariance must have one entry per name")
        check_finite("values", self.values)
        check_finite("covariance", self.covariance)


# --------------------------------------------------------------------------- control plane


class ControllerState(Message, frozen=True):
    """What the controller manager knows of one controller (ros2_control's ControllerState).

    Attributes:
        name: Controller name.
        type: Controller type (``nonsmooth_backstepping``, ``computed_torque`` …).
        host: Controller host that runs it.
        state: Lifecycle state.
        claimed_interfaces: Command interfaces it owns now (``<joint>/effort``).
        required_command_interfaces: Command interfaces it needs when active.
        required_state_interfaces: State interfaces it reads (``<joint>/position`` …).
        update_rate_hz: Its update rate [Hz] (divides the simulator's rate).
        robot: Robot whose joints it commands.
        fallback_controllers: Controllers to activate if it fails.
        last_error: Last update error (empty when fine).
    """

    name: Name
    type: Name
    host: Text
    state: LifecycleState
    claimed_interfaces: Names = ()
    required_command_interfaces: Names = ()
    required_state_interfaces: Names = ()
    update_rate_hz: Annotated[float, msgspec.Meta(ge=0.0, le=1e6)] = 0.0
    robot: Text = ""
    fallback_controllers: Names = ()
    last_error: Text = ""


class ControllerTypeInfo(Message, frozen=True):
    """A controller type a host can instantiate."""

    type: Name
    host: Name
    description: Text = ""


class HardwareInterface(Message, frozen=True):
    """A command or state interface of the simulated hardware.

    Attributes:
        name: ``<joint>/<kind>`` (kind: effort, position, velocity).
        robot: Robot it belongs to.
        kind: ``command`` or ``state``.
        owner: Controller owning it (command interfaces only; empty = unowned).
        limit: Effort limit [N·m] of a command interface (0 when not applicable).
    """

    name: Name
    robot: Name
    kind: Literal["command", "state"]
    owner: Text = ""
    limit: float = 0.0


class Empty(Message, frozen=True):
    """A request without arguments."""


class NameRequest(Message, frozen=True):
    """A request naming one controller (configure, cleanup, unload, get_state …)."""

    name: Name


class ConfigureRequest(NameRequest, frozen=True):
    """Configure a loaded controller (unconfigured → inactive)."""


class CleanupRequest(NameRequest, frozen=True):
    """Clean up an inactive controller (inactive → unconfigured)."""


class UnloadRequest(NameRequest, frozen=True):
    """Unload a controller (refused while it is active)."""


class LoadRequest(Message, frozen=True):
    """Load a controller: its type and host come from the configuration unless given.

    Attributes:
        name: Controller name.
        type: Controller type (empty = from config).
        host: Host to load it on (empty = from config, or any host offering the type).
        parameters: Parameters overriding the configuration.
        joints: Joints it commands (empty = from config or the type's default).
    """

    name: Name
    type: Text = ""
    host: Text = ""
    parameters: dict[Name, ParamValue] = {}
    joints: Names = ()


class SwitchRequest(Message, frozen=True):
    """Switch controllers as one transaction at a tick boundary.

    Attributes:
        activate: Controllers to activate.
        deactivate: Controllers to deactivate.
        strictness: STRICT (all or nothing) or BEST_EFFORT (the valid subset).
        timeout_s: Wall-clock limit [s] (0 = none).
        timeout_ticks: Simulation-time limit in ticks (0 = none); whichever expires first.
    """

    activate: Names = ()
    deactivate: Names = ()
    strictness: Strictness = "STRICT"
    timeout_s: Annotated[float, msgspec.Meta(ge=0.0, le=3600.0)] = 5.0
    timeout_ticks: Annotated[int, msgspec.Meta(ge=0)] = 0


class SetParametersRequest(Message, frozen=True):
    """Set parameters of a controller (applied at a tick boundary)."""

    name: Name
    parameters: dict[Name, ParamValue]


class ListControllersReply(Message, frozen=True):
    """Reply to list_controllers."""

    controllers: tuple[ControllerState, ...]


class ListControllerTypesReply(Message, frozen=True):
    """Reply to list_controller_types."""

    types: tuple[ControllerTypeInfo, ...]


class ListHardwareInterfacesReply(Message, frozen=True):
    """Reply to list_hardware_interfaces."""

    command_interfaces: tuple[HardwareInterface, ...]
    state_interfaces: tuple[HardwareInterface, ...]


class DroppedController(Message, frozen=True):
    """A controller a BEST_EFFORT switch left out, and why."""

    name: Name
    reason: Text


class SwitchReply(Message, frozen=True):
    """Outcome of a switch.

    Attributes:
        ok: Whether the switch took effect.
        message: Human-readable outcome.
        effective_tick: Tick from which the new claim table applies (-1 if none).
        activated: Controllers activated.
        deactivated: Controllers deactivated.
        dropped: Controllers left out (BEST_EFFORT) with the reason.
    """

    ok: bool
    message: Text
    effective_tick: Tick = -1
    activated: Names = ()
    deactivated: Names = ()
    dropped: tuple[DroppedController, ...] = ()


class LifecycleReply(Message, frozen=True):
    """Outcome of load/configure/cleanup/unload/set_parameters for one controller."""

    ok: bool
    message: Text
    controller: ControllerState | None = None


class ActivityEvent(Message, frozen=True):
    """Something changed: a controller's state, a claim table, a watchdog trip, a fault.

    Attributes:
        seq: Sequence number per source.
        source: Service that emitted it.
        kind: Event kind (``controller_state``, ``switch``, ``watchdog``, ``fallback`` …).
        message: Human-readable description.
        tick: Tick at which it happened (-1 if not tied to a tick).
        stamp_ns: Simulation time [ns] (0 if unknown).
        controllers: Controller states after the change, if any.
        details: Extra key/values.
    """

    seq: Annotated[int, msgspec.Meta(ge=0)]
    source: Name
    kind: Name
    message: Text
    tick: Tick = -1
    stamp_ns: StampNs = 0
    controllers: tuple[ControllerState, ...] = ()
    details: dict[Name, Text] = {}


class Counters(Message, frozen=True):
    """Named counters of a service (received, rejected, dropped …), the reply of ``stats`` queries.

    Attributes:
        source: Service that counts.
        names: Counter names.
        values: Counter values.
    """

    source: Name
    names: Names
    values: Annotated[tuple[int, ...], msgspec.Meta(max_length=MAX_ARRAY_LEN)]

    def __post_init__(self) -> None:
        if len(self.values) != len(self.names):
            raise ValueError(f"values has {len(self.values)} elements for {len(self.names)} names")

    def as_dict(self) -> dict[str, int]:
        """The counters as a mapping."""
        return dict(zip(self.names, self.values))


class Error(Message, frozen=True):
    """Error reply to a query.

    Attributes:
        code: Machine-readable code (``malformed``, ``unknown_controller``, ``conflict``, ``timeout`` …).
        message: What went wrong.
        hint: How to fix it.
        details: Extra key/values.
    """

    code: Name
    message: Text
    hint: Text = ""
    details: dict[Name, Text] = {}
