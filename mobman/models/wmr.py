"""Kinematic and dynamic models of any wheeled mobile robot (thesis §2.2, after Campion et al. 1993).

A base is a list of :class:`Wheel` (fixed, centred steerable, off-centred steerable i.e. castor,
Swedish, spherical) placed in the chassis frame {Xc, Yc} by (alpha, l) and oriented by beta,
plus optional masses (:class:`PlanarBody` for the chassis/lumped body; wheel and castor-fork
masses on each wheel). Conventions follow the thesis:

* pose xi = (x, y, theta) of {Xc, Yc} in the world; ``R(theta)`` = 0R_c;
* wheel centre at (l cos alpha, l sin alpha) (+ d (sin(alpha+beta), -cos(alpha+beta)) for a
  castor, eq. 18); wheel plane direction Xw = (sin(alpha+beta), -cos(alpha+beta)); a positive
  wheel speed phi_dot rolls the wheel along +Xw (eq. 16);
* rolling (16)/(27)/(35) and sliding (17)/(28) constraints stack into J1, J2, C1, C2
  (eqs. 36-40); C1* = [C1f; C1c] (42);
* wheels keep the order in which they are given: phi has one entry per non-spherical wheel in
  that order, beta_c one per centred steerable wheel, beta_o one per castor.

Degree of mobility delta_m = dim N(C1*) (43). Degree of steerability (44) is evaluated as
delta_s = rank C1*(beta_c) - rank C1f, which equals rank C1c under the thesis's assumption
rank C1* = rank C1f + rank C1c and also counts coordinated steering (car-like: two front wheels
steered together count once). The classification is made at the steering angles given in the
wheel list, which must therefore be a generic (non-singular), coordinated configuration.

Pure numpy.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from mobman.errors import ConfigError, ModelError

_RANK_TOL = 1e-9


class WheelType(str, Enum):
    """The five wheel types of §2.2.1-2.2.5."""

    FIXED = "fixed"
    CENTRED = "centred"  # centred orientable (steerable) wheel
    CASTOR = "castor"  # off-centred orientable wheel
    SWEDISH = "swedish"
    SPHERICAL = "spherical"


@dataclass(frozen=True)
class Wheel:
    """One wheel, with Campion's parameters and optional inertial data.

    Attributes:
        kind: The wheel type.
        alpha_rad: Angle of the wheel (or swivel axis) position in {Xc, Yc}.
        l_m: Distance of the wheel centre (or swivel axis) from the origin of {Xc, Yc}.
        beta_rad: Orientation of the wheel plane; constant for fixed/Swedish wheels, the
            initial (and classification) value for centred and castor wheels.
        radius_m: Wheel radius r.
        d_m: Castor offset d (swivel axis to wheel centre), castor wheels only.
        gamma_rad: Swedish roller angle gamma (35), Swedish wheels only; |gamma| < pi/2.
        name: Free label.
        mass_kg: Wheel mass (COM at the wheel centre).
        spin_inertia_kgm2: Inertia about the wheel axle.
        diameter_inertia_kgm2: Inertia about a (vertical) diameter.
        fork_mass_kg: Castor fork mass (rotates with beta, not with phi).
        fork_com_m: Distance of the fork COM from the swivel axis, towards the wheel centre.
        fork_inertia_kgm2: Fork inertia about the vertical axis through its COM.
    """

    kind: WheelType
    alpha_rad: float
    l_m: float
    beta_rad: float = 0.0
    radius_m: float = 0.1
    d_m: float = 0.0
    gamma_rad: float = 0.0
    name: str = ""
    mass_kg: float = 0.0
    spin_inertia_kgm2: float = 0.0
    diameter_inertia_kgm2: float = 0.0
    fork_mass_kg: float = 0.0
    fork_com_m: float = 0.0
    fork_inertia_kgm2: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", WheelType(self.kind))
        if self.kind is not WheelType.SPHERICAL and self.radius_m <= 0.0:
            raise ConfigError(f"wheel '{self.name}'.radius_m", "a positive radius", self.radius_m)
        if self.kind is WheelType.CASTOR and self.d_m == 0.0:
            raise ConfigError(f"wheel '{self.name}'.d_m", "a non-zero castor offset d", self.d_m)
        if self.kind is WheelType.SWEDISH and abs(np.cos(self.gamma_rad)) < 1e-9:
            raise ConfigError(f"wheel '{self.name}'.gamma_rad", "|gamma| < pi/2", self.gamma_rad)


@dataclass(frozen=True)
class PlanarBody:
    """A rigid body attached to the chassis.

    Mass, COM (x, y) in {Xc, Yc}, inertia about the vertical axis through its COM.
    """

    mass_kg: float = 0.0
    com_xy_m: tuple[float, float] = (0.0, 0.0)
    inertia_z_kgm2: float = 0.0


def rot2(theta: float) -> np.ndarray:
    """0R_c: the 3x3 planar rotation of eq. (4) (z row untouched)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rolling_row(w: Wheel, beta: float) -> tuple[np.ndarray, float]:
    """(row of J1, entry of J2) of the rolling constraint (16), (27) or (35)."""
    if w.kind is WheelType.SWEDISH:
        ab = w.alpha_rad + beta + w.gamma_rad
        row = np.array([-np.sin(ab), np.cos(ab), w.l_m * np.cos(beta + w.gamma_rad)])
        return row, w.radius_m * np.cos(w.gamma_rad)
    ab = w.alpha_rad + beta
    return np.array([-np.sin(ab), np.cos(ab), w.l_m * np.cos(beta)]), w.radius_m


def sliding_row(w: Wheel, beta: float) -> np.ndarray:
    """Row of C1 of the sliding constraint (17) (d = 0) or (28) (castor: + d beta_dot)."""
    ab = w.alpha_rad + beta
    d = w.d_m if w.kind is WheelType.CASTOR else 0.0
    return np.array([np.cos(ab), np.sin(ab), w.l_m * np.sin(beta) + d])


def _rank(a: np.ndarray) -> int:
    if a.size == 0:
        return 0
    return int(np.linalg.matrix_rank(a, tol=_RANK_TOL))


def null_space(a: np.ndarray) -> np.ndarray:
    """Orthonormal basis (columns) of the null space of ``a`` (3 columns)."""
    if a.size == 0:
        return np.eye(3)
    _, s, vt = np.linalg.svd(a)
    rank = int(np.sum(s > _RANK_TOL))
    return vt[rank:].T.copy()


def _pivot_rows(n: np.ndarray) -> tuple[int, ...]:
    """Rows of a basis ``n`` (3 x k) forming an invertible k x k block (greedy, first best)."""
    chosen: list[int] = []
    resid = n.copy()
    for _ in range(n.shape[1]):
        norms = np.linalg.norm(resid, axis=1)
        norms[chosen] = -1.0
        i = int(np.argmax(norms))
        chosen.append(i)
        v = resid[i] / np.linalg.norm(resid[i])
        resid = resid - np.outer(resid @ v, v)
    return tuple(sorted(chosen))


@dataclass(frozen=True)
class MobilityClass:
    """Campion's class (delta_m, delta_s) and the ranks it comes from."""

    delta_m: int
    delta_s: int
    rank_c1_star: int
    rank_c1f: int

    @property
    def label(self) -> str:
        """The class as Campion's ``(delta_m,delta_s)`` pair, e.g. ``(2,0)`` (Table 1)."""
        return f"({self.delta_m},{self.delta_s})"


@dataclass(frozen=True)
class ConfigurationDynamics:
    """H(beta) u_dot + f(beta, u) = G(beta) tau at one state (eq. 86, castor torques left out).

    Attributes:
        H: Reduced inertia matrix, delta_m x delta_m.
        f: Velocity-dependent term, delta_m.
        G: Input matrix, delta_m x N_phi (one column per wheel torque, in wheel order).
        G_castor: Input matrix of castor swivel torques tau_o, delta_m x N_o.
    """

    H: np.ndarray
    f: np.ndarray
    G: np.ndarray
    G_castor: np.ndarray

    def acceleration(
        self, tau_wheels: np.ndarray, tau_castor: np.ndarray | None = None
    ) -> np.ndarray:
        """u_dot = H^-1 (G tau - f)."""
        rhs = self.G @ np.asarray(tau_wheels, dtype=float) - self.f
        if tau_castor is not None:
            rhs = rhs + self.G_castor @ np.asarray(tau_castor, dtype=float)
        return np.linalg.solve(self.H, rhs)


@dataclass(frozen=True)
class WheeledBase:
    """A wheeled mobile robot: wheels (and optional inertial data) in the chassis frame.

    Attributes:
        wheels: The wheels, in the order used for phi, beta_c and beta_o.
        body: The chassis (or the lumped rigid body of everything carried by the chassis).
        pivots: Rows of Sigma fixed to the identity (chosen at the given steering angles if
            None); Sigma(beta_c) is the unique null-space basis of C1*(beta_c) with
            Sigma[pivots] = I, so it is continuous in beta_c.
    """

    wheels: tuple[Wheel, ...]
    body: PlanarBody = field(default_factory=PlanarBody)
    pivots: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "wheels", tuple(self.wheels))
        if not self.wheels:
            raise ConfigError("wheels", "at least one wheel", [])
        if self.pivots is None:
            n = null_space(self.c1_star(self.beta_c0))
            if n.shape[1] == 0:
                raise ModelError(
                    "the base cannot move: rank C1* = 3 (no instantaneous centre of rotation)",
                    hint="put fixed wheels on one common axle and coordinate the steering angles",
                )
            object.__setattr__(self, "pivots", _pivot_rows(n))

    # ----- bookkeeping -------------------------------------------------------------------
    def _idx(self, *kinds: WheelType) -> list[int]:
        return [i for i, w in enumerate(self.wheels) if w.kind in kinds]

    @property
    def centred(self) -> list[int]:
        """Indices of the centred orientable wheels (steered about their centre)."""
        return self._idx(WheelType.CENTRED)

    @property
    def castors(self) -> list[int]:
        """Indices of the off-centred orientable (castor) wheels."""
        return self._idx(WheelType.CASTOR)

    @property
    def rolling(self) -> list[int]:
        """Wheels with a rolling constraint (all but spherical), in phi order."""
        return [i for i, w in enumerate(self.wheels) if w.kind is not WheelType.SPHERICAL]

    @property
    def n_c(self) -> int:
        """N_c: number of centred orientable wheels."""
        return len(self.centred)

    @property
    def n_o(self) -> int:
        """N_o: number of castor wheels."""
        return len(self.castors)

    @property
    def n_phi(self) -> int:
        """N_phi: number of wheels with a rolling constraint (all but spherical)."""
        return len(self.rolling)

    @property
    def beta_c0(self) -> np.ndarray:
        """Initial steering angles beta_c of the centred orientable wheels [rad] (N_c,)."""
        return np.array([self.wheels[i].beta_rad for i in self.centred])

    @property
    def beta_o0(self) -> np.ndarray:
        """Initial angles beta_o of the castor wheels [rad] (N_o,)."""
        return np.array([self.wheels[i].beta_rad for i in self.castors])

    def _betas(self, beta_c: np.ndarray | None, beta_o: np.ndarray | None) -> np.ndarray:
        betas = np.array([w.beta_rad for w in self.wheels], dtype=float)
        if beta_c is not None:
            betas[self.centred] = beta_c
        if beta_o is not None:
            betas[self.castors] = beta_o
        return betas

    # ----- constraint matrices (36)-(42) -------------------------------------------------
    def j1(self, beta_c: np.ndarray | None = None, beta_o: np.ndarray | None = None) -> np.ndarray:
        """J1(beta_c, beta_o), N_phi x 3 (38)."""
        betas = self._betas(beta_c, beta_o)
        rows = [rolling_row(self.wheels[i], betas[i])[0] for i in self.rolling]
        return np.array(rows).reshape(-1, 3)

    def j2(self) -> np.ndarray:
        """J2: diag(r) (r cos gamma for Swedish wheels), N_phi x N_phi."""
        return np.diag([rolling_row(self.wheels[i], 0.0)[1] for i in self.rolling])

    def _c1_of(self, idx: list[int], betas: np.ndarray) -> np.ndarray:
        return np.array([sliding_row(self.wheels[i], betas[i]) for i in idx]).reshape(-1, 3)

    def c1(self, beta_c: np.ndarray | None = None, beta_o: np.ndarray | None = None) -> np.ndarray:
        """C1(beta_c, beta_o) = [C1f; C1c; C1o] (39)."""
        betas = self._betas(beta_c, beta_o)
        idx = self._idx(WheelType.FIXED) + self.centred + self.castors
        return self._c1_of(idx, betas)

    def c2(self) -> np.ndarray:
        """C2 = [0; 0; C2o] (40), with C2o = diag(d) of the castors."""
        nf, nc = len(self._idx(WheelType.FIXED)), self.n_c
        out = np.zeros((nf + nc + self.n_o, self.n_o))
        for k, i in enumerate(self.castors):
            out[nf + nc + k, k] = self.wheels[i].d_m
        return out

    def c1f(self) -> np.ndarray:
        """C1f: the sliding-constraint (no lateral slip) rows of the fixed wheels (eqs. 36-40)."""
        return self._c1_of(self._idx(WheelType.FIXED), self._betas(None, None))

    def c1c(self, beta_c: np.ndarray | None = None) -> np.ndarray:
        """C1c(beta_c): the sliding-constraint rows of the centred orientable wheels (eqs. 36-40)."""
        return self._c1_of(self.centred, self._betas(beta_c, None))

    def c1o(self, beta_o: np.ndarray | None = None) -> np.ndarray:
        """C1o(beta_o): the sliding-constraint rows of the castor wheels (eqs. 36-40)."""
        return self._c1_of(self.castors, self._betas(None, beta_o))

    def c1_star(self, beta_c: np.ndarray | None = None) -> np.ndarray:
        """C1*(beta_c) = [C1f; C1c(beta_c)] (42)."""
        return np.vstack([self.c1f(), self.c1c(beta_c)]).reshape(-1, 3)

    # ----- mobility (43)-(47), Table 1 ---------------------------------------------------
    def mobility(self, beta_c: np.ndarray | None = None) -> MobilityClass:
        """delta_m = dim N(C1*) (43), delta_s (44), checked against (45)-(47).

        Raises:
            ModelError: if the wheel layout is not one of the five classes of Table 1.
        """
        r_star = _rank(self.c1_star(beta_c))
        r_f = _rank(self.c1f())
        cls = MobilityClass(3 - r_star, r_star - r_f, r_star, r_f)
        if (cls.delta_m, cls.delta_s) not in ((3, 0), (2, 0), (2, 1), (1, 1), (1, 2)):
            raise ModelError(
                f"wheel layout gives (delta_m, delta_s) = {cls.label}, not a class of Table 1",
                hint="fixed wheels must share one axle (rank C1f <= 1) and steering be coordinated",
                delta_m=cls.delta_m,
                delta_s=cls.delta_s,
            )
        return cls

    def sigma(self, beta_c: np.ndarray | None = None) -> np.ndarray:
        """Sigma(beta_c), 3 x delta_m: a basis of N(C1*(beta_c)) with Sigma[pivots] = I (48)."""
        n = null_space(self.c1_star(beta_c))
        assert self.pivots is not None
        if n.shape[1] != len(self.pivots):
            raise ModelError(
                "the degree of mobility changed at these steering angles (singular steering)",
                hint="avoid steering angles where the wheels' instantaneous centres coincide",
            )
        block = n[list(self.pivots)]
        if abs(np.linalg.det(block)) < 1e-9:
            raise ModelError(
                "Sigma pivot block singular at these steering angles",
                hint="construct the WheeledBase with pivots chosen at these angles",
            )
        return n @ np.linalg.inv(block)

    # ----- kinematic models (50), (58)-(59) ----------------------------------------------
    def pose_model(self, xi: np.ndarray, beta_c: np.ndarray | None = None) -> np.ndarray:
        """B(x) of the pose kinematic model x_dot = B(x) u (50); x = (xi, beta_c), u = (eta, zeta)."""
        s = self.sigma(beta_c)
        dm, nc = s.shape[1], self.n_c
        b = np.zeros((3 + nc, dm + nc))
        b[:3, :dm] = rot2(float(xi[2])) @ s
        b[3:, dm:] = np.eye(nc)
        return b

    def split_q(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Q = (xi, beta_c, beta_o, phi) (57) -> its four parts."""
        nc, no = self.n_c, self.n_o
        return q[:3], q[3 : 3 + nc], q[3 + nc : 3 + nc + no], q[3 + nc + no :]

    @property
    def n_q(self) -> int:
        """Size of the configuration q = (xi, beta_c, beta_o, phi): 3 + N_c + N_o + N_phi."""
        return 3 + self.n_c + self.n_o + self.n_phi

    def d_matrix(self, beta_o: np.ndarray | None = None) -> np.ndarray:
        """D(beta_o) = -C2o^-1 C1o(beta_o) (53)."""
        d = np.array([self.wheels[i].d_m for i in self.castors])
        return -self.c1o(beta_o) / d[:, None] if self.n_o else np.zeros((0, 3))

    def e_matrix(
        self, beta_c: np.ndarray | None = None, beta_o: np.ndarray | None = None
    ) -> np.ndarray:
        """E(beta_c, beta_o) = -J2^-1 J1(beta_c, beta_o) (54)."""
        r = np.diag(self.j2())
        return -self.j1(beta_c, beta_o) / r[:, None]

    def configuration_model(self, q: np.ndarray) -> np.ndarray:
        """S(q) of q_dot = S(q) u (58)-(59), n_q x (delta_m + N_c)."""
        xi, bc, bo, _ = self.split_q(np.asarray(q, dtype=float))
        s = self.sigma(bc)
        dm, nc, no = s.shape[1], self.n_c, self.n_o
        out = np.zeros((self.n_q, dm + nc))
        out[:3, :dm] = rot2(float(xi[2])) @ s
        out[3 : 3 + nc, dm:] = np.eye(nc)
        out[3 + nc : 3 + nc + no, :dm] = self.d_matrix(bo) @ s
        out[3 + nc + no :, :dm] = self.e_matrix(bc, bo) @ s
        return out

    def constraint_residuals(self, q: np.ndarray, q_dot: np.ndarray) -> np.ndarray:
        """Left-hand sides of (36) and (37) at (q, q_dot): all zero on admissible motions."""
        xi, bc, bo, _ = self.split_q(np.asarray(q, dtype=float))
        dxi, _, dbo, dphi = self.split_q(np.asarray(q_dot, dtype=float))
        body = rot2(float(xi[2])).T @ dxi
        roll = self.j1(bc, bo) @ body + self.j2() @ dphi
        slide = self.c1(bc, bo) @ body + self.c2() @ dbo
        return np.concatenate([roll, slide])

    # ----- dynamics (61)-(86), App. B ----------------------------------------------------
    def _check_dynamics(self) -> None:
        if self.n_c:
            raise ModelError(
                "the dynamic model is implemented for bases with fixed, castor and Swedish wheels",
                hint="model centred steerable wheels kinematically (zeta = beta_c_dot) only",
            )

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Generalised inertia M(q) of the kinetic energy T = 1/2 q_dot^T M(q) q_dot (69, 260).

        Summed over the chassis body, the wheels (translation, rotation about the vertical, spin)
        and the castor forks; q = (xi, beta_o, phi).
        """
        self._check_dynamics()
        q = np.asarray(q, dtype=float)
        n = self.n_q
        theta = q[2]
        r = rot2(theta)[:2, :2]
        dr = np.array([[-np.sin(theta), -np.cos(theta)], [np.cos(theta), -np.sin(theta)]])
        m = np.zeros((n, n))

        def add_point(
            mass: float,
            p_body: np.ndarray,
            dp_dbeta: np.ndarray | None,
            k_beta: int | None,
            inertia_z: float,
        ) -> None:
            jac = np.zeros((2, n))
            jac[:, :2] = np.eye(2)
            jac[:, 2] = dr @ p_body
            yaw = np.zeros(n)
            yaw[2] = 1.0
            if k_beta is not None and dp_dbeta is not None:
                jac[:, k_beta] = r @ dp_dbeta
                yaw[k_beta] = 1.0
            m[:] += mass * jac.T @ jac + inertia_z * np.outer(yaw, yaw)

        body = self.body
        add_point(
            body.mass_kg, np.asarray(body.com_xy_m, dtype=float), None, None, body.inertia_z_kgm2
        )
        castor_col = {i: 3 + k for k, i in enumerate(self.castors)}
        phi_col = {i: 3 + self.n_o + k for k, i in enumerate(self.rolling)}
        for i, w in enumerate(self.wheels):
            base = np.array([w.l_m * np.cos(w.alpha_rad), w.l_m * np.sin(w.alpha_rad)])
            if w.kind is WheelType.CASTOR:
                k = castor_col[i]
                beta = q[k]
                u = np.array([np.sin(w.alpha_rad + beta), -np.cos(w.alpha_rad + beta)])
                du = np.array([np.cos(w.alpha_rad + beta), np.sin(w.alpha_rad + beta)])
                add_point(w.mass_kg, base + w.d_m * u, w.d_m * du, k, w.diameter_inertia_kgm2)
                add_point(
                    w.fork_mass_kg,
                    base + w.fork_com_m * u,
                    w.fork_com_m * du,
                    k,
                    w.fork_inertia_kgm2,
                )
            else:
                add_point(w.mass_kg, base, None, None, w.diameter_inertia_kgm2)
            if i in phi_col:
                m[phi_col[i], phi_col[i]] += w.spin_inertia_kgm2
        return m

    def configuration_dynamics(
        self, q: np.ndarray, u: np.ndarray, h: float = 1e-6
    ) -> ConfigurationDynamics:
        """H(beta) u_dot + f(beta, u) = G(beta) tau (76)/(86), computed numerically.

        Lagrange-d'Alembert: with q_dot = S(q) u, S^T [M q_ddot + c(q, q_dot)] = S^T Q, where
        c_k = sum_ij (dM_kj/dq_i - 1/2 dM_ij/dq_k) q_dot_i q_dot_j; the multipliers of (61)-(63)
        vanish because S spans the admissible velocities (66)-(67). Derivatives of M and S are
        central finite differences with step ``h``. Equivalent to (75)-(78) of the thesis.

        Args:
            q: (xi, beta_o, phi).
            u: eta (delta_m).
            h: Finite-difference step.
        """
        self._check_dynamics()
        q = np.asarray(q, dtype=float)
        u = np.asarray(u, dtype=float)
        s = self.configuration_model(q)
        q_dot = s @ u
        m = self.mass_matrix(q)
        n = self.n_q
        dm = np.zeros((n, n, n))
        for i in range(3, 3 + self.n_o):  # M depends on theta and beta_o only
            e = np.zeros(n)
            e[i] = h
            dm[i] = (self.mass_matrix(q + e) - self.mass_matrix(q - e)) / (2 * h)
        e = np.zeros(n)
        e[2] = h
        dm[2] = (self.mass_matrix(q + e) - self.mass_matrix(q - e)) / (2 * h)
        c = np.einsum("i,ikj,j->k", q_dot, dm, q_dot) - 0.5 * np.einsum(
            "i,kij,j->k", q_dot, dm, q_dot
        )
        s_dot = (
            self.configuration_model(q + h * q_dot) - self.configuration_model(q - h * q_dot)
        ) / (2 * h)
        hh = s.T @ m @ s
        f = s.T @ (m @ s_dot @ u + c)
        g = s[3 + self.n_o :].T.copy()
        g_castor = s[3 : 3 + self.n_o].T.copy()
        return ConfigurationDynamics(H=hh, f=f, G=g, G_castor=g_castor)


# ----- loading -----------------------------------------------------------------------------
def _wheel_from_dict(d: dict[str, Any], where: str) -> Wheel:
    known = set(Wheel.__dataclass_fields__)
    extra = set(d) - known
    if extra:
        raise ConfigError(f"{where}", f"keys among {sorted(known)}", sorted(extra))
    if "kind" not in d:
        raise ConfigError(f"{where}.kind", "one of " + ", ".join(k.value for k in WheelType), None)
    try:
        return Wheel(**d)
    except (TypeError, ValueError) as exc:
        raise ConfigError(where, "a valid wheel", d) from exc


def base_from_dict(data: dict[str, Any], source: str = "") -> WheeledBase:
    """A :class:`WheeledBase` from ``{"wheels": [{kind, alpha_rad, l_m, ...}], "body": {...}}``.

    Angles may also be given in degrees as ``alpha_deg``, ``beta_deg``, ``gamma_deg``.
    """
    if not isinstance(data, dict) or not isinstance(data.get("wheels"), list):
        raise ConfigError("wheels", "a list of wheels", data, source=source)
    wheels = []
    for k, wd in enumerate(data["wheels"]):
        wd = dict(wd)
        for key in ("alpha", "beta", "gamma"):
            if f"{key}_deg" in wd:
                wd[f"{key}_rad"] = float(np.deg2rad(wd.pop(f"{key}_deg")))
        wheels.append(_wheel_from_dict(wd, f"wheels[{k}]"))
    body = PlanarBody(**data["body"]) if "body" in data else PlanarBody()
    if "com_xy_m" in data.get("body", {}):
        body = replace(body, com_xy_m=tuple(data["body"]["com_xy_m"]))
    return WheeledBase(tuple(wheels), body)


def load_base(path: str | Path) -> WheeledBase:
    """Load a wheel file (YAML or JSON, see :func:`base_from_dict`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError("wheels", "a readable wheel file", str(path)) from exc
    if path.suffix.lower() == ".json":
        data = json.loads(text)
    else:
        import yaml

        data = yaml.safe_load(text)
    return base_from_dict(data, source=str(path))


def wheel_positions(base: WheeledBase, q: np.ndarray) -> np.ndarray:
    """World (x, y) of every wheel centre at configuration q (N x 2), from the geometry (18)."""
    xi, bc, bo, _ = base.split_q(np.asarray(q, dtype=float))
    betas = base._betas(bc, bo)
    r = rot2(float(xi[2]))[:2, :2]
    out = []
    for i, w in enumerate(base.wheels):
        p = np.array([w.l_m * np.cos(w.alpha_rad), w.l_m * np.sin(w.alpha_rad)])
        if w.kind is WheelType.CASTOR:
            p = p + w.d_m * np.array(
                [np.sin(w.alpha_rad + betas[i]), -np.cos(w.alpha_rad + betas[i])]
            )
        out.append(xi[:2] + r @ p)
    return np.array(out)


def wheel_plane_directions(base: WheeledBase, q: np.ndarray) -> np.ndarray:
    """World unit vectors Xw of every wheel plane (N x 2), Psi = alpha + beta - pi/2 (+ gamma)."""
    xi, bc, bo, _ = base.split_q(np.asarray(q, dtype=float))
    betas = base._betas(bc, bo)
    out = []
    for i, w in enumerate(base.wheels):
        psi = xi[2] + w.alpha_rad + betas[i] - np.pi / 2
        out.append([np.cos(psi), np.sin(psi)])
    return np.array(out)


__all__: Sequence[str] = (
    "WheelType",
    "Wheel",
    "PlanarBody",
    "MobilityClass",
    "ConfigurationDynamics",
    "WheeledBase",
    "rolling_row",
    "sliding_row",
    "null_space",
    "rot2",
    "base_from_dict",
    "load_base",
    "wheel_positions",
    "wheel_plane_directions",
)
