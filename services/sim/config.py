"""Configuration of the simulator service (section ``[sim]`` of a stack file, env ``MOBMAN_SIM_*``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from mobman.bus.config import BusConfig
from mobman.description import load_robot_file
from mobman.errors import ConfigError
from mobman.runtime.config import load_config
from services.sim.backend import check_backend_name

ENV_PREFIX = "MOBMAN_SIM_"
SECTION = "sim"
#: Most copies of the world in one simulation.
MAX_COPIES = 64


@dataclass(frozen=True)
class ContactParams:
    """Contact parameters of the floor and the body's links.

    ``[sim.contacts]``, applied by :func:`services.sim.world.configure_contacts`.

    Bullet combines the coefficients of two touching bodies by **multiplying** them (measured:
    a box sliding on the plane decelerates at 0.27 g with PyBullet's defaults 0.5 × 0.5, at 1.03 g
    with 1 × 1), so the effective wheel/floor coefficient is ``floor_lateral_friction ×
    wheel_lateral_friction``. PyBullet's defaults (0.5 on every body) give an effective 0.25:
    far below rubber on a floor, and the drive wheels slip under the accelerations the
    controllers ask for.

    Attributes:
        floor_lateral_friction: Coulomb coefficient of the floor plane.
        wheel_lateral_friction: Coulomb coefficient of the two drive wheels (rubber tyres:
            1.0 × 1.0 = 1.0 on the floor, the upper end of rubber on dry concrete, 0.6–1.0).
        castor_lateral_friction: Coulomb coefficient of the castor wheel (its swivel joint stays
            free: zero damping and friction from the URDF).
        body_lateral_friction: Every other link (chassis, battery, CPU, arm): PyBullet's default.
        rolling_friction: Rolling-resistance coefficient of every link (torque = coefficient ×
            normal force, opposing rolling); 0: the thesis's models have none.
        spinning_friction: Torsional friction about the contact normal of every link; 0: the
            castor turns on its contact point freely, the drive wheels pivot freely in a turn.
        restitution: Coefficient of restitution of every link and the floor (0: no bounce).
        contact_stiffness_n_m, contact_damping_n_s_m: Soft contact of every link (both > 0
            enables it); 0, 0 (default): Bullet's rigid contact with its error reduction.
        cone_friction: Bullet's implicit friction cone (PyBullet's default) instead of its
            pyramid of two friction directions (False, the default here). The cone lets a
            contact creep with (almost) no friction force (bullet3 issue #1473): measured on
            the Twil under torque control at a few mm/s, a drive wheel's contact point slid at
            ≈ 1 mm/s under 0.01 N of friction (μN ≈ 50 N), so the base yawed ≈ 0.2°/s that its
            wheels (and its odometry) never saw — 3.0° of heading by the end of a 2.8 m
            backstepping goal. With the pyramid the same run drifts 0.2° and the controller's
            path is unchanged (goals of ``mobman scenario backstepping_set``).
    """

    floor_lateral_friction: float = 1.0
    wheel_lateral_friction: float = 1.0
    castor_lateral_friction: float = 1.0
    body_lateral_friction: float = 0.5
    rolling_friction: float = 0.0
    spinning_friction: float = 0.0
    restitution: float = 0.0
    contact_stiffness_n_m: float = 0.0
    contact_damping_n_s_m: float = 0.0
    cone_friction: bool = False

    def __post_init__(self) -> None:
        for name in (
            "floor_lateral_friction",
            "wheel_lateral_friction",
            "castor_lateral_friction",
            "body_lateral_friction",
            "rolling_friction",
            "spinning_friction",
            "restitution",
            "contact_stiffness_n_m",
            "contact_damping_n_s_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"contacts.{name}", "a finite number >= 0", value)
        if self.restitution > 1.0:
            raise ConfigError("contacts.restitution", "a number in [0, 1]", self.restitution)
        if (self.contact_stiffness_n_m > 0.0) != (self.contact_damping_n_s_m > 0.0):
            raise ConfigError(
                "contacts.contact_stiffness_n_m",
                "both contact_stiffness_n_m and contact_damping_n_s_m > 0 (soft contact) or both 0 (rigid)",
                (self.contact_stiffness_n_m, self.contact_damping_n_s_m),
            )


@dataclass(frozen=True)
class PayloadParams:
    """A payload at the WAM's tool that only the simulator knows.

    ``[sim.payload]``, ``--payload-kg``/``--payload-com``; :mod:`mobman.models.payload`.

    A point mass written into the URDF's massless ``wam_tool`` link (its inertial), so PyBullet
    lumps it into ``wam_link_7`` as it lumps any fixed link.

    Attributes:
        mass_kg: Mass [kg] (0: no payload).
        com_in_tool_m: Its centre of mass in the tool frame ``wam_tool`` (DH frame 7: joint 7's
            frame moved d7 = 0.06 m along its z axis, same axes) [m].
    """

    mass_kg: float = 0.0
    com_in_tool_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass_kg) and self.mass_kg >= 0.0):
            raise ConfigError("payload.mass_kg", "a finite mass >= 0 kg", self.mass_kg)
        if len(self.com_in_tool_m) != 3 or not all(math.isfinite(v) for v in self.com_in_tool_m):
            raise ConfigError(
                "payload.com_in_tool_m", "three finite numbers [m]", self.com_in_tool_m
            )


@dataclass(frozen=True)
class SimConfig:
    """What the simulator simulates and how it paces itself.

    Attributes:
        world: The robot file simulated: a packaged robot's name (``twil``, ``wam``, ``twil_wam``)
            or the path of a robot file (:mod:`mobman.description.robot_file`).
        backend: The hardware under the tick protocol (:mod:`services.sim.backend`):
            ``pybullet`` (the PyBullet world, default), ``model`` (the project's own models
            integrated at ``physics_dt_s``: :mod:`services.sim.model_backend`) or the name of an
            installed ``mobman.backends`` entry point (a driver; checked at load time against
            :func:`services.sim.backend.available_backends`). ``--backend``, ``[sim] backend``,
            ``MOBMAN_SIM_BACKEND`` (which the scenarios' simulators inherit).
        mode: ``lockstep`` (wait for every owner's command of tick k, up to a deadline, then
            step: deterministic, as fast as possible) or ``realtime`` (wall-clock period; late
            commands are misses).
        physics_dt_s: Physics step [s].
        control_period_ticks: Physics steps per control tick (control period =
            control_period_ticks · physics_dt_s).
        lockstep_deadline_s: Lockstep: wall-clock limit [s] to wait for the commands of a tick.
        republish_s: Lockstep: while waiting, send the tick's JointState again every this many
            seconds (a controller that subscribed late still gets it; 0 = never).
        watchdog_ticks: Consecutive missed control ticks after which an owner's watchdog trips.
        max_command_age_ticks: Realtime: an owner whose command for tick k is late gets its
            newest command again if that is at most this many ticks old (a drive holding its
            last setpoint), then the safe command; below ``watchdog_ticks``; 0 = never hold.
            Lockstep never holds (it waits for the fresh command).
        gui: Open the PyBullet GUI.
        start_paused: Start paused at tick 0 (resume, or step, through the control queries).
        max_ticks: Stop after this many control ticks (0 = run until stopped).
        publish_every_ticks: Publish the clock and ground truth every this many ticks.
        claims: Initial claim table, ``<joint>/effort`` → controller.
        initial_joint_positions: Joint name → initial position [rad] (others 0).
        initial_base_pose: (x [m], y [m], θ [rad]) of the base's axle-centre frame.
        contacts: Friction, restitution and stiffness of the floor and the links
            (:class:`ContactParams`).
        copies: Copies of the world's body in one simulation (N robots, e.g. for scaling). Copy
            k ≥ 2 has robots ``<robot>_k`` (``twil_2``) publishing on their own keys, with
            interfaces ``<robot>_k/<joint>/effort`` (:mod:`services.sim.world`).
        copy_spacing_m: Distance [m] between consecutive copies along +y.
        payload: A payload at the WAM's tool (:class:`PayloadParams`; worlds with the WAM only).
        publish_base_state: Also publish each free base's 6-DOF ground truth (``BaseState`` on
            ``<robot>/base_state``, every ``publish_every_ticks``) beside its planar ``BasePose``;
            off by default (one more message per tick and base). The payload identifier on a
            moving base pairs every joint state with the base state of its tick, so it needs
            ``publish_every_ticks`` 1 (with N > 1 it flags N − 1 of N states ``unpaired``).
        bus: How to join the Zenoh network.
    """

    world: str = "twil_wam"
    backend: str = "pybullet"
    mode: Literal["lockstep", "realtime"] = "lockstep"
    physics_dt_s: float = 0.001
    control_period_ticks: int = 1
    lockstep_deadline_s: float = 0.5
    republish_s: float = 0.05
    watchdog_ticks: int = 10
    max_command_age_ticks: int = 3
    gui: bool = False
    start_paused: bool = False
    max_ticks: int = 0
    publish_every_ticks: int = 1
    claims: dict[str, str] = field(default_factory=dict)
    initial_joint_positions: dict[str, float] = field(default_factory=dict)
    initial_base_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    contacts: ContactParams = field(default_factory=ContactParams)
    copies: int = 1
    copy_spacing_m: float = 2.0
    payload: PayloadParams = field(default_factory=PayloadParams)
    publish_base_state: bool = False
    bus: BusConfig = field(default_factory=BusConfig)

    def __post_init__(self) -> None:
        check_backend_name(self.backend)
        if not 1e-5 <= self.physics_dt_s <= 0.1:
            raise ConfigError("physics_dt_s", "a step in [1e-5, 0.1] s", self.physics_dt_s)
        if self.control_period_ticks < 1:
            raise ConfigError("control_period_ticks", "an integer >= 1", self.control_period_ticks)
        if self.lockstep_deadline_s <= 0:
            raise ConfigError(
                "lockstep_deadline_s", "a positive number of seconds", self.lockstep_deadline_s
            )
        if self.republish_s < 0:
            raise ConfigError("republish_s", "a number of seconds >= 0", self.republish_s)
        if self.watchdog_ticks < 1:
            raise ConfigError("watchdog_ticks", "an integer >= 1", self.watchdog_ticks)
        if not 0 <= self.max_command_age_ticks < self.watchdog_ticks:
            raise ConfigError(
                "max_command_age_ticks",
                f"an integer in [0, watchdog_ticks = {self.watchdog_ticks})",
                self.max_command_age_ticks,
            )
        if self.max_ticks < 0:
            raise ConfigError("max_ticks", "an integer >= 0", self.max_ticks)
        if self.publish_every_ticks < 1:
            raise ConfigError("publish_every_ticks", "an integer >= 1", self.publish_every_ticks)
        if not 1 <= self.copies <= MAX_COPIES:
            raise ConfigError("copies", f"an integer in [1, {MAX_COPIES}]", self.copies)
        if not (math.isfinite(self.copy_spacing_m) and self.copy_spacing_m >= 1.0):
            raise ConfigError(
                "copy_spacing_m",
                "a distance >= 1 m (the robots must not touch)",
                self.copy_spacing_m,
            )
        robot = load_robot_file(self.world, key="world")
        if self.payload.mass_kg > 0.0 and not robot.arms:
            raise ConfigError(
                "payload.mass_kg",
                f"0 on the robot {robot.name} (it has no arm)",
                self.payload.mass_kg,
            )

    @property
    def period_s(self) -> float:
        """Control period [s]."""
        return self.physics_dt_s * self.control_period_ticks

    @property
    def period_ns(self) -> int:
        """Control period [ns]."""
        return int(round(self.period_s * 1e9))


def load_sim_config(
    path: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
    environ: dict[str, str] | None = None,
) -> SimConfig:
    """Defaults → ``[sim]`` section of ``path`` → ``MOBMAN_SIM_*`` → ``overrides`` (dotted keys).

    Raises:
        ConfigError: A bad key or value, naming it.
    """
    return load_config(
        SimConfig,
        path,
        section=SECTION,
        env_prefix=ENV_PREFIX,
        overrides=overrides,
        environ=environ,
    )


__all__ = [
    "SimConfig",
    "ContactParams",
    "PayloadParams",
    "load_sim_config",
    "ENV_PREFIX",
    "SECTION",
]
