"""On-line identification of a payload at the WAM's tool by recursive least squares.

The arm's known model (Pinocchio, ``robots/wam.urdf``, no payload) gives τ_model = RNEA(q, q̇, q̈).
A payload rigidly fixed to link 7 adds torques linear in its 10 inertial parameters θ (in joint
7's frame, Pinocchio's order m, m·c, I about joint 7's origin, :mod:`mobman.models.payload`):

    τ_measured − RNEA_known(q, q̇, q̈) = Y_7(q, q̇, q̈) θ

with Y_7 the last 10 columns of Pinocchio's joint-torque regressor
(``pin.computeJointTorqueRegressor``). Each of the 7 rows is one scalar RLS update
(:class:`mobman.ident.rls.RecursiveLeastSquares`, eqs. 253–256).

The sample of two successive joint states k−1, k (one control tick, the simulator's one physics
step): q = q_{k−1}, q̇ = q̇_{k−1}, q̈ = (q̇_k − q̇_{k−1}) / Δt and τ = the effort state k reports
(the effort applied from k−1 to k). That is PyBullet's semi-implicit Euler step exactly, so the
equation holds to round-off in simulation. The fixed-base model holds on a base that does not
move (world ``wam``).

On a moving base (``twil_wam``; ``floating_base``, :class:`mobman.models.floating_base.
FloatingBaseArm`): RNEA_known and Y_7 are the arm rows of the Twil+WAM on a free-flyer root, given
the chassis's 6-DOF motion from its base states (:meth:`PayloadIdentifier.update_base`,
``mobman.msgs.BaseState``): the pose and body twist of k−1 and the acceleration from the
world-frame velocities of k−1 and k. Each joint state waits for the base state of its tick
(``unpaired``: it never came). Measured (#18, 4 kg, the excitation of ``mobman scenario payload
--world twil_wam``): with the fixed-base model the true payload left 0.3-0.9 N·m rms of residual
on joints 1-3 (the chassis pitching and rolling on its wheels and castor), and the estimate's
centre of mass was 0.43-0.47 mm off on line (0.69 mm in a batch fit of one recorded excitation).

Reported: the payload as a point mass, mass m and centre of mass m·c / m in the tool frame
(:func:`mobman.models.payload.payload_from_parameters`); the rotational parameters are estimated
too (they are in the equation) but not reported.

Guards, as :class:`mobman.ident.estimator.TwilIdentifier`'s: ``malformed``, ``nan``,
``duplicate``, ``stale``, ``gap`` and ``outlier`` (|q̈| > ``max_abs_qdd_rad_s2``); and ``limit``:
a sample with a joint within ``limit_margin_rad`` of its position limit (the model's) at k−1 or k
is not used, because the simulator's limit constraint then pushes the joint with a force the
effort state does not report. Measured (#18): with a 4 kg payload unknown to computed torque the
wrist (D_77 = 1e-4 kg·m² without it, so Kp·D_77 = 0.0025 N·m/rad of feedback against ~2 N·m of
gravity) fell onto its limits during the excitation, and those samples biased the estimate to
3.90 kg and 2.9 mm off (2.5 %): enough to leave 2.4 rad of wrist error under the pushed model.
Convergence: every ``window`` samples the mass and COM are compared with those of ``window``
samples before; converged when the mass moved less than ``max_relative_change`` · m, the COM
less than ``max_com_change_m``, and sqrt(σ² P) of m below ``max_relative_std`` · m.

Pure numpy / Pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from mobman.ident.estimator import STATE_FLAGS, CountedIdentifier, TickPairing
from mobman.ident.rls import RecursiveLeastSquares
from mobman.models.floating_base import FloatingBaseArm, base_acceleration, base_twist
from mobman.models.payload import Payload, payload_from_parameters

FloatArray = NDArray[np.float64]

__all__ = [
    "PayloadConvergence",
    "PayloadIdentifier",
    "PAYLOAD_NAMES",
    "PAYLOAD_FLAGS",
    "WAM_JOINTS",
]

WAM_JOINTS: tuple[str, ...] = tuple(f"wam_joint_{i}" for i in range(1, 8))
#: Names of the published estimate (``ParameterEstimate.names``).
PAYLOAD_NAMES: tuple[str, ...] = (
    "payload_mass_kg",
    "payload_com_x_in_tool_m",
    "payload_com_y_in_tool_m",
    "payload_com_z_in_tool_m",
)
PAYLOAD_FLAGS: tuple[str, ...] = (*STATE_FLAGS, "limit", "unpaired")
N_PARAMS = 10
#: A base state as kept: (stamp [ns], position [m], orientation (x, y, z, w), v_w [m/s], ω_w [rad/s]).
BaseMotion = tuple[int, tuple[float, ...], tuple[float, ...], FloatArray, FloatArray]


@dataclass(frozen=True)
class PayloadConvergence:
    """Convergence test of the payload identifier (module docstring).

    Attributes:
        window: Samples between compared estimates.
        max_relative_change: Largest change of the mass over one window, relative to it.
        max_com_change_m: Largest change of the COM over one window [m].
        max_relative_std: Largest sqrt(σ² P_mm) / m.
        min_mass_kg: Below this mass [kg] the relative tests use it as the scale.
    """

    window: int = 500
    max_relative_change: float = 0.005
    max_com_change_m: float = 0.001
    max_relative_std: float = 0.01
    min_mass_kg: float = 0.1


class PayloadIdentifier(CountedIdentifier):
    """RLS identification of a payload at the WAM's tool from joint states (module docstring).

    Args:
        model: Pinocchio model of the known arm (no payload), world = mount, gravity set
            (:class:`mobman.models.wam_pinocchio.WamPinocchioModel`'s ``model``); default that one.
        joints: Joint names in the model's order.
        p0: Initial P = p0 I.
        forgetting: RLS forgetting factor λ (1 = none).
        max_abs_qdd_rad_s2: Outlier bound on |q̈| [rad/s²].
        limit_margin_rad: A sample with a joint this close to its position limit [rad] (the
            model's limits) is rejected (``limit``; module docstring). ``inf`` rejects nothing.
        convergence: Convergence test.
        robot: Robot name (the estimate's).
    """

    PARAMETER_NAMES = PAYLOAD_NAMES
    FLAG_NAMES = PAYLOAD_FLAGS

    def __init__(
        self,
        model: pin.Model | None = None,
        *,
        joints: Sequence[str] = WAM_JOINTS,
        p0: float = 1e3,
        forgetting: float = 1.0,
        max_abs_qdd_rad_s2: float = 500.0,
        convergence: PayloadConvergence | None = None,
        limit_margin_rad: float = 0.02,
        floating_base: FloatingBaseArm | None = None,
    ) -> None:
        if model is None:
            from mobman.models.wam_pinocchio import WamPinocchioModel

            model = WamPinocchioModel().model
        self.model = model
        self.data = model.createData()
        self.joints = tuple(joints)
        self.rls = RecursiveLeastSquares(N_PARAMS, None, p0, forgetting)
        self.max_abs_qdd_rad_s2 = float(max_abs_qdd_rad_s2)
        self.limit_margin_rad = float(limit_margin_rad)
        margin = self.limit_margin_rad if math.isfinite(self.limit_margin_rad) else -math.inf
        #: Positions [rad] outside which a sample is rejected (``limit``).
        self.lower_rad = np.asarray(model.lowerPositionLimit, dtype=np.float64) + margin
        self.upper_rad = np.asarray(model.upperPositionLimit, dtype=np.float64) - margin
        self.convergence = convergence or PayloadConvergence()
        #: The arm on its moving chassis (None: the fixed-base ``model``); with it, every joint
        #: state waits for the base state of its tick (:meth:`update_base`).
        self.floating_base = floating_base
        self._index: tuple[tuple[str, ...], list[int]] | None = None
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all data: θ = 0, P = P0, zero counters."""
        self.rls.reset()
        self._prev: tuple[int, int, FloatArray, FloatArray, BaseMotion | None] | None = None
        #: Arm states waiting for the base state of their tick (with :attr:`floating_base`).
        self._pairing: TickPairing[tuple[int, FloatArray, FloatArray, FloatArray], BaseMotion] = (
            TickPairing()
        )
        self._reset_counters()
        self._snapshot: Payload | None = None
        self._next_check = self.convergence.window

    def _order(self, names: Sequence[str]) -> list[int] | None:
        key = tuple(names)
        if self._index is not None and self._index[0] == key:
            return self._index[1]
        try:
            order = [key.index(j) for j in self.joints]
        except ValueError:
            return None
        self._index = (key, order)
        return order

    # ------------------------------------------------------------------ data
    def sample(
        self,
        q: FloatArray,
        qd: FloatArray,
        qdd: FloatArray,
        tau: FloatArray,
        base: tuple[Sequence[float], Sequence[float], FloatArray, FloatArray] | None = None,
    ) -> None:
        """One sample: 7 scalar RLS updates of τ − RNEA_known = Y_7 θ.

        Q [rad], q̇ [rad/s], q̈ [rad/s²], τ [N·m]; ``base``: the chassis's (position [m],
        orientation (x, y, z, w), body twist, body acceleration) for :attr:`floating_base`
        (:mod:`mobman.models.floating_base`), None on a fixed base.
        """
        if base is None:
            y = tau - pin.rnea(self.model, self.data, q, qd, qdd)
            regressor = pin.computeJointTorqueRegressor(self.model, self.data, q, qd, qdd)[
                :, -N_PARAMS:
            ]
        else:
            fb = self.floating_base
            assert fb is not None
            position, orientation, twist, acceleration = base
            known, regressor = fb.arm_rows(position, orientation, q, twist, qd, acceleration, qdd)
            y = tau - known
        for row, value in zip(regressor, y):
            self.rls.update(row, float(value))
        self.samples += 1
        self._check_convergence()

    def update(self, state: Any) -> tuple[str, ...]:
        """Feed one joint state (``mobman.msgs.JointState``-like). Never raises on bad data.

        Returns:
            The flags this state raised (empty: it was used or started a chain).
        """
        self.states += 1
        try:
            return self._update(state)
        except (TypeError, ValueError, IndexError, AttributeError, OverflowError):
            if self.floating_base is None:
                self._prev = None
            return self._flag("malformed")

    def _update(self, state: Any) -> tuple[str, ...]:
        order = self._order(state.names)
        if (
            order is None
            or len(state.velocity) != len(state.names)
            or len(state.effort) != len(state.names)
        ):
            return self._flag("malformed")
        tick, stamp = int(state.tick), int(state.stamp_ns)
        q = np.array([state.position[i] for i in order], dtype=np.float64)
        qd = np.array([state.velocity[i] for i in order], dtype=np.float64)
        tau = np.array([state.effort[i] for i in order], dtype=np.float64)
        if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(tau).all()):
            if (
                self.floating_base is None
            ):  # (floating: earlier ticks may still wait; the next is a gap)
                self._prev = None
            return self._flag("nan")
        if self.floating_base is None:
            return self._chain(tick, stamp, q, qd, tau, None)
        if tick in self._pairing.waiting:  # the same tick again while it waits for its base state
            return self._flag("duplicate" if self._pairing.waiting[tick][0] == stamp else "stale")
        for _ in range(self._pairing.wait(tick, (stamp, q, qd, tau))):
            self._flag("unpaired")  # the chain restarts at the next sample (a gap)
        return self._drain()

    def update_base(self, state: Any) -> tuple[str, ...]:
        """Feed one of the chassis's base states (``mobman.msgs.BaseState``-like). Never raises.

        Used with :attr:`floating_base`; a bad state is flagged (``malformed``, ``nan``).

        Returns:
            The flags the joint states it completed raised.
        """
        try:
            motion: BaseMotion = (
                int(state.stamp_ns),
                tuple(float(v) for v in state.position_m),
                tuple(float(v) for v in state.orientation_xyzw),
                np.array(state.linear_velocity_m_s, dtype=np.float64),
                np.array(state.angular_velocity_rad_s, dtype=np.float64),
            )
            if len(motion[1]) != 3 or len(motion[2]) != 4 or motion[3].shape != (3,):
                return self._flag("malformed")
            if motion[4].shape != (3,) or not all(
                math.isfinite(v) for v in (*motion[1], *motion[2], *motion[3], *motion[4])
            ):
                return self._flag("nan")
            self._pairing.offer(int(state.tick), motion)
            return self._drain()
        except (TypeError, ValueError, IndexError, AttributeError, OverflowError):
            return self._flag("malformed")

    def _drain(self) -> tuple[str, ...]:
        """Use every waiting joint state whose base state has come, in tick order."""
        flags: tuple[str, ...] = ()
        for tick, (stamp, q, qd, tau), base in self._pairing.pairs():
            if base is None:  # a later base state came: this tick's never will (the next is a gap)
                flags += self._flag("unpaired")
            else:
                flags += self._chain(tick, stamp, q, qd, tau, base)
        return flags

    def _chain(
        self,
        tick: int,
        stamp: int,
        q: FloatArray,
        qd: FloatArray,
        tau: FloatArray,
        base: BaseMotion | None,
    ) -> tuple[str, ...]:
        """Chain state k onto k−1 and sample (q, q̇)_{k−1}, q̈ = Δq̇/Δt, τ_k (module docstring)."""
        prev, flags = self._link((tick, stamp, q, qd, base))
        if prev is None:
            return flags
        dt_s = (stamp - prev[1]) * 1e-9
        qdd = (qd - prev[3]) / dt_s
        if float(np.abs(qdd).max()) > self.max_abs_qdd_rad_s2:
            return self._flag("outlier")
        if self._near_limit(prev[2]) or self._near_limit(q):
            return self._flag("limit")
        motion = None
        if base is not None:
            before = prev[4]
            assert before is not None
            _, position, orientation, velocity, angular = before
            motion = (
                position,
                orientation,
                base_twist(orientation, velocity, angular),
                base_acceleration(
                    orientation,
                    velocity,
                    angular,
                    (base[3] - velocity) / dt_s,
                    (base[4] - angular) / dt_s,
                ),
            )
        self.sample(prev[2], prev[3], qdd, tau, motion)
        return ()

    def _near_limit(self, q: FloatArray) -> bool:
        return bool(np.any(q < self.lower_rad) or np.any(q > self.upper_rad))

    def _check_convergence(self) -> None:
        if self.samples < self._next_check:
            return
        self._next_check = self.samples + self.convergence.window
        now, before = self.payload, self._snapshot
        self._snapshot = now
        if before is None:
            return
        c = self.convergence
        scale = max(now.mass_kg, c.min_mass_kg)
        com_change = float(np.linalg.norm(np.subtract(now.com_in_tool_m, before.com_in_tool_m)))
        std_mass = (
            float(math.sqrt(max(self.rls.covariance()[0, 0], 0.0)))
            if self.rls.updates > N_PARAMS
            else math.inf
        )
        self.converged = (
            abs(now.mass_kg - before.mass_kg) < c.max_relative_change * scale
            and com_change < c.max_com_change_m
            and std_mass < c.max_relative_std * scale
        )

    # ------------------------------------------------------------------ results
    @property
    def parameters(self) -> FloatArray:
        """The 10 inertial parameters in joint 7's frame (Pinocchio's order)."""
        return self.rls.theta.copy()

    @property
    def payload(self) -> Payload:
        """The estimate as a point mass (mass, COM in the tool frame)."""
        return payload_from_parameters(self.rls.theta)

    @property
    def values(self) -> FloatArray:
        """(m [kg], c_x, c_y, c_z [m] in the tool frame)."""
        p = self.payload
        return np.array([p.mass_kg, *p.com_in_tool_m])

    @property
    def covariance(self) -> FloatArray:
        """Diag of the covariance of :attr:`values`.

        Σ² P of (m, m·c) through the Jacobian of c = m·c / m; 0 until there are more scalar updates
        than parameters.
        """
        if self.rls.updates <= N_PARAMS:
            return np.zeros(4)
        cov = self.rls.covariance()[:4, :4]
        theta = self.rls.theta
        m = max(float(theta[0]), 1e-6)
        jac = np.zeros((4, 4))
        jac[0, 0] = 1.0
        first = theta[1:4]
        for i in range(3):
            jac[1 + i, 0] = -first[i] / m**2
            jac[1 + i, 1 + i] = 1.0 / m
        out = np.diag(jac @ cov @ jac.T)
        return np.where(np.isfinite(out), np.clip(out, 0.0, None), 0.0)
