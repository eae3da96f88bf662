"""On-line identification of the base's inertial parameters while the arm moves (#18, extension).

What stays constant while the WAM moves on the Twil is the chassis (the root body of
:class:`mobman.models.whole_body_dynamics.WholeBodyModel`: the base with everything rigid on it)
and the payload at the tool; K5…K8 are functions of the arm's pose and cannot be estimated as
constants. The whole-body equation H(q) u̇ + f(q, u) = G τ (86), (121)–(123) extended to the arm,
is linear in the bodies' inertial parameters (Pinocchio's joint-torque regressor R(q, ν, ν̇),
projected on the admissible velocities, ν = S_ν u):

    G τ − S_νᵀ RNEA_known(q, ν, ν̇) = S_νᵀ R_chassis Ψ (m_c, I_c)ᵀ + S_νᵀ R_7 θ_payload   (9 rows)

with RNEA_known the model with the chassis's inertia zeroed and no payload, R_chassis the root
body's 10 columns and Ψ (10 × 2) the chassis's dynamic parameters as affine in its mass m_c [kg]
and yaw inertia about its centre of mass I_c [kg·m²] (the centre of mass and the shape of the
rotational inertia stay the URDF's: :meth:`WholeBodyModel.with_chassis`), R_7 joint 7's 10
columns and θ_payload the payload's 10 parameters in joint 7's frame (as
:mod:`mobman.ident.payload`). The two base rows (v, ω) carry the chassis; the seven arm rows the
payload, and with the base moving the whole-body model's arm rows are right where the fixed-base
payload identifier's are not. The arm's contribution to the base rows (its reaction H_ba q̈_a and
velocity terms) is in RNEA_known at the measured q_a, q̇_a, q̈_a. Each of the 9 rows is one scalar
update of one RLS (:class:`mobman.ident.rls.RecursiveLeastSquares`, eqs. 253–256) of 12 unknowns.

A sample is two successive ticks k−1, k of both robots' joint states (``twil``: the drive wheels,
``wam``: the seven joints): u = (v, ω, q̇_a) at k−1 from the wheel rates (v = r (φ̇_r + φ̇_l) / 2,
ω = r (φ̇_r − φ̇_l) / 2b, (115)–(116)), u̇ = (u_k − u_{k−1}) / Δt, q_a at k−1, and τ the efforts
reported at k (applied from k−1 to k). The base's pose does not enter (planar ground). The model
holds while the wheels roll without slipping.

Reported: ``chassis_mass_kg``, ``chassis_inertia_kgm2`` and the payload as a point mass
(``payload_mass_kg``, ``payload_com_{x,y,z}_in_tool_m``). Guards: the state guards of
:mod:`mobman.ident.estimator` (``STATE_FLAGS``) and ``unpaired`` (a wheel state without the arm's
states of the same two ticks, or the other way round, is not used). Convergence: every
``window`` samples the chassis's two parameters are compared with those ``window`` samples
before; converged when both moved less than ``max_relative_change`` and sqrt(σ² P) of both is
below ``max_relative_std`` (relative to the value).

Pure numpy / Pinocchio.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mobman.ident.estimator import STATE_FLAGS, CountedIdentifier, TickPairing
from mobman.ident.payload import PAYLOAD_NAMES
from mobman.ident.rls import RecursiveLeastSquares
from mobman.models.payload import LINK7_JOINT, payload_from_parameters
from mobman.models.twil import ARM_JOINTS, LEFT_WHEEL_JOINT, RIGHT_WHEEL_JOINT

FloatArray = NDArray[np.float64]

__all__ = [
    "BASE_INERTIA_FLAGS",
    "BASE_INERTIA_NAMES",
    "CHASSIS_NAMES",
    "BaseInertiaConvergence",
    "BaseInertiaIdentifier",
]

#: The chassis's parameters (controller parameters of the same names).
CHASSIS_NAMES: tuple[str, ...] = ("chassis_mass_kg", "chassis_inertia_kgm2")
#: Names of the published estimate (``ParameterEstimate.names``).
BASE_INERTIA_NAMES: tuple[str, ...] = (*CHASSIS_NAMES, *PAYLOAD_NAMES)
BASE_INERTIA_FLAGS: tuple[str, ...] = (*STATE_FLAGS, "unpaired", "limit", "slow", "model")
N_PARAMS = 12
#: States of one robot kept while waiting for the other's state of the same tick (10 s at 1 kHz).
_KEEP = 10_000


@dataclass(frozen=True)
class BaseInertiaConvergence:
    """Convergence test of the base-inertia identifier (module docstring).

    Attributes:
        window: Samples between compared estimates.
        max_relative_change: Largest change of m_c and of I_c over one window, relative to them.
        max_relative_std: Largest sqrt(σ² P) / value of m_c and of I_c.
    """

    window: int = 500
    max_relative_change: float = 0.01
    max_relative_std: float = 0.03


class BaseInertiaIdentifier(CountedIdentifier):
    """RLS identification of the chassis (m_c, I_c) and the payload on the whole robot.

    Feed the base's joint states with :meth:`update` and the arm's with :meth:`update_arm`, in
    any interleaving (module docstring).

    Args:
        model: The whole-body model (:class:`mobman.models.whole_body_dynamics.WholeBodyModel`
            of ``robots/twil_wam.urdf``, no payload); its chassis gives the centre of mass and
            the shape of the rotational inertia. Default that one.
        p0: Initial P = p0 I.
        forgetting: RLS forgetting factor λ (1 = none).
        max_abs_acceleration: Outlier bound on |u̇| [m/s², rad/s²].
        min_speed_m_s: The two base rows of a sample are used only while the base drives at
            least this fast [m/s], forward or backward (the arm rows always): the simulator's
            castor swivels, and only a castor trailing the motion is (to its 0.04 kg) the aligned,
            locked castor of the model; a base holding its pose against the arm's reaction
            keeps its castor turning (flag ``slow``, the sample's arm rows still used).
        limit_margin_rad: A sample with an arm joint this close to its position limit [rad] is
            not used (``limit``: the limit's constraint force is not in the effort state).
        residual_guard: After ``residual_warmup`` samples with base rows, a sample whose base
            rows' prediction error (y_b − Φ_b θ̂, in N and N·m) exceeds ``residual_guard`` × the
            running mean of the accepted ones has its base rows left out (flag ``model``; the arm
            rows still used): the planar model does not hold there. Measured on ``adaptive
            --world twil_wam``: the estimate was within 0.1 % / 3.6 % of the chassis's mass /
            yaw inertia 1.5 s into the approach, then driven to −24 kg when the arm swung to its
            folded ``home`` pose (the base pitching on its wheels: not in the model, not in the
            joint states); with the guard it ends at 20.56 kg / 0.541 kg·m² (URDF 20.60 /
            0.534). ``inf``: no guard.
        residual_warmup: Samples with base rows before the guard acts.
        convergence: Convergence test.
    """

    PARAMETER_NAMES = BASE_INERTIA_NAMES
    FLAG_NAMES = BASE_INERTIA_FLAGS

    def __init__(
        self,
        model: Any = None,
        *,
        p0: float = 1e3,
        forgetting: float = 1.0,
        max_abs_acceleration: float = 500.0,
        min_speed_m_s: float = 0.05,
        limit_margin_rad: float = 0.02,
        residual_guard: float = 10.0,
        residual_warmup: int = 500,
        convergence: BaseInertiaConvergence | None = None,
    ) -> None:
        if model is None:
            from mobman.models.whole_body_dynamics import WholeBodyModel

            model = WholeBodyModel()
        self.whole_body = model
        chassis = model.model.inertias[1]
        com = np.array(chassis.lever, dtype=np.float64)
        shape = np.array(chassis.inertia, dtype=np.float64) / float(chassis.inertia[2, 2])
        #: Ψ (10, 2): the chassis's dynamic parameters per unit mass and per unit yaw inertia.
        self.chassis_basis = np.column_stack(
            [
                pin.Inertia(1.0, com, np.zeros((3, 3))).toDynamicParameters(),
                pin.Inertia(0.0, com, shape).toDynamicParameters(),
            ]
        )
        known = model.model.copy()
        known.inertias[1] = pin.Inertia(0.0, com, np.zeros((3, 3)))
        self.known = known
        self.data = known.createData()
        self._s_nu = model.velocity_selection
        self._g = model.input_matrix
        j7 = known.getJointId(LINK7_JOINT)
        self._cols7 = slice(10 * (j7 - 1), 10 * j7)
        self.radius_m = float(model.wheel_radius_m)
        self.half_track_m = float(model.half_track_m)
        self.rls = RecursiveLeastSquares(N_PARAMS, None, p0, forgetting)
        self.max_abs_acceleration = float(max_abs_acceleration)
        self.min_speed_m_s = float(min_speed_m_s)
        self.residual_guard = float(residual_guard)
        self.residual_warmup = int(residual_warmup)
        arm_q = [known.joints[known.getJointId(j)].idx_q for j in ARM_JOINTS]
        #: Arm positions [rad] outside which a sample is rejected (``limit``).
        self.lower_rad = np.asarray(known.lowerPositionLimit, dtype=np.float64)[arm_q] + float(
            limit_margin_rad
        )
        self.upper_rad = np.asarray(known.upperPositionLimit, dtype=np.float64)[arm_q] - float(
            limit_margin_rad
        )
        self.convergence = convergence or BaseInertiaConvergence()
        self._base_index: tuple[tuple[str, ...], list[int]] | None = None
        self._arm_index: tuple[tuple[str, ...], list[int]] | None = None
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all data: θ = 0, P = P0, zero counters."""
        self.rls.reset()
        self._prev: tuple[int, int, FloatArray, FloatArray, FloatArray] | None = None
        #: Wheel states waiting for the arm state of their tick.
        self._pairing: TickPairing[
            tuple[int, FloatArray, FloatArray, FloatArray],
            tuple[int, FloatArray, FloatArray, FloatArray],
        ] = TickPairing(_KEEP)
        self._reset_counters()
        self.base_samples = 0
        #: Running mean of the accepted base rows' |prediction error| (N, N·m).
        self.base_residual = np.zeros(2)
        self._snapshot: FloatArray | None = None
        self._next_check = self.convergence.window

    @staticmethod
    def _order(
        cache: tuple[tuple[str, ...], list[int]] | None,
        names: Sequence[str],
        joints: Sequence[str],
    ) -> tuple[tuple[str, ...], list[int]] | None:
        key = tuple(names)
        if cache is not None and cache[0] == key:
            return cache
        try:
            return key, [key.index(j) for j in joints]
        except ValueError:
            return None

    @staticmethod
    def _read(state: Any, order: list[int]) -> tuple[FloatArray, FloatArray, FloatArray]:
        return (
            np.array([state.position[i] for i in order], dtype=np.float64),
            np.array([state.velocity[i] for i in order], dtype=np.float64),
            np.array([state.effort[i] for i in order], dtype=np.float64),
        )

    # ------------------------------------------------------------------ data
    def regression(
        self,
        q_arm_rad: FloatArray,
        u: FloatArray,
        u_dot: FloatArray,
        tau: FloatArray,
    ) -> tuple[FloatArray, FloatArray]:
        """(Φ (9, 12), y (9,)) of y = Φ θ at one sample (module docstring).

        Args:
            q_arm_rad: Arm joint angles (7,) [rad].
            u: (v [m/s], ω [rad/s], q̇_1..7 [rad/s]) (9,).
            u_dot: Its derivative (9,) [m/s², rad/s²].
            tau: (τ_right, τ_left, τ_1..7) [N·m] (9,).
        """
        q = self.whole_body.configuration((0.0, 0.0, 0.0), q_arm_rad)
        nu, nu_dot = self._s_nu @ u, self._s_nu @ u_dot
        known = pin.rnea(self.known, self.data, q, nu, nu_dot)
        full = pin.computeJointTorqueRegressor(self.known, self.data, q, nu, nu_dot)
        reduced = self._s_nu.T @ full
        phi = np.hstack([reduced[:, :10] @ self.chassis_basis, reduced[:, self._cols7]])
        y = self._g @ tau - self._s_nu.T @ known
        return cast("FloatArray", phi), cast("FloatArray", y)

    def sample(
        self,
        q_arm_rad: FloatArray,
        u: FloatArray,
        u_dot: FloatArray,
        tau: FloatArray,
        base_rows: bool = True,
    ) -> None:
        """One sample: 9 (7 without ``base_rows``) scalar RLS updates (arguments as :meth:`regression`)."""
        phi, y = self.regression(q_arm_rad, u, u_dot, tau)
        if base_rows:
            err = np.abs(y[:2] - phi[:2] @ self.rls.theta)
            if self.base_samples >= self.residual_warmup and np.any(
                err > self.residual_guard * np.maximum(self.base_residual, 1e-9)
            ):
                base_rows = False
                self.counts["model"] += 1
                self._flags.add("model")
            else:
                self.base_samples += 1
                self.base_residual += (err - self.base_residual) / min(self.base_samples, 1000)
        first = 0 if base_rows else 2
        self._block_update(phi[first:], y[first:])
        self.samples += 1
        self._check_convergence()

    def _block_update(self, phi: FloatArray, y: FloatArray) -> None:
        """The rows' scalar RLS updates (253)–(256) as one block (one solve instead of a loop).

        With λ = 1 the same θ, P and loss as the rows one by one (the loss is the sum of the
        normalised innovations, eᵀ S⁻¹ e); with λ < 1 each row forgets λ, so the block λ^rows.
        """
        rls = self.rls
        rows = phi.shape[0]
        lam = rls.forgetting**rows
        pphi = rls.P @ phi.T
        innovation = lam * np.eye(rows) + phi @ pphi
        err = y - phi @ rls.theta
        gain = np.linalg.solve(innovation, pphi.T).T
        rls.theta = rls.theta + gain @ err
        p_new = (rls.P - gain @ pphi.T) / lam
        rls.P = 0.5 * (p_new + p_new.T)
        rls.loss = lam * rls.loss + float(err @ np.linalg.solve(innovation, err)) * lam
        rls.updates += rows

    def update_arm(self, state: Any) -> tuple[str, ...]:
        """Feed one of the arm's joint states (``wam``). Never raises on bad data."""
        try:
            index = self._order(self._arm_index, state.names, ARM_JOINTS)
            if index is None:
                return self._flag("malformed")
            self._arm_index = index
            q, qd, tau = self._read(state, index[1])
            if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(tau).all()):
                return self._flag("nan")
            self._pairing.offer(int(state.tick), (int(state.stamp_ns), q, qd, tau))
            return self._drain()
        except (TypeError, ValueError, IndexError, AttributeError, OverflowError):
            return self._flag("malformed")

    def update(self, state: Any) -> tuple[str, ...]:
        """Feed one of the base's joint states (``twil``). Never raises on bad data.

        Returns:
            The flags this state raised (empty: it was used, started a chain or waits for the
            arm's state of its tick).
        """
        self.states += 1
        try:
            index = self._order(
                self._base_index, state.names, (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT)
            )
            if index is None:
                self._prev = None
                return self._flag("malformed")
            self._base_index = index
            phi, phid, tau = self._read(state, index[1])
            if not (np.isfinite(phid).all() and np.isfinite(tau).all()):
                self._prev = None
                return self._flag("nan")
            for _ in range(
                self._pairing.wait(int(state.tick), (int(state.stamp_ns), phi, phid, tau))
            ):
                self._prev = None
                self._flag("unpaired")
            return self._drain()
        except (TypeError, ValueError, IndexError, AttributeError, OverflowError):
            self._prev = None
            return self._flag("malformed")

    def _drain(self) -> tuple[str, ...]:
        """Use every waiting wheel state whose arm state has come, in tick order."""
        flags: tuple[str, ...] = ()
        for tick, (stamp, _, phid, tau_w), arm in self._pairing.pairs():
            if arm is None:  # a later arm state came: this tick's never will
                self._prev = None
                flags += self._flag("unpaired")
            else:
                flags += self._chain(tick, stamp, phid, tau_w, arm[1], arm[2], arm[3])
        return flags

    def _chain(
        self,
        tick: int,
        stamp: int,
        phid: FloatArray,
        tau_w: FloatArray,
        q: FloatArray,
        qd: FloatArray,
        tau_a: FloatArray,
    ) -> tuple[str, ...]:
        r, b = self.radius_m, self.half_track_m
        u = np.concatenate(
            [[r * (phid[0] + phid[1]) / 2.0, r * (phid[0] - phid[1]) / (2.0 * b)], qd]
        )
        prev, flags = self._link((tick, stamp, q, u, tau_w))
        if prev is None:
            return flags
        u_dot = (u - prev[3]) / ((stamp - prev[1]) * 1e-9)
        if float(np.abs(u_dot).max()) > self.max_abs_acceleration:
            return self._flag("outlier")
        if self._near_limit(prev[2]) or self._near_limit(q):
            return self._flag("limit")
        moving = bool(abs(prev[3][0]) >= self.min_speed_m_s)
        self.sample(prev[2], prev[3], u_dot, np.concatenate([tau_w, tau_a]), moving)
        if not moving:
            self.counts["slow"] += 1
            self._flags.add("slow")
            return ("slow",)
        return ()

    def _near_limit(self, q: FloatArray) -> bool:
        return bool(np.any(q < self.lower_rad) or np.any(q > self.upper_rad))

    def _check_convergence(self) -> None:
        if self.samples < self._next_check:
            return
        self._next_check = self.samples + self.convergence.window
        now = self.rls.theta[:2].copy()
        before, self._snapshot = self._snapshot, now
        if before is None or self.rls.updates <= N_PARAMS:
            return
        c = self.convergence
        scale = np.maximum(np.abs(now), 1e-9)
        std = np.sqrt(np.clip(np.diag(self.rls.covariance())[:2], 0.0, None))
        self.converged = bool(
            np.all(np.abs(now - before) < c.max_relative_change * scale)
            and np.all(std < c.max_relative_std * scale)
        )

    # ------------------------------------------------------------------ results
    @property
    def values(self) -> FloatArray:
        """(m_c [kg], I_c [kg·m²], payload mass [kg], payload COM (3,) [m] in the tool frame)."""
        p = payload_from_parameters(self.rls.theta[2:])
        return np.array([self.rls.theta[0], self.rls.theta[1], p.mass_kg, *p.com_in_tool_m])

    @property
    def covariance(self) -> FloatArray:
        """Diag σ² P of the chassis's two parameters and the payload's mass; the COM's as 0.

        0 for all until there are more scalar updates than parameters.
        """
        if self.rls.updates <= N_PARAMS:
            return np.zeros(len(BASE_INERTIA_NAMES))
        d = np.diag(self.rls.covariance())
        out = np.zeros(len(BASE_INERTIA_NAMES))
        out[:3] = d[:3]
        return cast("FloatArray", np.where(np.isfinite(out), np.clip(out, 0.0, None), 0.0))
