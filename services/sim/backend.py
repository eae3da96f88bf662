"""The hardware seam of the simulator: the :class:`Backend` protocol.

The simulator service (:mod:`services.sim.service`, :mod:`services.sim.tick`,
:mod:`services.sim.queries`) talks to the hardware only through this protocol, as upkie's
spines talk to their backends and ros2_control's controller manager to its hardware
components. Everything above it stays the service's, whatever the backend: the claim table and
the command mixer (:mod:`services.sim.claims`), the watchdog (:mod:`services.sim.watchdog`), the
tick protocol and its pacing, the control queries, the colocated hosts and the apply log.

A backend

* describes its interfaces once (:attr:`Backend.joints`: names, robots, effort limits; the
  actuated joints get ``<joint>/effort`` command interfaces, every movable joint
  ``position``/``velocity``/``effort`` state interfaces; :meth:`Backend.describe`);
* reads the state: :meth:`Backend.read_joints` (positions [rad], velocities [rad/s], measured
  efforts [N·m], in :attr:`Backend.joint_names` order) and :meth:`Backend.base_pose` (ground
  truth of a free base's root link in the world);
* takes efforts, already mixed by the claim table and clamped to the limits, one per actuated
  joint, and advances time: :meth:`Backend.step` (``substeps`` steps of ``physics_dt_s``);
* resets to an initial state: :meth:`Backend.reset`, :meth:`Backend.set_initial_state`.

Backends: :class:`services.sim.world.PyBulletBackend` (``--backend pybullet``, the default: the
PyBullet world), :class:`services.sim.model_backend.ModelBackend` (``--backend model``: the
project's own models integrated at a fixed step, fast and deterministic). :func:`make_backend`
builds the one a :class:`services.sim.config.SimConfig` names. A driver for a real robot is a
third one (``services/sim/README.md``, "Plugging in a real robot"), which another distribution
provides as an entry point of group ``mobman.backends`` (:data:`BACKEND_ENTRY_POINT_GROUP`)::

    # the driver's pyproject.toml
    [project.entry-points."mobman.backends"]
    wam_can = "wam_driver:make_backend"   # factory(config: SimConfig) -> Backend, or a class

The entry point's name is the backend's name (``--backend wam_can``); its value is a callable
taking the :class:`~services.sim.config.SimConfig` and returning a :class:`Backend` (a factory
function, or the backend class itself). :func:`available_backends` lists the built-in names and
the entry points' (without importing them: :class:`SimConfig` checks its ``backend`` against
it); :func:`make_backend` imports only the one chosen. Built-in names cannot be replaced.

This module has no PyBullet and no Zenoh: the in-process tests build backends and the service's
logic on it.
"""

from __future__ import annotations

import importlib.metadata
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

from mobman.errors import ConfigError, ModelError

if TYPE_CHECKING:
    from mobman.description import RobotFile
    from services.sim.config import SimConfig

#: Built-in backend names of ``--backend`` / ``SimConfig.backend`` / ``MOBMAN_SIM_BACKEND``
#: (:func:`available_backends` adds the ``mobman.backends`` entry points).
BACKENDS: tuple[str, ...] = ("pybullet", "model")

#: Entry-point group of third-party backends (name: backend name, value: ``module:factory``).
BACKEND_ENTRY_POINT_GROUP = "mobman.backends"

log = logging.getLogger("mobman.sim")


@dataclass(frozen=True)
class JointSpec:
    """A movable joint of a body.

    Attributes:
        name: Joint name in the simulator: the URDF name (copy 1) or ``<robot>/<URDF name>``.
        index: The backend's own joint index (PyBullet's joint index; the model's slot).
        robot: The robot-file group (bus robot) it belongs to (``base``, ``arm``, ``base_2`` …).
        effort_limit: URDF effort limit [N·m] (0 = passive).
        damping: URDF joint damping [N·m·s/rad].
        friction: URDF joint friction [N·m].
        body: The backend's id of the copy it is on (PyBullet body id; the model's copy index).
        urdf_name: URDF joint name (what the robot's JointState carries).
    """

    name: str
    index: int
    robot: str
    effort_limit: float
    damping: float
    friction: float
    body: int = 0
    urdf_name: str = ""

    @property
    def actuated(self) -> bool:
        """Whether the joint has an effort command interface."""
        return self.effort_limit > 0.0


@dataclass(frozen=True)
class BackendDescription:
    """What a backend offers, for ``list_interfaces`` and for a driver's self-check.

    Attributes:
        backend: ``pybullet``, ``model`` or a driver's name.
        world: The robot file's name (``twil_wam``, ``tiago`` …).
        physics_dt_s: One step of :meth:`Backend.step` [s].
        command_interfaces: ``<joint>/effort`` of every actuated joint.
        effort_limits_nm: Their limits [N·m] (the mixer clamps to them).
        state_interfaces: ``<joint>/position``, ``/velocity``, ``/effort`` of every movable joint.
        robots: Robot name → its joints' names.
        bases: Free-base robots (ground truth published).
    """

    backend: str
    world: str
    physics_dt_s: float
    command_interfaces: tuple[str, ...]
    effort_limits_nm: tuple[float, ...]
    state_interfaces: tuple[str, ...]
    robots: dict[str, tuple[str, ...]]
    bases: tuple[str, ...]


#: A root link's rigid-body motion in the world: position [m], orientation (x, y, z, w), velocity of
#: its origin [m/s] and angular velocity [rad/s], all in world axes (``mobman.msgs.BaseState``).
BaseMotion = tuple[
    tuple[float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float],
    tuple[float, float, float],
]


@runtime_checkable
class Backend(Protocol):
    """The hardware under the simulator service (module docstring).

    Attributes:
        name: The robot file's name (the world).
        backend: The backend's name (``pybullet``, ``model``).
        fixed_base: Whether the world has no free base (``wam``).
        physics_dt_s: One physics step [s].
        joints: Every movable joint, in state order.
        joint_names: Their simulator names.
        actuated: The actuated joints (command interfaces), in command order.
        actuated_names: Their names.
        effort_limits: Their effort limits [N·m].
        robots: Robot name → indices into :attr:`joints` (one JointState each).
        bases: Free-base group (``base``, ``base_2`` …) → copy index (0-based).
    """

    name: str
    backend: str
    fixed_base: bool
    physics_dt_s: float
    joints: tuple[JointSpec, ...]
    joint_names: tuple[str, ...]
    actuated: tuple[JointSpec, ...]
    actuated_names: tuple[str, ...]
    effort_limits: tuple[float, ...]
    robots: dict[str, tuple[int, ...]]
    bases: dict[str, int]

    def read_joints(self) -> tuple[list[float], list[float], list[float]]:
        """Positions [rad], velocities [rad/s] and measured efforts [N·m] of :attr:`joints`."""
        ...

    def base_pose(self, copy: int = 0) -> tuple[float, float, float, float, float]:
        """(x [m], y [m], θ [rad], v [m/s], ω [rad/s]) of a copy's root link in the world."""
        ...

    def base_state(self, copy: int = 0) -> BaseMotion:
        """6-DOF ground truth of a copy's root link in the world (:class:`BaseMotion`)."""
        ...

    def step(self, efforts: Sequence[float], substeps: int = 1) -> None:
        """Apply ``efforts`` [N·m] (clamped, one per actuated joint) for ``substeps`` steps."""
        ...

    def reset(self) -> None:
        """Back to the initial state, at rest, with zero applied efforts."""
        ...

    def set_initial_state(
        self,
        joint_positions: Mapping[str, float] | None = None,
        base_pose: tuple[float, float, float] | None = None,
    ) -> None:
        """Store the state :meth:`reset` returns to and apply it (ConfigError: unknown joint)."""
        ...

    def close(self) -> None:
        """Release the hardware (idempotent)."""
        ...


def payload_link(robot: RobotFile) -> str:
    """The link a payload is written into: the first arm group's tool frame (none: '')."""
    return robot.arms[0].tool_frame if robot.arms else ""


def copy_robot_name(robot: str, copy: int) -> str:
    """Name of group ``robot`` on copy ``copy`` of the world (1-based): ``base``, ``base_2``, …."""
    return robot if copy == 1 else f"{robot}_{copy}"


def copy_joint_name(joint: str, robot: str, copy: int) -> str:
    """Simulator name of URDF joint ``joint`` of group ``robot`` on copy ``copy`` (1-based).

    The URDF name on copy 1, ``<robot>_k/<joint>`` on copy k ≥ 2 (``base_2/wheel_left_joint``).
    """
    return joint if copy == 1 else f"{copy_robot_name(robot, copy)}/{joint}"


def robot_joints(robot_file: RobotFile, urdf_joints: Sequence[str]) -> dict[str, str]:
    """URDF joint → its group, for the movable joints a backend found in the simulated URDF.

    Raises:
        ModelError: A movable joint in no group (held joints are welded before loading).
    """
    owner = robot_file.group_of_joint
    stray = [j for j in urdf_joints if j not in owner]
    if stray:
        raise ModelError(
            f"joints {stray} of {robot_file.urdf_path} are in no group of robot '{robot_file.name}'",
            hint="add them to a group of the robot file, or hold them (hold: {joint: position})",
        )
    return {j: owner[j] for j in urdf_joints}


class InitialState(Protocol):
    """What :func:`store_initial_state` reads and writes (both backends have it)."""

    joint_names: tuple[str, ...]
    initial_positions: dict[str, float]
    initial_base: tuple[float, float, float]


def store_initial_state(
    backend: InitialState,
    joint_positions: Mapping[str, float] | None,
    base_pose: tuple[float, float, float] | None,
) -> None:
    """Check and store the state a backend's ``reset`` returns to (both backends' one copy).

    Args:
        backend: Has ``initial_positions`` (joint name -> [rad]), ``joint_names`` and
            ``initial_base`` (x [m], y [m], θ [rad]).
        joint_positions: New initial positions [rad] of some joints (others keep theirs).
        base_pose: New initial base pose of copy 1, or None to keep it.

    Raises:
        ConfigError: A joint name the world does not have.
    """
    for name, value in (joint_positions or {}).items():
        if name not in backend.initial_positions:
            raise ConfigError(
                f"initial_joint_positions.{name}",
                "a joint of " + ", ".join(backend.joint_names),
                value,
            )
        backend.initial_positions[name] = float(value)
    if base_pose is not None:
        backend.initial_base = (float(base_pose[0]), float(base_pose[1]), float(base_pose[2]))


def describe(backend: Backend) -> BackendDescription:
    """The interfaces of ``backend`` (:class:`BackendDescription`)."""
    return BackendDescription(
        backend=backend.backend,
        world=backend.name,
        physics_dt_s=backend.physics_dt_s,
        command_interfaces=tuple(f"{n}/effort" for n in backend.actuated_names),
        effort_limits_nm=tuple(backend.effort_limits),
        state_interfaces=tuple(
            f"{n}/{kind}"
            for n in backend.joint_names
            for kind in ("position", "velocity", "effort")
        ),
        robots={
            robot: tuple(backend.joints[i].name for i in slots)
            for robot, slots in backend.robots.items()
        },
        bases=tuple(backend.bases),
    )


#: A backend entry point's value: builds the backend for a configuration (a function or a class).
BackendFactory = Callable[["SimConfig"], "Backend"]

_ENTRY_POINTS: dict[str, importlib.metadata.EntryPoint] | None = None


def _distribution(entry_point: importlib.metadata.EntryPoint) -> str:
    """``name version`` of the distribution declaring ``entry_point`` (``?`` when unknown)."""
    dist = getattr(entry_point, "dist", None)
    return "?" if dist is None else f"{dist.name} {dist.version}"


def _backend_entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    """The ``mobman.backends`` entry points by name, read once per process (not imported).

    One under a built-in name, or a second one under a taken name, is skipped with a warning.
    """
    global _ENTRY_POINTS
    if _ENTRY_POINTS is None:
        found: dict[str, importlib.metadata.EntryPoint] = {}
        try:
            listed = importlib.metadata.entry_points(group=BACKEND_ENTRY_POINT_GROUP)
        except Exception as exc:  # a corrupt dist-info must not stop the simulator
            log.warning("cannot read the '%s' entry points: %s", BACKEND_ENTRY_POINT_GROUP, exc)
            listed = importlib.metadata.EntryPoints(())
        for entry_point in listed:
            name = entry_point.name
            if name in BACKENDS or (name in found and found[name].value != entry_point.value):
                log.warning(
                    "skipping backend '%s' = '%s' of distribution %s: the name is taken by %s",
                    name,
                    entry_point.value,
                    _distribution(entry_point),
                    "a built-in backend" if name in BACKENDS else found[name].value,
                )
                continue
            found.setdefault(name, entry_point)
        _ENTRY_POINTS = found
    return _ENTRY_POINTS


def available_backends() -> tuple[str, ...]:
    """The backend names: the built-in ones, then the ``mobman.backends`` entry points' (sorted)."""
    return BACKENDS + tuple(sorted(_backend_entry_points()))


def _unknown_backend(name: str) -> ConfigError:
    return ConfigError(
        "backend",
        "one of "
        + ", ".join(available_backends())
        + f" (built-in, or an installed '{BACKEND_ENTRY_POINT_GROUP}' entry point)",
        name,
    )


def check_backend_name(name: str) -> str:
    """``name`` if it names a backend (:func:`available_backends`).

    Raises:
        ConfigError: It does not, listing the ones that exist.
    """
    if name not in available_backends():
        raise _unknown_backend(name)
    return name


def _plugin_backend(config: SimConfig) -> Backend:
    """Build the entry-point backend ``config.backend`` names.

    Raises:
        ConfigError: No such entry point, it cannot be imported, or it built no Backend.
    """
    entry_point = _backend_entry_points().get(config.backend)
    if entry_point is None:
        raise _unknown_backend(config.backend)
    where = f"{config.backend} = {entry_point.value} (distribution {_distribution(entry_point)})"
    try:
        factory = entry_point.load()
    except Exception as exc:
        raise ConfigError(
            "backend",
            f"an importable '{BACKEND_ENTRY_POINT_GROUP}' entry point",
            f"{where}: {type(exc).__name__}: {exc}",
        ) from None
    if not callable(factory):
        raise ConfigError(
            "backend",
            "an entry point naming a factory(config) -> Backend or a backend class",
            f"{where}: {factory!r}",
        )
    backend = factory(config)
    if not isinstance(backend, Backend):
        members = [*Backend.__annotations__]
        members += [n for n, v in vars(Backend).items() if callable(v) and not n.startswith("_")]
        missing = [m for m in members if not hasattr(backend, m)]
        raise ConfigError(
            "backend",
            "a factory returning a services.sim.backend.Backend",
            f"{where}: {type(backend).__name__}"
            + (f" lacking {', '.join(missing)}" if missing else ""),
        )
    return backend


def make_backend(config: SimConfig) -> Backend:
    """The backend ``config.backend`` names, built for ``config``'s world, in its initial state.

    ``pybullet`` and ``model`` are built here; any other name is a ``mobman.backends`` entry point
    (module docstring), called with ``config``.

    Raises:
        ConfigError: An unknown backend (the message lists the available ones), an entry point
            that cannot be loaded or builds no Backend, or what the backend refuses of the
            configuration.
    """
    from mobman.models.payload import Payload

    payload = Payload(config.payload.mass_kg, config.payload.com_in_tool_m)
    backend: Backend
    if config.backend == "pybullet":
        from services.sim.world import PyBulletBackend

        backend = PyBulletBackend(
            config.world,
            physics_dt_s=config.physics_dt_s,
            gui=config.gui,
            contacts=config.contacts,
            copies=config.copies,
            copy_spacing_m=config.copy_spacing_m,
            payload=payload,
        )
    elif config.backend == "model":
        from services.sim.model_backend import ModelBackend

        if config.gui:
            raise ConfigError("gui", "false with the model backend (it has no viewer)", True)
        backend = ModelBackend(
            config.world,
            physics_dt_s=config.physics_dt_s,
            copies=config.copies,
            copy_spacing_m=config.copy_spacing_m,
            payload=payload,
        )
    else:
        backend = _plugin_backend(config)
    backend.set_initial_state(
        config.initial_joint_positions,
        config.initial_base_pose if not backend.fixed_base else None,
    )
    return backend


__all__ = [
    "BACKENDS",
    "BACKEND_ENTRY_POINT_GROUP",
    "Backend",
    "BackendFactory",
    "available_backends",
    "check_backend_name",
    "BackendDescription",
    "JointSpec",
    "copy_joint_name",
    "copy_robot_name",
    "describe",
    "make_backend",
    "payload_link",
    "robot_joints",
]
