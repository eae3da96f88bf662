"""Coupled dynamics of the Twil base and the WAM arm.

The thesis's H(q) u̇ + f(q, u) = G τ (86), (121)-(123) extended to the arm joints (an **extension**:
the thesis proposes it in chapter 6 and models base and arm separately).

Model. Pinocchio builds the rigid bodies of ``robots/twil_wam.urdf`` on a planar root joint
(x, y, θ of ``twil_base_link``, the centre of the wheel axle) with the two drive wheels and the
seven arm joints free; the castor (swivel and wheel, 0.04 kg) is locked at swivel angle 0,
trailing, and so lumped rigidly into the chassis exactly as :func:`mobman.models.twil.
twil_parameters_from_urdf` lumps it.

Admissible velocities. u = (v [m/s], ω [rad/s], q̇_1..7 [rad/s]) (9,). The thesis's configuration
kinematic model (58)-(59), (94), extended by the arm rows, is

    q̇ = S(q) u,  q = (x, y, θ, φ_r, φ_l, q_1..7),
    S(q) = [[R(θ) Σ, 0], [E Σ, 0], [0, I_7]],  Σ = [[1, 0], [0, 0], [0, 1]] (89),
    E Σ = [[1/r, b/r], [1/r, -b/r]]  (φ̇_r = (v + b ω)/r, φ̇_l = (v - b ω)/r, (115)-(116)).

Pinocchio's generalised velocity ν is the planar joint's body-frame twist (v_x, v_y, ω) followed by
the joint rates, so ν = S_ν u with a **constant** S_ν (the R(θ) of S(q) is Pinocchio's integration
step, :meth:`WholeBodyModel.integrate`); the sliding constraint v_y = 0 (17) and the rolling
constraints (16) hold for every u. Pinocchio's M(q) ν̇ + C(q, ν) ν + g(q) = τ_ν holds in these
coordinates, so the Lagrange-d'Alembert projection (66)-(76) is

    H(q) = S_νᵀ M(q) S_ν                     (9, 9)  [kg, kg·m, kg·m²]
    f(q, u) = S_νᵀ (C(q, S_ν u) S_ν u + g(q))   (9,)    [N, N·m]   (the M Ṡ u of (76) is in C)
    G = S_νᵀ B                                (9, 9)  [1/m, 1]
    H(q) u̇ + f(q, u) = G τ,  τ = (τ_right, τ_left, τ_1..7) [N·m]

with B the selection of the actuated joints (wheels and arm; the castor is passive).

Base constants as functions of the arm (121)-(123), extended. Split u = (u_b, q̇_a), u_b = (v, ω).
The base rows read

    H_bb(q_a) u̇_b + H_ba(q_a) q̈_a + f_b(q, u) = G_b τ_w,

and with the arm still (q̇_a = 0, q̈_a = 0), f_b = (-m d ω², m d v ω), m d = (total mass) × (forward
COM offset). The thesis's K form keeps the diagonal of H_bb:

    K5 = m d / H_vv,  K6 = -m d / H_ωω,  K7 = 1 / (r H_vv),  K8 = b / (r H_ωω),

so v̇ = K5 ω² + K7 (τ_r + τ_l), ω̇ = K6 v ω + K8 (τ_r - τ_l) (121) at every arm pose, with
H_vv = m_e, H_ωω = I_e of :class:`mobman.models.twil.TwilParameters`. The off-diagonal
H_vω = -m y_c (lateral COM offset y_c) is what the K form cannot hold (``TwilParameters`` reports
y_c and ignores it; :class:`BaseConstants` reports H_vω). With the arm moving, the arm's reaction
on the base is the generalised force along (v, ω)

    w_arm = -(H_ba q̈_a + f_b(q, u) - f_b(q, (u_b, 0)))   [N, N·m],

and the extended (121) is H_bb u̇_b + f_b(q, (u_b, 0)) = G_b τ_w + w_arm.

Pure numpy + Pinocchio; no simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mobman import ROBOTS_DIR
from mobman.errors import ModelError
from mobman.models.twil import (
    ARM_JOINTS,
    CASTOR_SWIVEL_JOINT,
    CASTOR_WHEEL_JOINT,
    LEFT_WHEEL_JOINT,
    RIGHT_WHEEL_JOINT,
    twil_parameters_from_urdf,
)

__all__ = [
    "N_INPUTS",
    "WHOLE_BODY_URDF_PATH",
    "BaseConstants",
    "WholeBodyDynamics",
    "WholeBodyModel",
    "load_on_root_joint",
]

WHOLE_BODY_URDF_PATH: Path = ROBOTS_DIR / "twil_wam.urdf"
#: Size of u = (v, ω, q̇_1..7) and of τ = (τ_right, τ_left, τ_1..7).
N_INPUTS = 9
_N_ARM = len(ARM_JOINTS)


@dataclass(frozen=True)
class BaseConstants:
    """The base's lumped constants (121)-(123) at one arm configuration (extension: functions of q_a).

    Attributes:
        K5: m d / H_vv [m]: v̇ per ω².
        K6: -m d / H_ωω [1/m]: ω̇ per v ω.
        K7: 1 / (r H_vv) [1/(kg·m)]: v̇ per N·m of τ_r + τ_l.
        K8: b / (r H_ωω) [1/(kg·m²)]: ω̇ per N·m of τ_r - τ_l.
        effective_mass_kg: H_vv = m_e (total mass + wheel spin inertia reflected, 2 I_s / r²).
        effective_inertia_kgm2: H_ωω = I_e, yaw inertia about the axle centre, wheel spin reflected.
        inertia_coupling_kgm: H_vω = -m y_c [kg·m], the v/ω inertial coupling the K form leaves out.
        mass_com_x_kgm: m d [kg·m], total mass times the forward COM offset from the axle centre.
    """

    K5: float
    K6: float
    K7: float
    K8: float
    effective_mass_kg: float
    effective_inertia_kgm2: float
    inertia_coupling_kgm: float
    mass_com_x_kgm: float

    def as_dict(self) -> dict[str, float]:
        """The fields by name (SI units)."""
        return {k: float(getattr(self, k)) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class WholeBodyDynamics:
    """H(q) u̇ + f(q, u) = G τ at one state (86) extended to the arm; u = (v, ω, q̇_1..7).

    Attributes:
        H: Reduced inertia matrix S_νᵀ M S_ν (9, 9), symmetric positive definite.
        f: Velocity and gravity terms S_νᵀ (C ν + g) (9,) [N, N·m].
        G: Input matrix (9, 9) for τ = (τ_right, τ_left, τ_1..7) [N·m].
    """

    H: NDArray[np.float64]
    f: NDArray[np.float64]
    G: NDArray[np.float64]

    def acceleration(self, tau: ArrayLike) -> NDArray[np.float64]:
        """u̇ = H⁻¹ (G τ - f) [m/s², rad/s², rad/s²] for τ (9,) [N·m]."""
        return np.linalg.solve(self.H, self.G @ np.asarray(tau, dtype=float) - self.f)

    def torque(self, u_dot: ArrayLike) -> NDArray[np.float64]:
        """τ = G⁻¹ (H u̇ + f) [N·m]: the inputs giving u̇ (G is invertible: 2 wheels, 7 joints)."""
        return np.linalg.solve(self.G, self.H @ np.asarray(u_dot, dtype=float) + self.f)


def load_on_root_joint(
    urdf_path: str | Path, root_joint: pin.JointModel, needed: Sequence[str], what: str
) -> pin.Model:
    """Pinocchio's model of a Twil + WAM URDF on ``root_joint``, checked for the arm's and ``needed`` joints.

    Raises:
        ModelError: The URDF cannot be loaded, or lacks ``wam_joint_1..7`` or a ``needed`` joint.
    """
    try:
        full = pin.buildModelFromUrdf(str(urdf_path), root_joint)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(
            f"cannot build the {what} Pinocchio model: {exc}",
            hint="regenerate it with python mobman/data/robots/make_twil_wam_urdf.py",
            urdf_path=str(urdf_path),
        ) from exc
    missing = [name for name in (*needed, *ARM_JOINTS) if not full.existJointName(name)]
    if missing:
        raise ModelError(
            f"URDF {urdf_path} lacks joints {missing}",
            hint="use robots/twil_wam.urdf (the Twil base carrying the WAM)",
            joints=missing,
        )
    return full


class WholeBodyModel:
    """Pinocchio model of the Twil + WAM with the base's nonholonomic constraints (module docstring).

    Configuration vectors ``q`` are Pinocchio's (``nq`` = 15): planar root (x, y, cos θ, sin θ),
    then each drive wheel (cos φ, sin φ) and each arm joint angle, in the model's joint order; build
    them with :meth:`configuration` and read them with :meth:`base_pose`, :meth:`arm_positions`.

    Args:
        urdf_path: ``robots/twil_wam.urdf`` (default) or another Twil URDF carrying ``wam_joint_1..7``.

    Raises:
        ModelError: The URDF cannot be loaded or lacks the Twil wheel, castor or arm joints.
    """

    def __init__(self, urdf_path: str | Path = WHOLE_BODY_URDF_PATH) -> None:
        full = load_on_root_joint(
            urdf_path,
            pin.JointModelPlanar(),
            (RIGHT_WHEEL_JOINT, LEFT_WHEEL_JOINT, CASTOR_SWIVEL_JOINT, CASTOR_WHEEL_JOINT),
            "whole-body",
        )
        locked = [full.getJointId(CASTOR_SWIVEL_JOINT), full.getJointId(CASTOR_WHEEL_JOINT)]
        model = pin.buildReducedModel(
            full, locked, pin.neutral(full)
        )  # castor at swivel 0 (trailing)
        self.model: pin.Model = model
        self.data: pin.Data = model.createData()
        geometry = twil_parameters_from_urdf(urdf_path)
        #: Drive-wheel radius r [m] and half track b [m] (Table 2).
        self.wheel_radius_m: float = geometry.radius_m
        self.half_track_m: float = geometry.half_track_m

        def joint(name: str) -> tuple[int, int]:
            j = model.joints[model.getJointId(name)]
            return j.idx_q, j.idx_v

        self._q_right, self._v_right = joint(RIGHT_WHEEL_JOINT)
        self._q_left, self._v_left = joint(LEFT_WHEEL_JOINT)
        arm = [joint(name) for name in ARM_JOINTS]
        self._q_arm = np.array([a[0] for a in arm])
        self._v_arm = np.array([a[1] for a in arm])
        r, b = self.wheel_radius_m, self.half_track_m
        s_nu = np.zeros((model.nv, N_INPUTS))
        s_nu[0, 0] = 1.0  # body-frame forward speed of the axle centre = v
        s_nu[2, 1] = 1.0  # yaw rate; row 1 (lateral speed) stays 0: the sliding constraint (17)
        s_nu[self._v_right, :2] = (1.0 / r, b / r)  # rolling constraints (16), (115)-(116)
        s_nu[self._v_left, :2] = (1.0 / r, -b / r)
        s_nu[self._v_arm, 2:] = np.eye(_N_ARM)
        self._s_nu = s_nu
        selection = np.zeros((model.nv, N_INPUTS))
        selection[self._v_right, 0] = 1.0
        selection[self._v_left, 1] = 1.0
        selection[self._v_arm, 2:] = np.eye(_N_ARM)
        self._g = s_nu.T @ selection
        self._q_template = pin.neutral(model)
        self._lower = np.tril_indices(model.nv, -1)
        from mobman.models.payload import Payload

        #: The payload at the tool the model carries (:meth:`with_payload`; none by default).
        self.payload: Payload = Payload()
        #: The model without the payload, which :meth:`with_payload` adds a payload to.
        self._model_without_payload: pin.Model = self.model

    def with_payload(self, mass_kg: float, com_in_tool_m: Sequence[float]) -> WholeBodyModel:
        """A copy whose tool link carries a point payload (extension, #18).

        The payload (:class:`mobman.models.payload.Payload`) is added to the body of
        ``wam_joint_7`` (:func:`mobman.models.payload.add_payload`), so H, f and
        :meth:`base_constants` (K5…K8(q_arm)) include it.

        Args:
            mass_kg: Payload mass [kg] (>= 0; 0 gives an unchanged copy).
            com_in_tool_m: Its centre of mass in the tool frame ``wam_tool`` (3,) [m].

        Raises:
            ModelError: A negative or non-finite mass, or a bad centre of mass.
        """
        import copy

        from mobman.models.payload import Payload, add_payload

        payload = Payload(float(mass_kg), tuple(float(v) for v in com_in_tool_m))  # type: ignore[arg-type]
        out = copy.copy(self)
        base = self._model_without_payload
        out._model_without_payload = base
        out.model = add_payload(base, payload) if payload.mass_kg > 0.0 else base.copy()
        out.data = out.model.createData()
        out.payload = payload
        return out

    @property
    def chassis_mass_kg(self) -> float:
        """Mass [kg] of the chassis: the root body (everything rigid on ``twil_base_link``)."""
        return float(self.model.inertias[1].mass)

    @property
    def chassis_inertia_kgm2(self) -> float:
        """Yaw inertia [kg·m²] of the chassis about its own centre of mass (vertical axis)."""
        return float(self.model.inertias[1].inertia[2, 2])

    @property
    def chassis_com_in_base_m(self) -> NDArray[np.float64]:
        """Centre of mass (3,) [m] of the chassis in ``twil_base_link`` (from the URDF, fixed)."""
        return np.array(self.model.inertias[1].lever, dtype=np.float64)

    def with_chassis(self, mass_kg: float, inertia_kgm2: float) -> WholeBodyModel:
        """A copy whose chassis has mass ``mass_kg`` and yaw inertia ``inertia_kgm2`` (#18).

        The chassis is the root body (the URDF's chassis with everything rigid on it, the castor
        lumped); its centre of mass stays where the URDF puts it, its rotational inertia is
        scaled so that the yaw entry about the centre of mass is ``inertia_kgm2``. These two are
        the base's inertial parameters that the base-inertia identifier estimates
        (:mod:`mobman.ident.base_inertia`); H_vv, H_ωω and m d of :meth:`base_constants` are affine
        in them. The payload (:meth:`with_payload`) is kept.

        Args:
            mass_kg: Chassis mass [kg] (> 0).
            inertia_kgm2: Chassis yaw inertia about its centre of mass [kg·m²] (> 0).

        Raises:
            ModelError: A mass or inertia that is not a finite positive number.
        """
        import copy

        m, izz = float(mass_kg), float(inertia_kgm2)
        if not (math.isfinite(m) and m > 0.0 and math.isfinite(izz) and izz > 0.0):
            raise ModelError(
                f"chassis mass {m} kg and yaw inertia {izz} kg·m² must be finite and > 0",
                hint="give the chassis's mass [kg] and yaw inertia about its COM [kg·m²]",
            )

        def rebuilt(model: pin.Model) -> pin.Model:
            out_model = model.copy()
            old = out_model.inertias[1]
            rot = np.array(old.inertia, dtype=float) * (izz / float(old.inertia[2, 2]))
            out_model.inertias[1] = pin.Inertia(m, np.array(old.lever), rot)
            return out_model

        out = copy.copy(self)
        out.model = rebuilt(self.model)
        out.data = out.model.createData()
        out._model_without_payload = rebuilt(self._model_without_payload)
        return out

    # ------------------------------------------------------------------ configuration
    @property
    def nq(self) -> int:
        """Size of a configuration vector."""
        return int(self.model.nq)

    def configuration(
        self,
        pose: Sequence[float] = (0.0, 0.0, 0.0),
        q_arm: ArrayLike | None = None,
        wheel_angles_rad: Sequence[float] = (0.0, 0.0),
    ) -> NDArray[np.float64]:
        """Pinocchio configuration of a base pose, arm angles and wheel angles.

        The base pose (x [m], y [m], θ [rad]) of ``twil_base_link``, the arm angles q_1..7 [rad]
        (zeros if None) and the wheel angles (φ_r, φ_l) [rad].
        """
        q = self._q_template.copy()
        x, y, theta = (float(p) for p in pose)
        q[:4] = (x, y, math.cos(theta), math.sin(theta))
        phi_r, phi_l = (float(a) for a in wheel_angles_rad)
        q[self._q_right : self._q_right + 2] = (math.cos(phi_r), math.sin(phi_r))
        q[self._q_left : self._q_left + 2] = (math.cos(phi_l), math.sin(phi_l))
        if q_arm is not None:
            q[self._q_arm] = self._arm(q_arm)
        return cast("NDArray[np.float64]", q)

    def base_pose(self, q: ArrayLike) -> NDArray[np.float64]:
        """(x [m], y [m], θ [rad]) of ``twil_base_link`` in the world."""
        q = np.asarray(q, dtype=float)
        return np.array([q[0], q[1], math.atan2(q[3], q[2])])

    def arm_positions(self, q: ArrayLike) -> NDArray[np.float64]:
        """Arm joint angles q_1..7 [rad]."""
        return cast("NDArray[np.float64]", np.asarray(q, dtype=float)[self._q_arm].copy())

    def wheel_angles(self, q: ArrayLike) -> NDArray[np.float64]:
        """(φ_r, φ_l) [rad] in (-π, π]."""
        q = np.asarray(q, dtype=float)
        return np.array(
            [
                math.atan2(q[self._q_right + 1], q[self._q_right]),
                math.atan2(q[self._q_left + 1], q[self._q_left]),
            ]
        )

    def integrate(self, q: ArrayLike, u: ArrayLike, dt_s: float) -> NDArray[np.float64]:
        """Configuration after moving with constant u for ``dt_s`` [s].

        Exact on the planar group: the base follows an arc, as
        :func:`mobman.models.differential_drive.integrate_pose`.
        """
        return cast(
            "NDArray[np.float64]",
            pin.integrate(
                self.model,
                np.asarray(q, dtype=float),
                self._s_nu @ np.asarray(u, dtype=float) * dt_s,
            ),
        )

    # ------------------------------------------------------------------ kinematics
    @property
    def velocity_selection(self) -> NDArray[np.float64]:
        """S_ν (nv, 9): Pinocchio's generalised velocity ν = S_ν u (constant; a copy)."""
        return self._s_nu.copy()

    def configuration_model(self, theta_rad: float) -> NDArray[np.float64]:
        """S(q) (12, 9) of q̇ = S(q) u for q = (x, y, θ, φ_r, φ_l, q_1..7): (94) extended by the arm.

        Args:
            theta_rad: Base heading θ; S depends on nothing else.
        """
        r, b = self.wheel_radius_m, self.half_track_m
        s = np.zeros((12, N_INPUTS))
        s[:3, :2] = [[math.cos(theta_rad), 0.0], [math.sin(theta_rad), 0.0], [0.0, 1.0]]
        s[3, :2] = (1.0 / r, b / r)
        s[4, :2] = (1.0 / r, -b / r)
        s[5:, 2:] = np.eye(_N_ARM)
        return s

    def velocity(self, u: ArrayLike) -> NDArray[np.float64]:
        """Pinocchio's ν = S_ν u [m/s, rad/s]."""
        return cast("NDArray[np.float64]", self._s_nu @ np.asarray(u, dtype=float))

    # ------------------------------------------------------------------ dynamics
    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """H(q) = S_νᵀ M(q) S_ν (9, 9) [kg, kg·m, kg·m²] (76) extended."""
        m = self._full_mass_matrix(np.asarray(q, dtype=float))
        return self._s_nu.T @ m @ self._s_nu

    def velocity_terms(self, q: ArrayLike, u: ArrayLike) -> NDArray[np.float64]:
        """f(q, u) = S_νᵀ (C(q, ν) ν + g(q)), ν = S_ν u (9,) [N, N·m] (76) extended.

        Centrifugal and Coriolis terms of base and arm together plus the arm's gravity torques.
        """
        nu = self._s_nu @ np.asarray(u, dtype=float)
        return cast(
            "NDArray[np.float64]",
            self._s_nu.T
            @ pin.nonLinearEffects(self.model, self.data, np.asarray(q, dtype=float), nu),
        )

    @property
    def input_matrix(self) -> NDArray[np.float64]:
        """G (9, 9): rows (v, ω, q̇_1..7), columns (τ_right, τ_left, τ_1..7).

        G[:2, :2] = [[1/r, 1/r], [b/r, -b/r]] [1/m], the arm block I_7 (a copy).
        """
        return self._g.copy()

    def dynamics(self, q: ArrayLike, u: ArrayLike) -> WholeBodyDynamics:
        """H, f, G at (q, u)."""
        return WholeBodyDynamics(self.mass_matrix(q), self.velocity_terms(q, u), self._g.copy())

    def acceleration(self, q: ArrayLike, u: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        """u̇ = H⁻¹ (G τ - f) [m/s², rad/s², rad/s²] for τ = (τ_right, τ_left, τ_1..7) [N·m]."""
        return self.dynamics(q, u).acceleration(tau)

    def torque(self, q: ArrayLike, u: ArrayLike, u_dot: ArrayLike) -> NDArray[np.float64]:
        """Inverse dynamics τ = G⁻¹ (H u̇ + f) [N·m] (the extension of the linearising law (195))."""
        return self.dynamics(q, u).torque(u_dot)

    def arm_gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Arm gravity torques g_a(q) [N·m] (7,): the arm rows of f at u = 0 (the base rows are 0)."""
        g = pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float))
        return cast("NDArray[np.float64]", g[self._v_arm].copy())

    def kinetic_energy(self, q: ArrayLike, u: ArrayLike) -> float:
        """T = ½ uᵀ H(q) u [J]."""
        nu = self._s_nu @ np.asarray(u, dtype=float)
        return float(
            pin.computeKineticEnergy(self.model, self.data, np.asarray(q, dtype=float), nu)
        )

    def potential_energy(self, q: ArrayLike) -> float:
        """Gravitational potential energy [J] (zero at the height of the world origin)."""
        return float(pin.computePotentialEnergy(self.model, self.data, np.asarray(q, dtype=float)))

    # ------------------------------------------------------------------ the base's view
    def base_constants(self, q_arm: ArrayLike) -> BaseConstants:
        """K5...K8 of (121) at the arm configuration ``q_arm`` (7,) [rad] (extension: K(q_a)).

        One CRBA: the planar block of M gives m d (entry (v_y, ω): a body-frame lateral force per
        unit yaw acceleration, the total mass times the forward COM offset), which is also the
        coefficient of the centrifugal terms f_b = (-m d ω², m d v ω) with the arm still.
        """
        q = self._q_template.copy()
        q[self._q_arm] = self._arm(q_arm)
        m = pin.crba(self.model, self.data, q).item  # read from the upper triangle only
        ja, jb = sorted((self._v_right, self._v_left))  # upper-triangle order of the two wheels
        sign = 1.0 if ja == self._v_right else -1.0  # turns (a - b) into (right - left)
        r, b = self.wheel_radius_m, self.half_track_m
        spin_sum = m(ja, ja) + m(jb, jb)
        # H_bb = S_bᵀ M S_b with the (v, ω) columns of S_ν: e_vx + (e_r + e_l)/r, e_ωz + b (e_r - e_l)/r
        h_vv = m(0, 0) + 2.0 / r * (m(0, ja) + m(0, jb)) + (spin_sum + 2.0 * m(ja, jb)) / r**2
        h_ww = (
            m(2, 2)
            + 2.0 * b / r * sign * (m(2, ja) - m(2, jb))
            + (b / r) ** 2 * (spin_sum - 2.0 * m(ja, jb))
        )
        h_vw = (
            m(0, 2)
            + b / r * sign * (m(0, ja) - m(0, jb))
            + (m(2, ja) + m(2, jb)) / r
            + b / r**2 * sign * (m(ja, ja) - m(jb, jb))
        )
        mass_com_x = m(1, 2)
        return BaseConstants(
            K5=mass_com_x / h_vv,
            K6=-mass_com_x / h_ww,
            K7=1.0 / (r * h_vv),
            K8=b / (r * h_ww),
            effective_mass_kg=h_vv,
            effective_inertia_kgm2=h_ww,
            inertia_coupling_kgm=h_vw,
            mass_com_x_kgm=mass_com_x,
        )

    def arm_reaction_on_base(
        self, q: ArrayLike, u: ArrayLike, q_ddot_arm: ArrayLike
    ) -> NDArray[np.float64]:
        """w_arm = -(H_ba q̈_a + f_b(q, u) - f_b(q, (u_b, 0))) (2,) [N, N·m].

        The generalised force the moving arm exerts on the base along (v, ω) (module docstring; zero
        with the arm still).

        Args:
            q: Configuration.
            u: (v, ω, q̇_1..7).
            q_ddot_arm: Arm joint accelerations (7,) [rad/s²].
        """
        u = np.asarray(u, dtype=float)
        u_base_only = np.zeros(N_INPUTS)
        u_base_only[:2] = u[:2]
        h = self.mass_matrix(q)
        f_coupling = self.velocity_terms(q, u)[:2] - self.velocity_terms(q, u_base_only)[:2]
        return cast(
            "NDArray[np.float64]", -(h[:2, 2:] @ np.asarray(q_ddot_arm, dtype=float) + f_coupling)
        )

    def base_acceleration(
        self, q: ArrayLike, u: ArrayLike, tau_wheels: ArrayLike, q_ddot_arm: ArrayLike
    ) -> NDArray[np.float64]:
        """Base accelerations (v̇, ω̇) [m/s², rad/s²] for wheel torques while the arm moves.

        Wheel torques (τ_r, τ_l) [N·m], the arm moving with the given q̈_a [rad/s²] (whatever arm
        torques realise it): H_bb u̇_b = G_b τ_w - f_b - H_ba q̈_a.
        """
        u = np.asarray(u, dtype=float)
        h = self.mass_matrix(q)
        rhs = self._g[:2, :2] @ np.asarray(tau_wheels, dtype=float) - self.velocity_terms(q, u)[:2]
        rhs -= h[:2, 2:] @ np.asarray(q_ddot_arm, dtype=float)
        return np.linalg.solve(h[:2, :2], rhs)

    # ------------------------------------------------------------------ helpers
    def _full_mass_matrix(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        m = pin.crba(self.model, self.data, q)
        m[self._lower] = m.T[self._lower]  # CRBA fills the upper triangle
        return cast("NDArray[np.float64]", m)

    @staticmethod
    def _arm(q_arm: ArrayLike) -> NDArray[np.float64]:
        a = np.asarray(q_arm, dtype=float).reshape(-1)
        if a.shape != (_N_ARM,):
            raise ModelError(
                f"q_arm has {a.size} values", hint="give the 7 arm joint angles wam_joint_1..7"
            )
        return a
