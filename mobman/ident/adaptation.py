"""The adaptation gate: when may identified parameters replace a controller's model constants?

The parameters are K5...K8 of the base (``TwilIdentifier``) or, #18, a payload at the WAM's tool
(``PayloadIdentifier``: mass and centre of mass; :data:`GATEABLE`).

Thesis Fig. 75 closes the loop identification → controller: the estimates of the RLS identifier
(:class:`mobman.ident.estimator.TwilIdentifier`, published as ``ParameterEstimate``) are handed to
the linearizing / backstepping controller, whose G and f(u) (195) then use them. Handing over a
poor estimate would make the controller worse than its nominal model, so an estimate passes the
gate only when all of these hold (each in :class:`AdaptConfig`):

1. **converged** — the identifier's own flag (``ParameterEstimate.converged``: relative change
   over one window and relative sigma^2 P below its thresholds), if ``require_converged``;
2. **covariance** — every gated parameter has sqrt(cov_i) <= ``max_relative_std`` * s_i, with the
   scale s_i = max(|theta_i|, ``scale_floor_i``). The floor matters for parameters whose true
   value is near zero (K5 of the Twil is ~1e-3): there a relative test can never pass, and the
   floor says which absolute uncertainty is harmless;
3. **stability** (this gate's own test, on top of the identifier's) — the last
   ``stable_estimates`` estimates that passed 1-2 span, per parameter, at most
   ``max_relative_change`` * s_i (max - min), i.e. the estimates have stopped moving over
   ``stable_estimates`` publication periods, not only over the identifier's window;
4. **worth it** — the candidate (the newest estimate) differs from the values last pushed by
   more than ``min_relative_update`` * s_i in some parameter (hysteresis: no stream of
   set_parameters for changes in the noise). The first push always passes this test.

Pure Python/numpy: no bus. The service (``services/adapt``) feeds estimates with :meth:`offer`
and calls :meth:`AdaptationGate.pushed` once the controller accepted the values.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

from mobman.errors import ConfigError

__all__ = [
    "AdaptConfig",
    "GateDecision",
    "AdaptationGate",
    "controller_parameters",
    "GATEABLE",
    "PAYLOAD_COM",
    "PAYLOAD_MASS",
]

#: Estimate names → controller parameter names (``linearizing``, ``nonsmooth_backstepping``).
PARAMETER_OF: dict[str, str] = {"K5": "k5", "K6": "k6", "K7": "k7", "K8": "k8"}
#: The payload identifier's estimate names (:data:`mobman.ident.payload.PAYLOAD_NAMES`): the mass
#: → ``payload_mass_kg``, the COM's three components → ``payload_com_in_tool_m`` (one vector), the
#: parameters of every arm controller (computed torque) and of the scheduled base controllers
#: (K(q_arm) with the payload at the tool, #18).
PAYLOAD_MASS = "payload_mass_kg"
PAYLOAD_COM = ("payload_com_x_in_tool_m", "payload_com_y_in_tool_m", "payload_com_z_in_tool_m")
#: The chassis's inertial parameters (#18, :mod:`mobman.ident.base_inertia`), pushed as they are named.
CHASSIS = ("chassis_mass_kg", "chassis_inertia_kgm2")
GATEABLE: tuple[str, ...] = (*PARAMETER_OF, PAYLOAD_MASS, *PAYLOAD_COM, *CHASSIS)


@dataclass(frozen=True)
class AdaptConfig:
    """Thresholds of the gate (module docstring, tests 1-4).

    Attributes:
        parameters: Estimate names handed to the controller (K5...K8, or the payload's mass
            with its three COM components; :data:`GATEABLE`).
        require_converged: Test 1 (the identifier's converged flag).
        max_relative_std: Test 2, largest sqrt(cov_i) / s_i.
        scale_floor: Per-name floor of the scale s_i (same units as the parameter); missing = 0.
        stable_estimates: Test 3, number of consecutive passing estimates compared (>= 1).
        max_relative_change: Test 3, largest (max - min) / s_i over them.
        min_relative_update: Test 4, smallest change vs the last push worth a new push.
    """

    parameters: tuple[str, ...] = ("K5", "K6", "K7", "K8")
    require_converged: bool = True
    max_relative_std: float = 0.03
    scale_floor: dict[str, float] = field(default_factory=lambda: {"K5": 0.05, "K6": 0.05})
    stable_estimates: int = 5
    max_relative_change: float = 0.02
    min_relative_update: float = 0.02

    def __post_init__(self) -> None:
        for name in self.parameters:
            if name not in GATEABLE:
                raise ConfigError("adapt.parameters", "names among " + ", ".join(GATEABLE), name)
        gated_com = [n for n in PAYLOAD_COM if n in self.parameters]
        if gated_com and (len(gated_com) != 3 or PAYLOAD_MASS not in self.parameters):
            raise ConfigError(
                "adapt.parameters",
                "the payload as payload_mass_kg with all three payload_com_*_in_tool_m",
                list(self.parameters),
            )
        if self.stable_estimates < 1:
            raise ConfigError("adapt.stable_estimates", "an integer >= 1", self.stable_estimates)
        for key in ("max_relative_std", "max_relative_change", "min_relative_update"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"adapt.{key}", "a finite number >= 0", value)
        for name, value in self.scale_floor.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"adapt.scale_floor.{name}", "a finite number >= 0", value)


@dataclass(frozen=True)
class GateDecision:
    """The gate's answer to one estimate.

    Attributes:
        push: Whether to hand ``parameters`` to the controller now.
        reason: Which test failed (``not_converged``, ``covariance``, ``unstable``, ``no_change``,
            ``missing``) or ``ok``.
        parameters: Estimate name → value (the candidate; empty when a test before 4 failed).
        relative_std: Per gated name sqrt(cov_i) / s_i.
        relative_spread: Per gated name (max - min) / s_i over the stability window (empty until full).
    """

    push: bool
    reason: str
    parameters: dict[str, float] = field(default_factory=dict)
    relative_std: dict[str, float] = field(default_factory=dict)
    relative_spread: dict[str, float] = field(default_factory=dict)


def controller_parameters(values: dict[str, float]) -> dict[str, float | tuple[float, ...]]:
    """Estimate names → the controller's parameters.

    K5...K8 → k5...k8; ``payload_mass_kg``, ``chassis_mass_kg`` and ``chassis_inertia_kgm2`` stay; the three ``payload_com_*_in_tool_m`` → one
    ``payload_com_in_tool_m`` (x, y, z) [m].

    Args:
        values: Estimate name → value (the gate's candidate).
    """
    out: dict[str, float | tuple[float, ...]] = {
        PARAMETER_OF[k]: float(v) for k, v in values.items() if k in PARAMETER_OF
    }
    for name in CHASSIS:
        if name in values:
            out[name] = float(values[name])
    if PAYLOAD_MASS in values:
        out[PAYLOAD_MASS] = float(values[PAYLOAD_MASS])
    if all(n in values for n in PAYLOAD_COM):
        out["payload_com_in_tool_m"] = tuple(float(values[n]) for n in PAYLOAD_COM)
    return out


class AdaptationGate:
    """Decides, estimate by estimate, when to push new K's (module docstring)."""

    def __init__(self, config: AdaptConfig | None = None) -> None:
        self.config = config or AdaptConfig()
        self._window: deque[dict[str, float]] = deque(maxlen=self.config.stable_estimates)
        self.last_pushed: dict[str, float] | None = None
        self.offered = 0
        self.passed = 0

    def _scale(self, name: str, value: float) -> float:
        return max(abs(value), self.config.scale_floor.get(name, 0.0), 1e-300)

    def offer(
        self,
        names: Sequence[str],
        values: Sequence[float],
        covariance: Sequence[float],
        converged: bool,
    ) -> GateDecision:
        """Judge one estimate (the fields of a ``ParameterEstimate``)."""
        c = self.config
        self.offered += 1
        where = {n: i for i, n in enumerate(names)}
        if (
            any(n not in where for n in c.parameters)
            or len(values) != len(names)
            or len(covariance) != len(names)
        ):
            self._window.clear()
            return GateDecision(False, "missing")
        theta = {n: float(values[where[n]]) for n in c.parameters}
        if not all(math.isfinite(v) for v in theta.values()):
            self._window.clear()
            return GateDecision(False, "missing")
        rel_std = {
            n: math.sqrt(max(float(covariance[where[n]]), 0.0)) / self._scale(n, theta[n])
            for n in c.parameters
        }
        if c.require_converged and not converged:
            self._window.clear()
            return GateDecision(False, "not_converged", relative_std=rel_std)
        if any(not (r <= c.max_relative_std) for r in rel_std.values()):
            self._window.clear()
            return GateDecision(False, "covariance", relative_std=rel_std)
        self._window.append(theta)
        if len(self._window) < c.stable_estimates:
            return GateDecision(False, "unstable", relative_std=rel_std)
        spread = {
            n: (max(w[n] for w in self._window) - min(w[n] for w in self._window))
            / self._scale(n, theta[n])
            for n in c.parameters
        }
        if any(s > c.max_relative_change for s in spread.values()):
            return GateDecision(False, "unstable", relative_std=rel_std, relative_spread=spread)
        self.passed += 1
        if self.last_pushed is not None and all(
            abs(theta[n] - self.last_pushed[n]) <= c.min_relative_update * self._scale(n, theta[n])
            for n in c.parameters
        ):
            return GateDecision(False, "no_change", theta, rel_std, spread)
        return GateDecision(True, "ok", theta, rel_std, spread)

    def pushed(self, parameters: dict[str, float]) -> None:
        """Record that the controller accepted ``parameters`` (estimate names)."""
        self.last_pushed = dict(parameters)

    def reset(self) -> None:
        """Forget the stability window and the last push."""
        self._window.clear()
        self.last_pushed = None
