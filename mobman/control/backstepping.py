"""``nonsmooth_backstepping``: pose stabilisation of the Twil base, thesis §3.2.2–§3.2.4.

Chain (thesis Fig. 20): odometry pose x = (x, y, θ) → goal-frame coordinates x̄ (197)–(198) →
polar coordinates e, ψ, α (199)–(201) → non-smooth velocity law η (209)–(210) → backstepping
accelerations v = v̄ + η̇ (222)–(235) → linearization τ = G⁻¹(v + f(u)) (195).

Deviations from the printed text, each derived and tested:

* (231) lost a factor e: cancelling λ1·e·cos α·e1 of (230) needs v̄1 ∋ −(λ1/λ4)·e·cos α.
* η̇ is not the hand expansion (236)–(237) but the chain rule of (209)–(210) along (215)–(217)
  (with the *actual* u, not η)::

      η̇1 = ∂η1/∂e·ė + ∂η1/∂α·α̇ = −γ1 (cos α·ė − e sin α·α̇)
      η̇2 = ∂η2/∂ψ·ψ̇ + ∂η2/∂α·α̇
      ė = cos α·u1,  ψ̇ = (sin α / e)·u1,  α̇ = −(sin α / e)·u1 + u2

* sin α / α is evaluated as a series near α = 0 (and its derivative too): no 0/0.
* (209)–(210) are undefined at e = 0 (ψ = atan2(0, 0)), and near it ψ swings wildly with any
  tiny translation, which (210) feeds straight into η2. Inside the ball e < ε
  (``singular_radius_m``, entered below ε, left above 2ε) the position is taken as reached:
  ψ := 0, α := x̄3, η1 := 0, and the same backstepping design on V1 with e, ψ frozen (so e1 = u1,
  v̄1 = −γ4 e1, v̄2 as (232), η̇2 = ∂η2/∂α·u2) turns the base in place to the goal heading.
  V̇1 < 0 there since γ2 > γ1·max|sin α cos α / α| over |α| > π/2 (≈ 0.19 γ1). Outside the ball
  1/e is exact (e ≥ ε > 0).
* ψ and α are unwrapped continuously while a goal is held (they start in (−π, π] when a goal
  arrives), so V1 (228) is continuous along the motion instead of jumping when ψ crosses ±π.
* At the goal (e ≤ ``goal_tolerance_m`` and |x̄3| ≤ ``goal_tolerance_rad``) the law is replaced
  by a brake v = −k·u (u → 0); it resumes when the error grows past twice the tolerances. Zero
  tolerances disable this and run the pure law down to e = 0.

Goal reached (the ``goal_reached`` flag of the status, :mod:`mobman.control.goal`): the base is
*within* the goal region when, in its odometry, e ≤ ``reached_tolerance_m`` (1.5 cm),
|x̄3| ≤ ``reached_tolerance_rad`` (1.5°), |v| ≤ ``reached_speed_m_s`` (2 cm/s) and
|ω| ≤ ``reached_rate_rad_s`` (0.05 rad/s); the goal is reached once that has held for
``settle_time_s`` (0.25 s of simulation time). These are looser than the brake's region above:
the law keeps converging inside them; they say when a client waiting for the goal may stop
waiting. They are judged on the odometry, the controller's only pose, so the ground truth
differs from it by the odometry's drift: the defaults are a quarter inside the 2 cm / 2°
acceptance of the experiments to leave room for it (measured in PyBullet at the goal
(1, 1, π/2) from the origin: 0.2–1.6 mm and 0.1° between odometry and ground truth; with a
2 cm tolerance the ground truth stood 2.02 cm from the goal when the flag rose). Near the goal
the base creeps at about γ1·e (3 mm/s at 2 cm), so 1.5 cm costs about 2 s more than 2 cm.

Gains. The thesis gives no numerical values for γ and λ (chapter 5.5 shows only plots, whose
figures are missing from the text), so the defaults are designed here: near the goal (212)
linearises to ė = −γ1 e and (ψ̇, α̇) = [[0, −γ1], [γ1 λ3/λ2, −γ2]] (ψ, α), whose characteristic
polynomial s² + γ2 s + γ1² λ3/λ2 is critically damped at λ3/λ2 = γ2²/(4 γ1²) with double root
γ2/2. Choosing γ2/2 > γ1 makes α, ψ decay faster than e, so sin α / e (which enters η̇2 and v̄1)
stays bounded as the base converges. The shape γ2 = 5 γ1, λ3/λ2 = 6.25, γ4 = γ5 = 8 γ1 is then
**time-scaled** to what the wheels can transmit: scaling every γ by s and λ1, λ2, λ3 by s²
(λ4 = λ5 = 1) scales every commanded acceleration by s² and the time to the goal by 1/s. With
s = 1 (γ1 = 0.5) the pure model reaches the four acceptance goals in ≤ 5.6 s but asks for up to
11 m/s², 5 m/s² of braking and 34 rad/s² (measured): far beyond rubber on a floor (μ ≈ 1) and
beyond what the single-castor Twil can brake without pitching forward (≈ 1 m/s² with its COM
3 cm behind the axle). Defaults, s = 0.3: γ1 = 0.15, γ2 = 0.75, γ4 = γ5 = 1.2, λ1 = λ2 = 0.09,
λ3 = 0.5625, λ4 = λ5 = 1 — goals in ≤ 18.5 s, at most 1.0 m/s², 0.45 m/s² braking, 3.1 rad/s²
(pure model), wheel torques ≤ 0.9 N·m in PyBullet.

Goals a few centimetres away with a large turn (``mobman scenario backstepping_set``, goals 0 and 1:
3–5 cm away, 97° and 142° to turn) are not turned in place: outside the ball the law trades the
λ2 α² of V1 (228) for λ1 e² and λ3 ψ², so the base drives out and comes back in a loop (measured
in PyBullet: 0.45 m from a goal 3.2 cm away, settled in 18.5 s, ended 1.2 cm and 0.3° from it).
On the pure model V1 rises 15 % in the first 27 ms of that goal (where v̄1's 1/e terms ask for the
largest accelerations) and decreases from then on: the loop is the thesis's law at these gains.

The singular ball defaults to ε = 5 mm (left above 1 cm, inside the 2 cm acceptance tolerance):
with a smaller one, the few millimetres an in-place turn drifts in PyBullet take the base out of
the ball, where the 1/e terms of v̄1 ask for hundreds of m/s² (measured: ε = 0.1 mm, goal
(0, 0, π): |v1| up to 700 m/s², torques saturated, 5° heading error).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mobman.control.goal import check_goal_tolerances
from mobman.control.interface import FloatArray, JointStateView, register_controller_type
from mobman.control.linearization import (
    LinearizingController,
    TwilBaseParams,
    linearizing_torque,
)
from mobman.control.odometry import Odometry
from mobman.errors import ControllerError
from mobman.models.differential_drive import wheel_speeds_to_u, wrap_angle
from mobman.msgs.types import BaseGoal

__all__ = [
    "BacksteppingGains",
    "BacksteppingTerms",
    "goal_frame_coordinates",
    "polar_coordinates",
    "sinc",
    "sinc_derivative",
    "nonsmooth_velocity",
    "nonsmooth_velocity_rate",
    "backstepping_law",
    "singular_ball_law",
    "BacksteppingParams",
    "NonSmoothBacksteppingController",
]


def _unwrap(raw: float, previous: float | None) -> float:
    return raw if previous is None else previous + wrap_angle(raw - previous)


@dataclass(frozen=True, slots=True)
class BacksteppingGains:
    """Gains of (209)–(210) (γ1, γ2; λ1, λ2, λ3) and of the backstepping (231)–(232) (γ4, γ5; λ4, λ5).

    All must be > 0. Units make every term of V1 (228) consistent: γ [1/s]; λ1 [1/m²·…] etc. are
    weights (the defaults use m and rad as they come).
    """

    gamma1: float = 0.15
    gamma2: float = 0.75
    gamma4: float = 1.2
    gamma5: float = 1.2
    lambda1: float = 0.09
    lambda2: float = 0.09
    lambda3: float = 0.5625
    lambda4: float = 1.0
    lambda5: float = 1.0

    def __post_init__(self) -> None:
        for name in self.__slots__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")


#: The designed defaults, shared by :class:`BacksteppingParams`.
_DEFAULT_GAINS = BacksteppingGains()


@dataclass(frozen=True, slots=True)
class BacksteppingTerms:
    """Every intermediate of one evaluation of the law (units: m, rad, m/s, rad/s, m/s², rad/s²).

    Attributes:
        e, psi, alpha: Polar coordinates (199)–(201).
        eta1, eta2: Non-smooth velocity law (209)–(210).
        e1, e2: Backstepping errors u − η (222)–(223).
        eta1_dot, eta2_dot: η̇ by the chain rule.
        v1, v2: Accelerations v = v̄ + η̇ (234)–(235).
        V1: Lyapunov function (228).
    """

    e: float
    psi: float
    alpha: float
    eta1: float
    eta2: float
    e1: float
    e2: float
    eta1_dot: float
    eta2_dot: float
    v1: float
    v2: float
    V1: float


def goal_frame_coordinates(
    x_m: float,
    y_m: float,
    theta_rad: float,
    goal_x_m: float,
    goal_y_m: float,
    goal_theta_rad: float,
) -> tuple[float, float, float]:
    """x̄ = diag(R(x_r3), 1)(x − x_r) (197)–(198): pose in the goal frame; x̄3 wrapped to (−π, π]."""
    dx, dy = x_m - goal_x_m, y_m - goal_y_m
    c, s = math.cos(goal_theta_rad), math.sin(goal_theta_rad)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(theta_rad - goal_theta_rad)


def polar_coordinates(
    xb1: float,
    xb2: float,
    xb3: float,
    psi_previous: float | None = None,
    alpha_previous: float | None = None,
) -> tuple[float, float, float]:
    """(e, ψ, α) of (199)–(201).

    ψ, α are unwrapped next to the previous values when given; at e = 0, where ψ is undefined, ψ is
    the previous value (or 0).
    """
    e = math.hypot(xb1, xb2)
    if e > 1e-12:
        psi = _unwrap(math.atan2(xb2, xb1), psi_previous)
    else:
        psi = 0.0 if psi_previous is None else psi_previous
    alpha = _unwrap(xb3 - psi, alpha_previous)
    if alpha_previous is None:
        alpha = wrap_angle(alpha)
    return e, psi, alpha


def sinc(a: float) -> float:
    """Sin a / a (1 at a = 0)."""
    if abs(a) < 1e-4:
        return 1.0 - a * a / 6.0
    return math.sin(a) / a


def sinc_derivative(a: float) -> float:
    """d/da (sin a / a) = (a cos a − sin a) / a² (0 at a = 0)."""
    if abs(a) < 1e-3:
        a2 = a * a
        return a * (-1.0 / 3.0 + a2 / 30.0)
    return (a * math.cos(a) - math.sin(a)) / (a * a)


def nonsmooth_velocity(
    e: float, psi: float, alpha: float, g: BacksteppingGains
) -> tuple[float, float]:
    """η (209)–(210): η1 = −γ1 e cos α, η2 = −γ2 α − γ1 sin α cos α + γ1 (λ3/λ2) ψ (sin α/α) cos α."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    return (
        -g.gamma1 * e * ca,
        -g.gamma2 * alpha
        - g.gamma1 * sa * ca
        + g.gamma1 * (g.lambda3 / g.lambda2) * psi * sinc(alpha) * ca,
    )


def _inverse_e(e: float) -> float:
    return 1.0 / e if e > 0.0 else 0.0


def nonsmooth_velocity_rate(
    e: float, psi: float, alpha: float, u1: float, u2: float, g: BacksteppingGains
) -> tuple[float, float]:
    """η̇ by the chain rule of (209)–(210) along (215)–(217) with the actual u = (u1, u2).

    1/e is taken as 0 at e = 0 (where the law is not used: see the module docstring).
    """
    ca, sa = math.cos(alpha), math.sin(alpha)
    h = g.lambda3 / g.lambda2
    ie = _inverse_e(e)
    e_dot = ca * u1
    psi_dot = sa * ie * u1
    alpha_dot = -sa * ie * u1 + u2
    eta1_dot = -g.gamma1 * (ca * e_dot - e * sa * alpha_dot)
    s = sinc(alpha)
    d_eta2_d_psi = g.gamma1 * h * s * ca
    d_eta2_d_alpha = (
        -g.gamma2
        - g.gamma1 * math.cos(2.0 * alpha)
        + g.gamma1 * h * psi * (sinc_derivative(alpha) * ca - s * sa)
    )
    return eta1_dot, d_eta2_d_psi * psi_dot + d_eta2_d_alpha * alpha_dot


def backstepping_law(
    e: float, psi: float, alpha: float, u1: float, u2: float, g: BacksteppingGains
) -> BacksteppingTerms:
    """Accelerations v (234)–(235) with v̄ of (231) (corrected) and (232), and V1 (228)."""
    eta1, eta2 = nonsmooth_velocity(e, psi, alpha, g)
    e1, e2 = u1 - eta1, u2 - eta2
    eta1_dot, eta2_dot = nonsmooth_velocity_rate(e, psi, alpha, u1, u2, g)
    ca, sa = math.cos(alpha), math.sin(alpha)
    ie = _inverse_e(e)
    vb1 = (
        -g.gamma4 * e1
        - (g.lambda1 / g.lambda4) * e * ca
        + (g.lambda2 / g.lambda4) * alpha * sa * ie
        - (g.lambda3 / g.lambda4) * psi * sa * ie
    )
    vb2 = -g.gamma5 * e2 - (g.lambda2 / g.lambda5) * alpha
    V1 = 0.5 * (
        g.lambda1 * e * e
        + g.lambda2 * alpha * alpha
        + g.lambda3 * psi * psi
        + g.lambda4 * e1 * e1
        + g.lambda5 * e2 * e2
    )
    return BacksteppingTerms(
        e, psi, alpha, eta1, eta2, e1, e2, eta1_dot, eta2_dot, vb1 + eta1_dot, vb2 + eta2_dot, V1
    )


def singular_ball_law(
    xb1: float, xb2: float, xb3: float, u1: float, u2: float, g: BacksteppingGains
) -> BacksteppingTerms:
    """The law inside the singular ball e < ε, in goal-frame Cartesian coordinates (smooth at e = 0).

    ψ := 0 and α := x̄3 (wrapped), while η1 = −γ1 e cos α_true is written as −γ1 (x̄1 cos x̄3 +
    x̄2 sin x̄3), which is what it is for every e, and likewise λ1 e cos α in (231). With
    ψ frozen the terms of (230) in sin α / e disappear, and V1 = ½(λ1 e² + λ2 x̄3² + λ4 e1² + λ5 e2²)
    has V̇1 = −γ1λ1 e² cos²α − γ2λ2 x̄3² − γ1λ2 x̄3 sin x̄3 cos x̄3 − γ4λ4 e1² − γ5λ5 e2² < 0.
    """
    c3, s3 = math.cos(xb3), math.sin(xb3)
    along = xb1 * c3 + xb2 * s3  # e cos α
    across = -xb1 * s3 + xb2 * c3  # −e sin α
    e = math.hypot(xb1, xb2)
    alpha = xb3
    eta1 = -g.gamma1 * along
    eta2 = -g.gamma2 * alpha - g.gamma1 * s3 * c3
    e1, e2 = u1 - eta1, u2 - eta2
    eta1_dot = -g.gamma1 * (u1 + u2 * across)
    eta2_dot = (-g.gamma2 - g.gamma1 * math.cos(2.0 * alpha)) * u2
    v1 = -g.gamma4 * e1 - (g.lambda1 / g.lambda4) * along + eta1_dot
    v2 = -g.gamma5 * e2 - (g.lambda2 / g.lambda5) * alpha + eta2_dot
    V1 = 0.5 * (
        g.lambda1 * e * e + g.lambda2 * alpha * alpha + g.lambda4 * e1 * e1 + g.lambda5 * e2 * e2
    )
    return BacksteppingTerms(e, 0.0, alpha, eta1, eta2, e1, e2, eta1_dot, eta2_dot, v1, v2, V1)


@dataclass(frozen=True)
class BacksteppingParams(TwilBaseParams):
    """Parameters of ``nonsmooth_backstepping`` (plus :class:`TwilBaseParams`).

    Attributes:
        gamma1, gamma2, gamma4, gamma5, lambda1 … lambda5: see :class:`BacksteppingGains`.
        singular_radius_m: ε [m], radius of the ball around the goal position where ψ is
            undefined and the base only turns (module docstring); > 0.
        goal_tolerance_m, goal_tolerance_rad: Goal region (0 disables the brake at the goal).
        brake_gain: k [1/s] of the brake v = −k u inside the goal region.
        reached_tolerance_m: Distance e [m] within which the goal counts as reached (> 0).
        reached_tolerance_rad: Heading error |x̄3| [rad] within which it counts as reached (> 0).
        reached_speed_m_s: |v| [m/s] at most, for the base to count as settled (> 0).
        reached_rate_rad_s: |ω| [rad/s] at most, for the base to count as settled (> 0).
        settle_time_s: How long [s, simulation time] all four must hold before ``goal_reached``
            is raised (>= 0); see the module docstring.
        min_linear_acceleration_m_s2: Lower bound on the commanded v̇ = v1 [m/s²] (negative;
            ``None``: unbounded, the pure law). The Twil's single castor is behind the axle, so
            a v̇ below −g·d/h (COM d behind the axle at height h: −1.04 m/s² on ``twil.urdf``)
            unloads it and the base pitches onto its wheels and chassis: measured in PyBullet,
            the castor lost contact at ≈ −0.9 m/s² on the way to (−0.5, −1.2, −2.0), the wheels
            then slipped and the base ended 7 cm from where its odometry put it. Only v1 is
            bounded; the yaw command v2 is not.
    """

    # the defaults are BacksteppingGains' own (one place for the designed values)
    gamma1: float = _DEFAULT_GAINS.gamma1
    gamma2: float = _DEFAULT_GAINS.gamma2
    gamma4: float = _DEFAULT_GAINS.gamma4
    gamma5: float = _DEFAULT_GAINS.gamma5
    lambda1: float = _DEFAULT_GAINS.lambda1
    lambda2: float = _DEFAULT_GAINS.lambda2
    lambda3: float = _DEFAULT_GAINS.lambda3
    lambda4: float = _DEFAULT_GAINS.lambda4
    lambda5: float = _DEFAULT_GAINS.lambda5
    singular_radius_m: float = 0.005
    goal_tolerance_m: float = 0.005
    goal_tolerance_rad: float = 0.005
    brake_gain: float = 5.0
    min_linear_acceleration_m_s2: float | None = None
    reached_tolerance_m: float = 0.015
    reached_tolerance_rad: float = math.radians(1.5)
    reached_speed_m_s: float = 0.02
    reached_rate_rad_s: float = 0.05
    settle_time_s: float = 0.25

    def __post_init__(self) -> None:
        super().__post_init__()
        self.gains()  # validates
        bound = self.min_linear_acceleration_m_s2
        if bound is not None and not (math.isfinite(bound) and bound < 0.0):
            raise ValueError(
                f"min_linear_acceleration_m_s2 must be a finite number < 0 (or unset), got {bound}"
            )
        if not self.singular_radius_m > 0.0:
            raise ValueError("singular_radius_m must be > 0")
        for key in ("goal_tolerance_m", "goal_tolerance_rad"):
            if not getattr(self, key) >= 0.0:
                raise ValueError(f"{key} must be >= 0")
        if not self.brake_gain > 0.0:
            raise ValueError("brake_gain must be > 0")
        check_goal_tolerances(
            reached_tolerance_m=self.reached_tolerance_m,
            reached_tolerance_rad=self.reached_tolerance_rad,
            reached_speed_m_s=self.reached_speed_m_s,
            reached_rate_rad_s=self.reached_rate_rad_s,
            settle_time_s=self.settle_time_s,
        )

    def gains(self) -> BacksteppingGains:
        """The gains as :class:`BacksteppingGains`."""
        return BacksteppingGains(
            self.gamma1,
            self.gamma2,
            self.gamma4,
            self.gamma5,
            self.lambda1,
            self.lambda2,
            self.lambda3,
            self.lambda4,
            self.lambda5,
        )


class NonSmoothBacksteppingController(LinearizingController):
    """Drives the base to a :class:`BaseGoal` (odom frame) — thesis ``NonSmoothBackstepController``.

    The pose comes from :attr:`odometry`, integrated here from the wheel angles at every update
    (the host publishes it as ``BasePose``). An integrator given by the host is the host's, with
    its parameters (from its robot description): the controller's ``wheel_radius_m`` and
    ``half_track_m`` shape its law only, so ``set_parameters`` on one controller never moves the
    odometry every other reader sees. Before the first goal it holds the pose it had at
    activation. Status: ``e``, ``psi``, ``alpha``, ``eta1``, ``eta2``, ``u1``, ``u2``, ``V1``,
    ``at_goal``, ``x_m``, ``y_m``, ``theta_rad``, ``saturated``, ``v1_bounded`` (1 when v1 was raised to
    ``min_linear_acceleration_m_s2``), ``heading_error_rad`` (x̄3 = θ − θ_goal wrapped to (−π, π]).
    ``e`` is the distance to the goal [m]. ``goal_reached``: see the module docstring.
    """

    type_name = "nonsmooth_backstepping"
    description = "Twil pose control: non-smooth law + backstepping + linearization (thesis 3.2)"
    reference_type = BaseGoal
    params_type = BacksteppingParams

    def __init__(self, name: str, odometry: Odometry | None = None) -> None:
        super().__init__(name)
        self._shared_odometry = odometry
        self.odometry: Odometry = odometry if odometry is not None else Odometry(1.0, 1.0)
        self.gains = BacksteppingGains()
        self.goal: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._psi: float | None = None
        self._alpha: float | None = None
        self.in_singular_ball = False
        self.at_goal = False
        self.terms: BacksteppingTerms | None = None

    @property
    def status_names(self) -> tuple[str, ...]:
        """Polar errors, the law's terms, V1, the odometry pose, saturation and heading error."""
        return (
            "e",
            "psi",
            "alpha",
            "eta1",
            "eta2",
            "u1",
            "u2",
            "V1",
            "at_goal",
            "x_m",
            "y_m",
            "theta_rad",
            "saturated",
            "v1_bounded",
            "heading_error_rad",
        )

    def on_configure(self, params: BacksteppingParams) -> None:  # type: ignore[override]
        """Share the host's odometry (the context's) if it has one, then configure as linearizing."""
        if self.context.odometry is not None:
            self._shared_odometry = self.odometry = self.context.odometry
        super().on_configure(params)  # type: ignore[arg-type]

    def _apply(self, p: BacksteppingParams) -> None:  # type: ignore[override]
        super()._apply(p)
        self.gains = p.gains()
        if self._shared_odometry is None:  # its own integrator; a host's keeps the host's r and b
            self.odometry.radius_m, self.odometry.half_track_m = self.radius_m, self.half_track_m

    def on_activate(self, state: JointStateView) -> None:
        """Start (or resynchronise) the odometry at the wheel angles and hold the pose as the goal."""
        q, _, _ = self.select(state)
        t_s = state.stamp_ns * 1e-9
        if self.odometry.started:
            self.odometry.resync(float(q[0]), float(q[1]))
        else:
            self.odometry.reset(float(q[0]), float(q[1]), stamp_s=t_s)
        self.set_goal(*self.odometry.pose)

    def set_goal(self, x_m: float, y_m: float, theta_rad: float) -> None:
        """Set the goal pose (odom frame) directly; resets the ψ/α unwrapping."""
        self.goal = (x_m, y_m, theta_rad)
        self._psi = self._alpha = None
        self.in_singular_ball = False
        self.at_goal = False
        self.goal_monitor.reset()

    def accept_reference(self, reference: BaseGoal, t_s: float, state: JointStateView) -> None:  # type: ignore[override]
        """Take a goal pose in the odom frame (other frames are refused)."""
        if reference.frame != "odom":
            raise ControllerError(
                f"goal frame '{reference.frame}' is not supported",
                hint="send the goal in the 'odom' frame",
            )
        self.set_goal(reference.x_m, reference.y_m, reference.theta_rad)

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """The backstepping accelerations (222)-(235) from the odometry pose to the goal, then τ (195)."""
        q, qd, _ = self.select(state)
        p: BacksteppingParams = self.params
        qdr, qdl = float(qd[0]), float(qd[1])
        x, y, th = self.odometry.update(float(q[0]), float(q[1]), qdr, qdl, t_s)
        u1, u2 = wheel_speeds_to_u(qdr, qdl, self.radius_m, self.half_track_m)
        xb1, xb2, xb3 = goal_frame_coordinates(x, y, th, *self.goal)
        e = math.hypot(xb1, xb2)
        eps = p.singular_radius_m
        self.in_singular_ball = e <= (2.0 * eps if self.in_singular_ball else eps)
        if self.in_singular_ball:
            self._psi = self._alpha = None
            terms = singular_ball_law(xb1, xb2, xb3, u1, u2, self.gains)
        else:
            e, psi, alpha = polar_coordinates(xb1, xb2, xb3, self._psi, self._alpha)
            self._psi, self._alpha = psi, alpha
            terms = backstepping_law(e, psi, alpha, u1, u2, self.gains)
        self.terms = terms
        tol_m, tol_rad = p.goal_tolerance_m, p.goal_tolerance_rad
        if tol_m > 0.0 and tol_rad > 0.0:
            if self.at_goal:
                self.at_goal = e <= 2.0 * tol_m and abs(xb3) <= 2.0 * tol_rad
            else:
                self.at_goal = e <= tol_m and abs(xb3) <= tol_rad
        else:
            self.at_goal = False
        self.goal_monitor.update(
            t_s,
            e <= p.reached_tolerance_m
            and abs(xb3) <= p.reached_tolerance_rad
            and abs(u1) <= p.reached_speed_m_s
            and abs(u2) <= p.reached_rate_rad_s,
            p.settle_time_s,
        )
        if self.at_goal:
            v1, v2 = -p.brake_gain * u1, -p.brake_gain * u2
        else:
            v1, v2 = terms.v1, terms.v2
        bound = p.min_linear_acceleration_m_s2
        v1_bounded = bound is not None and v1 < bound
        if v1_bounded:
            v1 = bound  # type: ignore[assignment]
        tr, tl = linearizing_torque(u1, u2, v1, v2, self.model)
        lr, ll = self._limits
        cr, cl = min(max(tr, -lr), lr), min(max(tl, -ll), ll)
        saturated = float((cr != tr) + (cl != tl))
        status = (
            e,
            terms.psi,
            terms.alpha,
            terms.eta1,
            terms.eta2,
            u1,
            u2,
            terms.V1,
            float(self.at_goal),
            x,
            y,
            th,
            saturated,
            float(v1_bounded),
            xb3,
        )
        return np.array((cr, cl)), status


register_controller_type(NonSmoothBacksteppingController.type_name, NonSmoothBacksteppingController)
