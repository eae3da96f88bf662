"""The Twil identifier: joint states in, estimates of K5...K8 out (thesis 3.2.5).

:class:`TwilIdentifier` runs two :class:`~mobman.ident.rls.RecursiveLeastSquares` estimators,
theta_1 = (K5, K7) on (241) and theta_2 = (K6, K8) on (242), on samples built from successive
joint states by :func:`mobman.ident.regressors.sample_from_states`. It takes any object with
the attributes of ``mobman.msgs.JointState`` (tick, stamp_ns, names, position, velocity,
effort), so the on-line service, the offline runner over a log and the tests share one code path.

Guards: a state never updates an estimate when it

* has a non-finite wheel velocity or effort, or lacks a wheel joint (``nan``, ``malformed``);
* repeats the previous tick with the same stamp (``duplicate``: the lockstep simulator re-sends
  a state while it waits) or goes back in tick or time (``stale``);
* follows a missing tick (``gap``: the torque over the gap is unknown; the chain restarts);
* gives a derivative beyond physical bounds (``outlier``: |v_dot| > ``max_abs_v_dot``,
  |omega_dot| > ``max_abs_omega_dot``).

Excitation test, per estimator: a sample whose regressor has |phi| < ``min_phi_norm`` carries
no information (zero torque at rest) and does not update that estimator (``unexciting_linear`` /
``unexciting_angular``). Every refusal is counted and raised as a flag until the next
:meth:`TwilIdentifier.estimate`.

Convergence test: every ``window`` updates of both estimators the estimates are compared with
those of ``window`` updates before; the identifier has converged when every relative change is
below ``max_relative_change`` and every relative standard deviation sqrt(sigma^2 P_ii) / |theta_i|
is below ``max_relative_std`` (|theta_i| floored by ``scale_floor``) (see :mod:`mobman.ident.rls` for the sigma^2 scaling of P).

Pure numpy (no message types: the caller builds a ``ParameterEstimate`` from :meth:`estimate`).
"""

from __future__ import annotations

import math
from collections import Counter, OrderedDict
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Generic, Literal, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from mobman.errors import ModelError
from mobman.ident.regressors import PARAM_NAMES, sample_from_states
from mobman.ident.rls import RecursiveLeastSquares
from mobman.models.differential_drive import wheel_speeds_to_u
from mobman.models.twil import LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT

FloatArray = NDArray[np.float64]

__all__ = [
    "GuardConfig",
    "ConvergenceConfig",
    "TwilIdentifier",
    "CountedIdentifier",
    "IdentifierCounters",
    "TickPairing",
    "JointStateLike",
    "JointStateRecord",
    "FLAGS",
    "STATE_FLAGS",
    "run_offline",
]

#: The flags of the guards every identifier applies to its joint states, in reporting order.
STATE_FLAGS: tuple[str, ...] = ("nan", "malformed", "duplicate", "stale", "gap", "outlier")
#: Every guard flag of the Twil identifier, in reporting order.
FLAGS = (*STATE_FLAGS, "unexciting_linear", "unexciting_angular")


class JointStateLike(Protocol):
    """What the identifier reads of a joint state (``mobman.msgs.JointState`` has it)."""

    tick: int
    stamp_ns: int
    names: Sequence[str]
    position: Sequence[float]
    velocity: Sequence[float]
    effort: Sequence[float]


@dataclass(frozen=True, slots=True)
class JointStateRecord:
    """A plain :class:`JointStateLike`: joint states rebuilt from recorded arrays or synthesized.

    Unlike :class:`mobman.msgs.JointState` it does not validate (lengths, NaN), so the guards can
    be fed what they guard against.

    Attributes:
        tick: Simulator tick.
        stamp_ns: Simulation time [ns].
        names: Joint names.
        position: Joint positions [rad].
        velocity: Joint velocities [rad/s].
        effort: Measured efforts [N·m].
        robot: Robot name (the identifier does not read it).
    """

    tick: int
    stamp_ns: int
    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]
    robot: str = "twil"


@dataclass(frozen=True)
class GuardConfig:
    """Thresholds of the data guards.

    Attributes:
        min_phi_norm: Excitation threshold on |phi| (Euclidean, mixed units of (245)/(250)).
        max_abs_v_dot: Largest believable |v_dot| [m/s^2].
        max_abs_omega_dot: Largest believable |omega_dot| [rad/s^2].
    """

    min_phi_norm: float = 1e-3
    max_abs_v_dot: float = 50.0
    max_abs_omega_dot: float = 500.0


@dataclass(frozen=True)
class ConvergenceConfig:
    """Convergence test (see the module docstring).

    Attributes:
        window: Updates between compared estimates.
        max_relative_change: Largest relative change of every estimate over one window.
        max_relative_std: Largest sqrt(sigma^2 P_ii) / |theta_i|.
        scale_floor: Per (K5, K6, K7, K8), a floor of the scale |theta_i| in both relative
            tests (units of the parameter). A parameter whose true value is near zero (the
            Twil's K5 is ~1e-3) can never pass a purely relative test; the floor states which
            absolute change and uncertainty are harmless. Zeros (default) = purely relative.
    """

    window: int = 1000
    max_relative_change: float = 0.01
    max_relative_std: float = 0.02
    scale_floor: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


def estimate_fields(
    identifier: Any, names: Sequence[str], flag_order: Sequence[str], clear_flags: bool
) -> dict[str, Any]:
    """The fields of a ``mobman.msgs.ParameterEstimate`` (without ``robot``) of an identifier.

    Args:
        identifier: Has ``last_tick``, ``last_stamp_ns``, ``values``, ``covariance``, ``samples``,
            ``rejected``, ``converged`` and the set ``_flags`` raised since the last call.
        names: The parameters' names, in the order of ``values``.
        flag_order: Every flag it may raise, in the order they are reported.
        clear_flags: Clear the flags raised since the previous call.
    """
    flags = tuple(f for f in flag_order if f in identifier._flags)
    if clear_flags:
        identifier._flags.clear()
    return {
        "tick": max(identifier.last_tick, -1),
        "stamp_ns": identifier.last_stamp_ns,
        "names": tuple(names),
        "values": tuple(float(v) for v in identifier.values),
        "covariance": tuple(float(v) for v in identifier.covariance),
        "samples": identifier.samples,
        "rejected": identifier.rejected,
        "converged": identifier.converged,
        "flags": flags,
    }


class IdentifierCounters:
    """The counters every joint-state identifier keeps (a mixin; :func:`estimate_fields` reads them).

    A subclass calls :meth:`_reset_counters` from its ``reset``.
    """

    def _reset_counters(self) -> None:
        self.counts: Counter[str] = Counter()
        self._flags: set[str] = set()
        self.states = 0
        self.samples = 0
        self.rejected = 0
        self.last_tick = -1
        self.last_stamp_ns = 0
        self.converged = False


#: A chain record: (tick, stamp [ns], whatever the identifier keeps of the state).
ChainRecord = tuple[Any, ...]
_W = TypeVar("_W")
_O = TypeVar("_O")
#: States of one stream kept while waiting for the other's state of the same tick (10 s at 1 kHz).
PAIRING_KEEP = 10_000


class TickPairing(Generic[_W, _O]):
    """States of one stream that wait for the state of the same tick of another (both in tick order).

    An identifier that reads two streams (the base-inertia one: wheels and arm; the payload one on
    a moving base: arm and chassis) waits with each state of its main stream (:meth:`wait`) for the
    other stream's state of that tick (:meth:`offer`), then takes them in tick order
    (:meth:`pairs`). The other stream comes in tick order, so once it has a later tick the
    missing one never comes: the waiting state is given up (paired with None).

    Args:
        keep: How many states each side keeps (the oldest go first).
    """

    def __init__(self, keep: int = PAIRING_KEEP) -> None:
        self.keep = int(keep)
        self.waiting: OrderedDict[int, _W] = OrderedDict()
        self.other: OrderedDict[int, _O] = OrderedDict()

    def wait(self, tick: int, item: _W) -> int:
        """Keep ``item`` of the main stream until the other's ``tick`` comes; returns how many were dropped."""
        self.waiting[tick] = item
        dropped = 0
        while len(self.waiting) > self.keep:
            self.waiting.popitem(last=False)
            dropped += 1
        return dropped

    def offer(self, tick: int, item: _O) -> None:
        """Keep ``item`` of the other stream (the newest :attr:`keep`)."""
        self.other[tick] = item
        while len(self.other) > self.keep:
            self.other.popitem(last=False)

    def pairs(self) -> Iterator[tuple[int, _W, _O | None]]:
        """(tick, waiting item, the other's item or None if it never comes), in tick order."""
        while self.waiting:
            tick = next(iter(self.waiting))
            other = self.other.get(tick)
            if other is None and not (self.other and next(reversed(self.other)) > tick):
                return  # may still come
            yield tick, self.waiting.pop(tick), other


class CountedIdentifier(IdentifierCounters):
    """The flags, estimate and stats of a joint-state identifier with one RLS (a mixin).

    A subclass sets :attr:`PARAMETER_NAMES` and :attr:`FLAG_NAMES`, has ``rls`` (one
    :class:`~mobman.ident.rls.RecursiveLeastSquares`), ``values`` and ``covariance``, and calls
    :meth:`_reset_counters` from its ``reset``. Used by the payload and base-inertia identifiers.
    """

    #: The parameters' names, in the order of ``values``.
    PARAMETER_NAMES: ClassVar[tuple[str, ...]]
    #: Every flag it may raise, in reporting order.
    FLAG_NAMES: ClassVar[tuple[str, ...]]
    rls: RecursiveLeastSquares
    #: The chain's last record (:meth:`_link`), None at its start.
    _prev: Any

    def _flag(self, name: str) -> tuple[str, ...]:
        """Count a rejected state under ``name``; returns ``(name,)`` (the flags it raised)."""
        self.counts[name] += 1
        self._flags.add(name)
        self.rejected += 1
        return (name,)

    def _link(self, record: ChainRecord) -> tuple[ChainRecord | None, tuple[str, ...]]:
        """Chain the state ``record`` = (tick, stamp_ns, …) onto the previous one (``_prev``).

        Returns:
            (previous record, ()) when ``record`` is the next tick's, so a sample can be formed;
            else (None, flags): ``duplicate`` (the same tick and stamp) or ``stale`` (back in tick
            or time), neither kept; ``gap`` (a tick skipped), kept as the new chain's start; ()
            when it starts a chain.
        """
        tick, stamp = int(record[0]), int(record[1])
        prev: ChainRecord | None = self._prev
        if prev is not None:
            if tick == prev[0] and stamp == prev[1]:
                return None, self._flag("duplicate")
            if tick <= prev[0] or stamp <= prev[1]:
                return None, self._flag("stale")
        self._prev = record
        self.last_tick, self.last_stamp_ns = tick, stamp
        if prev is None:
            return None, ()
        if tick != prev[0] + 1:
            return None, self._flag("gap")
        return prev, ()

    def estimate(self, clear_flags: bool = True) -> dict[str, Any]:
        """The fields of a ``mobman.msgs.ParameterEstimate`` (without ``robot``)."""
        return estimate_fields(self, self.PARAMETER_NAMES, self.FLAG_NAMES, clear_flags)

    def stats(self) -> dict[str, int]:
        """Counters: states seen, samples used, rejections, scalar updates and every flag."""
        out = {
            "states": self.states,
            "samples": self.samples,
            "rejected": self.rejected,
            "updates": self.rls.updates,
        }
        out.update({f: int(self.counts.get(f, 0)) for f in self.FLAG_NAMES})
        return out


class TwilIdentifier(IdentifierCounters):
    """RLS identification of K5...K8 from joint states.

    Args:
        radius_m: Drive wheel radius r [m].
        half_track_m: Half the wheel track b [m].
        theta0: Initial (K5, K6, K7, K8) (default zeros).
        p0: Initial P of both estimators (scalar: P0 = p0 I).
        forgetting: Forgetting factor lambda (1.0 = thesis).
        guards: Guard thresholds.
        convergence: Convergence test.
        at: Where the quadratic regressors are evaluated (``midpoint`` or ``start``).
        right_joint, left_joint: Wheel joint names.

    Raises:
        ModelError: Non-positive geometry or bad RLS settings.
    """

    def __init__(
        self,
        radius_m: float,
        half_track_m: float,
        *,
        theta0: Sequence[float] | None = None,
        p0: float = 1e6,
        forgetting: float = 1.0,
        guards: GuardConfig | None = None,
        convergence: ConvergenceConfig | None = None,
        at: Literal["midpoint", "start"] = "midpoint",
        right_joint: str = RIGHT_WHEEL_JOINT,
        left_joint: str = LEFT_WHEEL_JOINT,
    ) -> None:
        if not (radius_m > 0 and half_track_m > 0):
            raise ModelError(
                f"wheel radius {radius_m} and half track {half_track_m} must be > 0",
                hint="read them from the URDF with twil_parameters_from_urdf",
            )
        t0 = np.zeros(4) if theta0 is None else np.asarray(theta0, dtype=np.float64)
        if t0.shape != (4,):
            raise ModelError("theta0 must be (K5, K6, K7, K8)", hint="give four initial values")
        self.radius_m = float(radius_m)
        self.half_track_m = float(half_track_m)
        self.linear = RecursiveLeastSquares(2, (t0[0], t0[2]), p0, forgetting)  # (K5, K7)
        self.angular = RecursiveLeastSquares(2, (t0[1], t0[3]), p0, forgetting)  # (K6, K8)
        self.guards = guards or GuardConfig()
        self.convergence = convergence or ConvergenceConfig()
        self.at = at
        self.right_joint = right_joint
        self.left_joint = left_joint
        self._index: tuple[tuple[str, ...], int, int] | None = None
        self.reset()

    @classmethod
    def from_parameters(cls, params: Any, **kwargs: Any) -> TwilIdentifier:
        """From a :class:`mobman.models.twil.TwilParameters` (r and b)."""
        return cls(params.radius_m, params.half_track_m, **kwargs)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all data: initial estimates, P0, zero counters."""
        self.linear.reset()
        self.angular.reset()
        self._prev: tuple[int, int, tuple[float, float]] | None = None  # (tick, stamp_ns, u)
        self._reset_counters()
        self._snapshot: FloatArray | None = None
        self._next_check = self.convergence.window

    def _flag(self, name: str) -> None:
        self.counts[name] += 1
        self._flags.add(name)

    def _wheels(self, names: Sequence[str]) -> tuple[int, int] | None:
        names_t = tuple(names)
        if self._index is not None and self._index[0] == names_t:
            return self._index[1], self._index[2]
        try:
            i_r, i_l = names_t.index(self.right_joint), names_t.index(self.left_joint)
        except ValueError:
            return None
        self._index = (names_t, i_r, i_l)
        return i_r, i_l

    # ------------------------------------------------------------------ data
    def update(self, state: JointStateLike) -> tuple[str, ...]:
        """Feed one joint state. Never raises on bad data.

        Returns:
            The flags this state raised (empty: it updated both estimators).
        """
        self.states += 1
        try:
            return self._update(state)
        except (TypeError, ValueError, IndexError, AttributeError, OverflowError):
            self._flag("malformed")
            self.rejected += 1
            self._prev = None
            return ("malformed",)

    def _update(self, state: JointStateLike) -> tuple[str, ...]:
        idx = self._wheels(state.names)
        if (
            idx is None
            or len(state.velocity) != len(state.names)
            or len(state.effort) != len(state.names)
        ):
            self._flag("malformed")
            self.rejected += 1
            return ("malformed",)
        i_r, i_l = idx
        tick, stamp = int(state.tick), int(state.stamp_ns)
        wr, wl = float(state.velocity[i_r]), float(state.velocity[i_l])
        tr, tl = float(state.effort[i_r]), float(state.effort[i_l])
        if not (
            math.isfinite(wr) and math.isfinite(wl) and math.isfinite(tr) and math.isfinite(tl)
        ):
            self._flag("nan")
            self.rejected += 1
            self._prev = None  # the chain of successive states is broken
            return ("nan",)
        prev = self._prev
        if prev is not None:
            if tick == prev[0] and stamp == prev[1]:
                self._flag("duplicate")
                self.rejected += 1
                return ("duplicate",)
            if tick <= prev[0] or stamp <= prev[1]:
                self._flag("stale")
                self.rejected += 1
                return ("stale",)
        u = wheel_speeds_to_u(wr, wl, self.radius_m, self.half_track_m)
        self.last_tick, self.last_stamp_ns = tick, stamp
        if prev is None:
            self._prev = (tick, stamp, u)
            return ()
        self._prev = (tick, stamp, u)
        if tick != prev[0] + 1:
            self._flag("gap")
            self.rejected += 1
            return ("gap",)
        period_s = (stamp - prev[1]) * 1e-9
        s = sample_from_states(prev[2], u, tr, tl, period_s, self.at)
        g = self.guards
        if abs(s.y1) > g.max_abs_v_dot or abs(s.y2) > g.max_abs_omega_dot:
            self._flag("outlier")
            self.rejected += 1
            return ("outlier",)
        raised: list[str] = []
        used = False
        if float(np.hypot(s.phi1[0], s.phi1[1])) >= g.min_phi_norm:
            self.linear.update(s.phi1, s.y1)
            used = True
        else:
            self._flag("unexciting_linear")
            raised.append("unexciting_linear")
        if float(np.hypot(s.phi2[0], s.phi2[1])) >= g.min_phi_norm:
            self.angular.update(s.phi2, s.y2)
            used = True
        else:
            self._flag("unexciting_angular")
            raised.append("unexciting_angular")
        if used:
            self.samples += 1
        else:
            self.rejected += 1
        self._check_convergence()
        return tuple(raised)

    def _check_convergence(self) -> None:
        n = min(self.linear.updates, self.angular.updates)
        if n < self._next_check:
            return
        self._next_check = n + self.convergence.window
        theta = self.values
        prev, self._snapshot = self._snapshot, theta
        if prev is None:
            return
        c = self.convergence
        scale = np.maximum(
            np.maximum(np.abs(theta), np.asarray(c.scale_floor, dtype=np.float64)), 1e-12
        )
        change_ok = bool(np.all(np.abs(theta - prev) / scale < c.max_relative_change))
        std_ok = bool(np.all(self.std / scale < c.max_relative_std))
        self.converged = change_ok and std_ok

    # ------------------------------------------------------------------ results
    @property
    def values(self) -> FloatArray:
        """(K5, K6, K7, K8)."""
        return np.array(
            [
                self.linear.theta[0],
                self.angular.theta[0],
                self.linear.theta[1],
                self.angular.theta[1],
            ]
        )

    @property
    def p_diagonal(self) -> FloatArray:
        """diag(P) in (K5, K6, K7, K8) order (what the thesis's Table 4 lists as covariance)."""
        a, b = np.diag(self.linear.P), np.diag(self.angular.P)
        return np.array([a[0], b[0], a[1], b[1]])

    @property
    def covariance(self) -> FloatArray:
        """diag(sigma^2 P) in (K5, K6, K7, K8) order (0 until each estimator has > 2 updates)."""
        a, b = np.diag(self.linear.covariance()), np.diag(self.angular.covariance())
        out = np.array([a[0], b[0], a[1], b[1]])
        return np.where(np.isfinite(out), out, 0.0)

    @property
    def std(self) -> FloatArray:
        """Standard deviations sqrt(diag(sigma^2 P)) (K5, K6, K7, K8)."""
        return np.sqrt(np.clip(self.covariance, 0.0, None))

    @property
    def noise_variance(self) -> tuple[float, float]:
        """sigma_hat^2 of the v_dot and omega_dot equations."""
        return self.linear.noise_variance, self.angular.noise_variance

    def estimate(self, clear_flags: bool = True) -> dict[str, Any]:
        """The fields of a ``mobman.msgs.ParameterEstimate`` (without ``robot``).

        Args:
            clear_flags: Clear the flags raised since the previous call.
        """
        return estimate_fields(self, PARAM_NAMES, FLAGS, clear_flags)

    def stats(self) -> dict[str, int]:
        """Counters: states seen, samples used, rejections, updates and every flag."""
        out = {
            "states": self.states,
            "samples": self.samples,
            "rejected": self.rejected,
            "updates_linear": self.linear.updates,
            "updates_angular": self.angular.updates,
        }
        out.update({f: int(self.counts.get(f, 0)) for f in FLAGS})
        return out


def run_offline(
    identifier: TwilIdentifier, states: Iterable[JointStateLike], history_every: int = 0
) -> list[dict[str, Any]]:
    """Feed ``states`` in order.

    Return a history of (tick, values, p_diagonal, covariance) every ``history_every`` states (0 =
    none). The same calls the on-line service makes.
    """
    history: list[dict[str, Any]] = []
    for i, state in enumerate(states):
        identifier.update(state)
        if history_every and (i + 1) % history_every == 0:
            history.append(_history_row(identifier))
    return history


def _history_row(identifier: TwilIdentifier) -> dict[str, Any]:
    return {
        "tick": identifier.last_tick,
        "t_s": identifier.last_stamp_ns * 1e-9,
        "values": identifier.values.tolist(),
        "p_diagonal": identifier.p_diagonal.tolist(),
        "covariance": identifier.covariance.tolist(),
    }
