"""The controller interface: lifecycle, claimed interfaces, the never-raising update, the registry.

The lifecycle is ros2_control's (thesis §4.2.5 describes the ROS 1 version)::

    unconfigured --configure--> inactive --activate--> active
         ^                        |  ^                   |
         +--------cleanup---------+  +----deactivate-----+
    any state but active --shutdown--> finalized

A host (``mobman.runtime``) owns the controllers, feeds them :class:`JointStateView` s built from
``JointState`` messages and turns each :class:`UpdateResult` into a ``JointEffortCommand`` and a
``ControllerStatus``. Nothing here does I/O.

Contract of :meth:`Controller.update` (the host relies on it):

* it **never raises**: any exception, a non-finite state or a non-finite command yields the safe
  command (zero effort on every claimed joint) with ``ok=False`` and the reason in ``error``;
* ``reference`` is a reference that **arrived since the previous update** (``None`` when nothing
  new came); the controller keeps the latest one it accepted. A reference of the wrong type, for
  other joints or otherwise invalid is rejected (counted in :attr:`Controller.rejected_references`,
  reason in :attr:`Controller.last_reference_error`) and the previous one is kept; the command
  stays valid;
* ``t_s`` is simulation time [s]; timeouts inside controllers count in it, so a paused simulator
  does not time anything out;
* the efforts are ordered as :attr:`Controller.joints`;
* ``goal_reached`` of the result is what the controller's :attr:`Controller.goal_monitor` says
  (:mod:`mobman.control.goal`): a controller driving to a goal feeds it, on every update, whether
  the robot is within the goal region of its parameters; it is False for a failed update, and
  it starts over on activation and on every accepted reference. Controllers without a goal
  leave it False.

Subclasses override the ``on_*`` hooks and :meth:`Controller.compute`; they declare their
parameters as a frozen dataclass :attr:`Controller.params_type` (see :func:`parse_params`).

Controller types from other packages (like ROS's pluginlib): a distribution declares each of its
types as an entry point of group ``mobman.controllers`` (:data:`CONTROLLER_ENTRY_POINT_GROUP`)
whose name is the type name and whose value is a ``module:Class`` of a :class:`Controller`
subclass::

    # the third party's pyproject.toml
    [project.entry-points."mobman.controllers"]
    hello_effort = "mobman_hello:HelloController"

Once that distribution is installed (or on ``sys.path``), every controller host, the supervisor
and ``controllers.yaml`` know ``hello_effort`` (``mobman control types`` lists it, ``mobman
control load NAME --type hello_effort`` loads it). :func:`controller_types` loads the built-in
types, then the entry points, once per process, on its first call. **The entry point's name is
the type name**: the class is registered under it whatever its :attr:`Controller.type_name` says
(a different non-empty ``type_name`` is logged as a warning; an empty one is fine). An entry point
that cannot be loaded (an ImportError or any other exception at import), whose value is no
Controller subclass, or whose name is taken by another class (a built-in type, another
distribution) is skipped with a warning on the ``mobman.control`` logger naming the distribution
and the error; the other types load. A single ``.py`` file or a module that calls
:func:`register_controller_type` itself still works through the hosts' ``--plugin`` option
(:func:`mobman.runtime.host.import_plugin`).
"""

from __future__ import annotations

import dataclasses
import enum
import importlib.metadata
import logging
import math
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Union, get_args, get_origin, get_type_hints

import numpy as np
from numpy.typing import NDArray

from mobman.control.context import ControllerContext
from mobman.control.goal import GoalMonitor
from mobman.errors import ControllerError

__all__ = [
    "LifecycleState",
    "JointStateView",
    "UpdateResult",
    "Controller",
    "parse_params",
    "per_joint",
    "register_controller_type",
    "controller_types",
    "create_controller",
    "CONTROLLER_ENTRY_POINT_GROUP",
]

FloatArray = NDArray[np.float64]


class LifecycleState(str, enum.Enum):
    """Lifecycle states (the strings of ``mobman.msgs.ControllerState.state``)."""

    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    FINALIZED = "finalized"


# --------------------------------------------------------------------------- state view


@dataclass(frozen=True, slots=True)
class JointStateView:
    """One robot's joint state at a tick, as numpy arrays (read-only views for the controllers).

    Attributes:
        names: Joint names.
        position: Joint positions [rad or m], shape (n,).
        velocity: Joint velocities [rad/s or m/s], shape (n,).
        effort: Measured efforts [N·m or N], shape (n,).
        tick: Simulator tick the state belongs to.
        stamp_ns: Simulation time of the state [ns].
    """

    names: tuple[str, ...]
    position: FloatArray
    velocity: FloatArray
    effort: FloatArray
    tick: int = 0
    stamp_ns: int = 0

    @classmethod
    def from_msg(cls, msg: Any) -> JointStateView:
        """Build from a ``mobman.msgs.JointState`` (one array conversion per field, no copies after)."""
        return cls(
            names=tuple(msg.names),
            position=np.asarray(msg.position, dtype=np.float64),
            velocity=np.asarray(msg.velocity, dtype=np.float64),
            effort=np.asarray(msg.effort, dtype=np.float64),
            tick=int(msg.tick),
            stamp_ns=int(msg.stamp_ns),
        )

    @classmethod
    def from_arrays(
        cls,
        names: Sequence[str],
        position: Sequence[float] | FloatArray,
        velocity: Sequence[float] | FloatArray | None = None,
        effort: Sequence[float] | FloatArray | None = None,
        *,
        tick: int = 0,
        stamp_ns: int = 0,
    ) -> JointStateView:
        """Build from plain sequences (missing velocity/effort = zeros); for tests and tools."""
        p = np.asarray(position, dtype=np.float64)
        zeros = np.zeros_like(p)
        return cls(
            names=tuple(names),
            position=p,
            velocity=zeros.copy() if velocity is None else np.asarray(velocity, dtype=np.float64),
            effort=zeros.copy() if effort is None else np.asarray(effort, dtype=np.float64),
            tick=tick,
            stamp_ns=stamp_ns,
        )


@dataclass(frozen=True, slots=True)
class UpdateResult:
    """What one update produced.

    Attributes:
        efforts: Commanded efforts [N·m], ordered as the controller's joints (zeros when not ok).
        ok: False when the update failed and ``efforts`` is the safe command.
        error: Why it failed (empty when ok).
        status: Status values, parallel to :attr:`Controller.status_names` (NaN-free).
        goal_reached: The goal is reached within the controller's tolerances and the robot has
            settled (:class:`mobman.control.goal.GoalMonitor`); always False when not ok.
    """

    efforts: FloatArray
    ok: bool = True
    error: str = ""
    status: tuple[float, ...] = ()
    goal_reached: bool = False


# --------------------------------------------------------------------------- parameters


def per_joint(
    value: float | Sequence[float], n: int, key: str, *, allow_inf: bool = False
) -> FloatArray:
    """Broadcast a scalar or check a per-joint sequence of length ``n``.

    Raises:
        ControllerError: Wrong length, NaN, or infinite entries (unless ``allow_inf``).
    """
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ControllerError(
            f"parameter '{key}' has {arr.size} values for {n} joints",
            hint=f"give '{key}' one number or one per joint ({n})",
            key=key,
            got=value,
        )
    if np.any(np.isnan(arr)) or (not allow_inf and not np.isfinite(arr).all()):
        raise ControllerError(
            f"parameter '{key}' is not finite", hint=f"set '{key}' to finite numbers", key=key
        )
    return arr


def _coerce_param(value: Any, annotation: Any, key: str) -> Any:
    origin, args = get_origin(annotation), get_args(annotation)

    def bad(expected: str) -> ControllerError:
        return ControllerError(
            f"parameter '{key}': expected {expected}, got {value!r}",
            hint=f"set '{key}' to {expected}",
            key=key,
            expected=expected,
            got=value,
        )

    if annotation is Any:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for option in args:
            if option is type(None):
                continue
            try:
                return _coerce_param(value, option, key)
            except ControllerError:
                continue
        raise bad(" or ".join(getattr(a, "__name__", str(a)) for a in args))
    if origin is typing.Literal:
        if value not in args:
            raise bad("one of " + ", ".join(map(repr, args)))
        return value
    if origin is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray):
            raise bad("a list")
        item = args[0] if args else Any
        return tuple(_coerce_param(v, item, f"{key}[{i}]") for i, v in enumerate(value))
    if annotation is bool:
        if isinstance(value, (bool, np.bool_)):
            return bool(value)
        raise bad("a boolean")
    if annotation is int:
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            return int(value)
        raise bad("an integer")
    if annotation is float:
        if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
            f = float(value)
            if math.isnan(f):
                raise bad("a number (not NaN)")
            return f
        raise bad("a number")
    if annotation is str:
        if isinstance(value, str):
            return value
        raise bad("a string")
    return value


def parse_params(params_type: type[Any], params: Mapping[str, Any], base: Any = None) -> Any:
    """Build a frozen parameter dataclass from a mapping, checking every key and value.

    Args:
        params_type: The dataclass (fields with defaults are optional).
        params: Values to set; unknown keys are errors.
        base: An instance whose values replace the defaults (for ``set_parameters``).

    Raises:
        ControllerError: Unknown key, wrong type, missing value, or a check of the dataclass's
            ``__post_init__`` (a ``ValueError`` there names the key in its message).
    """
    if not isinstance(params, Mapping):
        raise ControllerError(
            "parameters must be a mapping", hint="pass a dict of name: value", got=params
        )
    hints = get_type_hints(params_type)
    names = [f.name for f in dataclasses.fields(params_type)]
    unknown = sorted(set(params) - set(names))
    if unknown:
        raise ControllerError(
            f"unknown parameter '{unknown[0]}' for {params_type.__name__}",
            hint="use one of: " + ", ".join(names),
            key=unknown[0],
        )
    values = {k: _coerce_param(v, hints[k], k) for k, v in params.items()}
    try:
        if base is not None:
            return dataclasses.replace(base, **values)
        return params_type(**values)
    except TypeError as exc:
        raise ControllerError(
            f"{params_type.__name__}: {exc}", hint="give every required parameter"
        ) from None
    except ValueError as exc:
        raise ControllerError(
            f"{params_type.__name__}: {exc}", hint="fix the value named in the message"
        ) from None


@dataclass(frozen=True)
class _NoParams:
    pass


# --------------------------------------------------------------------------- controller


class Controller:
    """Base class of every controller. Subclasses set the class attributes and override hooks.

    Class attributes:
        type_name: Registry name of the type (``computed_torque`` …).
        description: One line for ``list_controller_types``.
        reference_type: Message type accepted as reference (``None``: takes none).
        params_type: Frozen dataclass of the parameters.
        structural_params: Parameters that cannot change once configured (need cleanup).

    Args:
        name: Controller name (unique per stack).
    """

    type_name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    reference_type: ClassVar[type | None] = None
    params_type: ClassVar[type] = _NoParams
    structural_params: ClassVar[frozenset[str]] = frozenset({"joints"})

    def __init__(self, name: str) -> None:
        self.name = name
        self._state = LifecycleState.UNCONFIGURED
        self._params: Any = None
        self._joints: tuple[str, ...] = ()
        self._index: NDArray[np.intp] = np.zeros(0, dtype=np.intp)
        self._index_names: tuple[str, ...] | None = None
        self._safe: FloatArray = np.zeros(0)
        self._last: UpdateResult = UpdateResult(np.zeros(0))
        self.rejected_references = 0
        self.accepted_references = 0
        self.last_reference_error = ""
        self.failed_updates = 0
        self.goal_monitor = GoalMonitor()
        self.context = ControllerContext()

    # ---- declarations --------------------------------------------------------------------
    @property
    def state(self) -> LifecycleState:
        """Current lifecycle state."""
        return self._state

    @property
    def params(self) -> Any:
        """The parameter dataclass in force (``None`` before configure)."""
        return self._params

    @property
    def joints(self) -> tuple[str, ...]:
        """Joints commanded, in the order of :attr:`UpdateResult.efforts` (set by configure)."""
        return self._joints

    @property
    def command_interfaces(self) -> tuple[str, ...]:
        """Command interfaces claimed while active: ``<joint>/effort``."""
        return tuple(f"{j}/effort" for j in self._joints)

    @property
    def state_interfaces(self) -> tuple[str, ...]:
        """State interfaces read: ``<joint>/position``, ``/velocity``, ``/effort``."""
        return tuple(f"{j}/{k}" for j in self._joints for k in ("position", "velocity", "effort"))

    @property
    def status_names(self) -> tuple[str, ...]:
        """Names of the status values (override; may depend on the joints)."""
        return ()

    @property
    def auxiliary_robots(self) -> tuple[str, ...]:
        """Other robots whose joint states the controller reads but does not command.

        Override; may depend on the parameters, read after configure. The host subscribes to them
        and hands each one to :meth:`accept_auxiliary_state` before an update.

        Default: none.
        """
        return ()

    def status(self) -> dict[str, float]:
        """Status values of the last update by name (for ``ControllerStatus``)."""
        return dict(zip(self.status_names, self._last.status))

    @property
    def goal_reached(self) -> bool:
        """Whether the last update found the goal reached (see :mod:`mobman.control.goal`)."""
        return self._last.goal_reached

    @property
    def last_result(self) -> UpdateResult:
        """The last :class:`UpdateResult`."""
        return self._last

    # ---- hooks ---------------------------------------------------------------------------
    def default_joints(self) -> tuple[str, ...]:
        """Joints when the parameters name none (override)."""
        return ()

    def on_configure(self, params: Any) -> None:
        """Allocate, load models; raise ControllerError on anything wrong."""

    def on_parameters(self, old: Any, new: Any) -> None:
        """React to new (non-structural) parameters while configured."""

    def on_activate(self, state: JointStateView) -> None:
        """Latch the state (hold positions, reset odometry …)."""

    def on_deactivate(self) -> None:
        """Stop computing."""

    def on_cleanup(self) -> None:
        """Release what configure allocated."""

    def accept_reference(self, reference: Any, t_s: float, state: JointStateView) -> None:
        """Take a new reference (already of :attr:`reference_type`); raise ControllerError to reject."""

    def accept_auxiliary_state(self, robot: str, state: JointStateView) -> None:
        """Take the joint state of an :attr:`auxiliary_robots` robot.

        The host calls it before an update, at most once per state, with the newest state of a tick
        before the update's. May raise; the host counts the failure and the update goes on with what
        the controller had.
        """

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """The control law: efforts ordered as :attr:`joints` and the status values. May raise."""
        raise NotImplementedError

    # ---- lifecycle -----------------------------------------------------------------------
    def _require(self, action: str, *allowed: LifecycleState) -> None:
        if self._state not in allowed:
            raise ControllerError(
                f"cannot {action} controller '{self.name}' in state {self._state.value}",
                hint=f"{action} needs state " + " or ".join(s.value for s in allowed),
                controller=self.name,
                state=self._state.value,
            )

    def configure(
        self, params: Mapping[str, Any] | None = None, context: ControllerContext | None = None
    ) -> None:
        """Unconfigured → inactive.

        Args:
            params: The parameters (the type's ``params_type`` fields).
            context: Where it runs (:class:`~mobman.control.context.ControllerContext`); None:
                keep the one it has (none: models from its parameters).

        Raises:
            ControllerError: Wrong state or bad parameters (the message names the key).
        """
        self._require("configure", LifecycleState.UNCONFIGURED)
        if context is not None:
            self.context = context
        parsed = parse_params(self.params_type, dict(params or {}))
        joints = tuple(getattr(parsed, "joints", ()) or ()) or self.default_joints()
        if not joints:
            raise ControllerError(
                f"controller '{self.name}' has no joints",
                hint="set the 'joints' parameter",
                key="joints",
            )
        if len(set(joints)) != len(joints):
            raise ControllerError(
                "parameter 'joints' names a joint twice", hint="list each joint once", key="joints"
            )
        self._joints = joints
        self._safe = np.zeros(len(joints))
        self._index_names = None
        self.on_configure(parsed)
        self._params = parsed
        self._last = UpdateResult(self._safe.copy(), status=(0.0,) * len(self.status_names))
        self._state = LifecycleState.INACTIVE

    def set_parameters(self, params: Mapping[str, Any]) -> None:
        """Change parameters while inactive or active (the host calls it at a tick boundary).

        Raises:
            ControllerError: Bad key/value, or a structural parameter (``joints`` …) while configured.
        """
        self._require("set parameters of", LifecycleState.INACTIVE, LifecycleState.ACTIVE)
        structural = sorted(set(params) & self.structural_params)
        if structural:
            raise ControllerError(
                f"parameter '{structural[0]}' of '{self.name}' cannot change while configured",
                hint="deactivate, cleanup and configure again with the new value",
                key=structural[0],
            )
        new = parse_params(self.params_type, params, base=self._params)
        self.on_parameters(self._params, new)
        self._params = new

    def activate(self, state: JointStateView) -> None:
        """Inactive → active, latching ``state``.

        Raises:
            ControllerError: Wrong state, or ``state`` lacks one of the joints or is not finite.
        """
        self._require("activate", LifecycleState.INACTIVE)
        idx = self._indices(state)
        if not (np.isfinite(state.position[idx]).all() and np.isfinite(state.velocity[idx]).all()):
            raise ControllerError(
                f"controller '{self.name}': state at activation is not finite",
                hint="activate on a valid joint state",
            )
        self.goal_monitor.reset()
        self.on_activate(state)
        self._state = LifecycleState.ACTIVE

    def deactivate(self) -> None:
        """Active → inactive."""
        self._require("deactivate", LifecycleState.ACTIVE)
        self.on_deactivate()
        self._state = LifecycleState.INACTIVE

    def cleanup(self) -> None:
        """Inactive → unconfigured."""
        self._require("cleanup", LifecycleState.INACTIVE)
        self.on_cleanup()
        self._params = None
        self._state = LifecycleState.UNCONFIGURED

    def shutdown(self) -> None:
        """Any state but active → finalized (unload)."""
        self._require("shut down", LifecycleState.UNCONFIGURED, LifecycleState.INACTIVE)
        if self._state is LifecycleState.INACTIVE:
            self.on_cleanup()
        self._state = LifecycleState.FINALIZED

    # ---- the loop ------------------------------------------------------------------------
    def _indices(self, state: JointStateView) -> NDArray[np.intp]:
        """Positions of :attr:`joints` in ``state.names`` (cached while the names do not change)."""
        if state.names is not self._index_names and state.names != self._index_names:
            try:
                where = {n: i for i, n in enumerate(state.names)}
                self._index = np.array([where[j] for j in self._joints], dtype=np.intp)
            except KeyError as exc:
                raise ControllerError(
                    f"controller '{self.name}': joint {exc.args[0]!r} is not in the joint state",
                    hint="check the controller's 'joints' against the robot's joint names",
                    missing=exc.args[0],
                ) from None
            self._index_names = state.names
        return self._index

    def select(self, state: JointStateView) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(position, velocity, effort) of :attr:`joints`, in their order."""
        idx = self._indices(state)
        return state.position[idx], state.velocity[idx], state.effort[idx]

    def select_finite(self, state: JointStateView) -> tuple[FloatArray, FloatArray]:
        """(position, velocity) of :attr:`joints`, in their order, checked finite.

        Raises:
            ControllerError: A position or velocity is NaN or infinite (the update then fails
                safe, as every exception of :meth:`compute` does).
        """
        q, qd, _ = self.select(state)
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):
            raise ControllerError("joint state is not finite", hint="check the state source")
        return q, qd

    def _fail(self, error: str) -> UpdateResult:
        self.failed_updates += 1
        self.goal_monitor.reset()
        n = len(self.status_names)
        prev = self._last.status if len(self._last.status) == n else (0.0,) * n
        return UpdateResult(self._safe.copy(), ok=False, error=error, status=prev)

    def update(
        self,
        tick: int,
        t_s: float,
        dt_s: float,
        state: JointStateView,
        reference: object | None = None,
    ) -> UpdateResult:
        """One control step. Never raises (see the module docstring).

        Args:
            tick: Simulator tick being answered.
            t_s: Simulation time of ``state`` [s].
            dt_s: Time since the previous update of this controller [s].
            state: The robot's joint state.
            reference: A reference that arrived since the previous update, or ``None``.
        """
        try:
            if self._state is not LifecycleState.ACTIVE:
                result = self._fail(f"update called in state {self._state.value}")
                self._last = result
                return result
            if reference is not None:
                self._take_reference(reference, t_s, state)
            efforts, status = self.compute(tick, t_s, dt_s, state)
            if efforts.shape != self._safe.shape or not np.isfinite(efforts).all():
                result = self._fail(f"non-finite or mis-shaped command {efforts!r}")
            else:
                clean = tuple(v if math.isfinite(v) else 0.0 for v in status)
                result = UpdateResult(efforts, True, "", clean, self.goal_monitor.reached)
        except Exception as exc:
            result = self._fail(f"{type(exc).__name__}: {exc}")
        self._last = result
        return result

    def _take_reference(self, reference: object, t_s: float, state: JointStateView) -> None:
        try:
            if self.reference_type is None or not isinstance(reference, self.reference_type):
                expected = "none" if self.reference_type is None else self.reference_type.__name__
                raise ControllerError(
                    f"reference of type {type(reference).__name__}, expected {expected}",
                    hint=f"send a {expected} to this controller",
                )
            self.accept_reference(reference, t_s, state)
            self.accepted_references += 1
            self.goal_monitor.reset()
            self.last_reference_error = ""
        except Exception as exc:
            self.rejected_references += 1
            self.last_reference_error = f"{type(exc).__name__}: {exc}"

    def joint_order(self, names: Sequence[str]) -> NDArray[np.intp] | None:
        """Permutation mapping a reference's ``names`` onto :attr:`joints` (``None`` if empty).

        Raises:
            ControllerError: ``names`` is not exactly the controller's joints.
        """
        if not names:
            return None
        if len(names) != len(self._joints) or set(names) != set(self._joints):
            raise ControllerError(
                f"reference names {tuple(names)} are not the joints {self._joints} of '{self.name}'",
                hint="name exactly the controller's joints (any order) or leave names empty",
            )
        where = {n: i for i, n in enumerate(names)}
        return np.array([where[j] for j in self._joints], dtype=np.intp)


# --------------------------------------------------------------------------- registry

_REGISTRY: dict[str, type[Controller]] = {}
_BUILTINS_LOADED = False
_ENTRY_POINTS_LOADED = False

#: Entry-point group of third-party controller types (name: type name, value: ``module:Class``).
CONTROLLER_ENTRY_POINT_GROUP = "mobman.controllers"

log = logging.getLogger("mobman.control")


def register_controller_type(name: str, cls: type[Controller]) -> None:
    """Make ``cls`` creatable as type ``name``.

    Raises:
        ControllerError: ``name`` already names another class, or ``cls`` is no Controller.
    """
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ControllerError(
            f"{cls!r} is not a Controller subclass", hint="derive it from mobman.control.Controller"
        )
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise ControllerError(
            f"controller type '{name}' is already registered to {_REGISTRY[name].__qualname__}",
            hint="pick another type name",
        )
    _REGISTRY[name] = cls


def _load_builtins() -> None:
    global _BUILTINS_LOADED
    if not _BUILTINS_LOADED:
        _BUILTINS_LOADED = True
        import mobman.control.builtin  # noqa: F401  (registers the built-in types)


def _distribution(entry_point: importlib.metadata.EntryPoint) -> str:
    """``name version`` of the distribution declaring ``entry_point`` (``?`` when unknown)."""
    dist = getattr(entry_point, "dist", None)
    if dist is None:
        return "?"
    return f"{dist.name} {dist.version}"


def _register_entry_point(entry_point: importlib.metadata.EntryPoint) -> None:
    """Load one ``mobman.controllers`` entry point and register its class under its name.

    Raises:
        Exception: Whatever importing it raises; ControllerError when it is no Controller
            subclass or its name is taken by another class.
    """
    cls = entry_point.load()
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ControllerError(
            f"{entry_point.value} is {cls!r}, not a Controller subclass",
            hint="point the entry point at a subclass of mobman.control.Controller",
        )
    if cls.type_name and cls.type_name != entry_point.name:
        log.warning(
            "controller entry point '%s' (%s, distribution %s): class %s says type_name '%s'; "
            "registered as '%s' (the entry point's name is the type name)",
            entry_point.name,
            entry_point.value,
            _distribution(entry_point),
            cls.__qualname__,
            cls.type_name,
            entry_point.name,
        )
    register_controller_type(entry_point.name, cls)


def _load_entry_points() -> None:
    """Register every ``mobman.controllers`` entry point, once; a broken one is skipped, logged."""
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    # set first: a plugin calling controller_types() at import must not recurse
    _ENTRY_POINTS_LOADED = True
    try:
        found = importlib.metadata.entry_points(group=CONTROLLER_ENTRY_POINT_GROUP)
    except Exception as exc:  # a corrupt dist-info must not stop the stack
        log.warning("cannot read the '%s' entry points: %s", CONTROLLER_ENTRY_POINT_GROUP, exc)
        return
    seen: set[tuple[str, str]] = set()
    for entry_point in found:
        if (entry_point.name, entry_point.value) in seen:  # the same distribution twice on the path
            continue
        seen.add((entry_point.name, entry_point.value))
        try:
            _register_entry_point(entry_point)
        except Exception as exc:
            log.warning(
                "skipping controller type '%s' = '%s' of distribution %s: %s: %s",
                entry_point.name,
                entry_point.value,
                _distribution(entry_point),
                type(exc).__name__,
                exc,
            )


def controller_types() -> dict[str, type[Controller]]:
    """All registered controller types by name.

    The built-in ones, the ``mobman.controllers`` entry points (loaded on the first call; see the
    module docstring) and any registered by :func:`register_controller_type`.
    """
    _load_builtins()
    _load_entry_points()
    return dict(_REGISTRY)


def create_controller(type_name: str, name: str, **kwargs: Any) -> Controller:
    """Instantiate a registered type (unconfigured).

    Raises:
        ControllerError: Unknown type.
    """
    types_ = controller_types()
    if type_name not in types_:
        raise ControllerError(
            f"unknown controller type '{type_name}'",
            hint="use one of: " + ", ".join(sorted(types_)),
            type=type_name,
        )
    return types_[type_name](name, **kwargs)
