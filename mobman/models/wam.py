"""Barrett WAM 7-DOF: DH kinematics (thesis §2.3.2) and Lagrange–Euler dynamics (thesis §2.4).

All robot numbers live here (with their sources) and ``robots/make_wam_urdf.py`` builds
``robots/wam.urdf`` from them, so the URDF (PyBullet, Pinocchio) and this model cannot drift.

Frames:
    * ``mount``: the arm's mounting origin, a corner of the base plate (the URDF root ``wam_mount``).
    * ``shoulder`` = DH frame 0: z₀ along joint 1 pointing up into the arm, at
      :data:`T_SHOULDER_IN_MOUNT` (eq. 131) from the mount, **same orientation as the mount**.
      The thesis's extra Table-3 row "0: α = −π" is *not* applied: (131) itself is a pure
      translation, and Rx(−π) would point z₀ down (an arm hanging under its base). The FK checks
      below are relative to this frame 0.
    * DH frame i (i = 1..7) is attached after joint i; frame 7 is the tool (d₇ = 0.06 m in the thesis,
      0.0609 m in libbarrett).

Gravity is (0, 0, −9.81) m/s² in the mount frame, hence also in the shoulder frame.

Sources of the numbers (public data, no file of those projects copied): DH table libbarrett
``wam7w.conf`` / thesis Table 3; shoulder offset (0.22, 0.14, 0.346) m, thesis eq. (131) and
``ufrgs_wam``; inertial data Barrett "WAM Inertial Specifications AC-02" via OpenRAVE
``wam7.kinbody.xml`` (link-1 mass 10.76768767 kg as in libbarrett; OpenRAVE lists 8.3936); limits
and rotor inertias OpenRAVE, torque saturation libbarrett; poses libbarrett (home
(0, −2, 0, 3.13, 0, 0, 0)) and the thesis / ``ufrgs_wam`` scripts (home (0, −2, 0, 3.1, 0, 0, 0),
initial (0, 0.75, 0, 1.5, 0, 0.9, 0)).

Reference checks (the tests hold them):
    * Forward kinematics, tool = DH frame 7 with d₇ = 0.06 m, in the shoulder frame 0:

      ======================================  ================================  ===================
      q [rad]                                 tool position [m]                 wrist centre [m]
      ======================================  ================================  ===================
      all zero                                (0, 0, 0.91), R = I               (0, 0, 0.85)
      (0, π/2, 0, 0, 0, 0, 0)                 (0.91, 0, 0)
      (0, 0, 0, π/2, 0, 0, 0)                 (0.405, 0, 0.595),                (0.345, 0, 0.595)
                                              R rows [0 0 1; 0 1 0; −1 0 0]
      (0, −2, 0, 3.13, 0, 0, 0) (libbarrett)  (−0.21245, 0, 0.00633)            (−0.26672, 0, −0.01927)
      ======================================  ================================  ===================

    * Shoulder–wrist distance (inverse kinematics, :mod:`mobman.models.wam_ik`):
      |SW|² = l_U² + l_F² + 2 l_U l_F cos(θ4 − φ_off), l_U = √(d3² + a3²) = 0.5518378 m,
      l_F = √(d5² + a4²) = 0.3033562 m, φ_off = atan(a3/d3) + atan(|a4|/d5) = 0.2305263 rad;
      the wrist centre is reachable for |SW| ≤ 0.855194 m (0.85 m with the arm straight, θ4 = 0).
    * Dynamics: at :data:`INITIAL` the joint-2 holding torque is about −21 N·m. Public URDFs that
      leave Barrett's COMs in DH frame i instead of moving them into the URDF link frame
      (COM_urdf = R c + p, L_urdf = R L Rᵀ) get −8.0 N·m there.
"""

from __future__ import annotations

from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError
from mobman.models.dh import DHRow, chain_frames, dh_transforms

__all__ = [
    "N_JOINTS",
    "JOINT_NAMES",
    "LINK_NAMES",
    "D7_THESIS_M",
    "D7_LIBBARRETT_M",
    "DH_A_M",
    "DH_ALPHA_RAD",
    "DH_D_M",
    "WAM_DH",
    "wam_dh",
    "POSITION_LIMITS_RAD",
    "POSITION_LOWER_RAD",
    "POSITION_UPPER_RAD",
    "VELOCITY_LIMITS_RAD_S",
    "EFFORT_LIMITS_NM",
    "TORQUE_SATURATION_LIBBARRETT_NM",
    "ROTOR_INERTIAS_KG_M2",
    "LINK_MASSES_KG",
    "LINK_COMS_IN_DH_M",
    "LINK_INERTIAS_ABOUT_COM_IN_DH_KG_M2",
    "BASE_MASS_KG",
    "BASE_COM_IN_SHOULDER_M",
    "BASE_INERTIA_ABOUT_COM_KG_M2",
    "GRAVITY_IN_SHOULDER_M_S2",
    "T_SHOULDER_IN_MOUNT",
    "T_SHOULDER_IN_MOUNT_THESIS_PRINTED",
    "HOME",
    "HOME_LIBBARRETT",
    "INITIAL",
    "ZERO",
    "link_transforms",
    "joint_frames",
    "forward_kinematics",
    "forward_kinematics_in_mount",
    "wrist_centre",
    "pseudo_inertia",
    "PSEUDO_INERTIAS",
    "lagrange_euler_dynamics",
    "lagrange_euler_mass_matrix",
    "lagrange_euler_velocity_terms",
    "lagrange_euler_gravity",
    "lagrange_euler_dynamics_literal",
]

N_JOINTS = 7
JOINT_NAMES: tuple[str, ...] = tuple(f"wam_joint_{i}" for i in range(1, N_JOINTS + 1))
#: Moving links; ``wam_link_base`` is the fixed base housing, ``wam_tool`` the fixed tool frame.
LINK_NAMES: tuple[str, ...] = tuple(f"wam_link_{i}" for i in range(1, N_JOINTS + 1))

# ---------------------------------------------------------------------------------------------
# Kinematics: standard DH, libbarrett wam7w.conf / thesis Table 3 (d in metres, not rad).
# ---------------------------------------------------------------------------------------------
D7_THESIS_M = 0.06
D7_LIBBARRETT_M = 0.0609

_HALF_PI = np.pi / 2
DH_A_M: NDArray[np.float64] = np.array([0.0, 0.0, 0.045, -0.045, 0.0, 0.0, 0.0])
DH_ALPHA_RAD: NDArray[np.float64] = np.array(
    [-_HALF_PI, _HALF_PI, -_HALF_PI, _HALF_PI, -_HALF_PI, _HALF_PI, 0.0]
)
#: d_i with the thesis's d₇; use :func:`wam_dh` for another d₇.
DH_D_M: NDArray[np.float64] = np.array([0.0, 0.0, 0.55, 0.0, 0.3, 0.0, D7_THESIS_M])
for _array in (DH_A_M, DH_ALPHA_RAD, DH_D_M):
    _array.flags.writeable = False


def wam_dh(d7: float = D7_THESIS_M) -> tuple[DHRow, ...]:
    """The WAM DH table (thesis Table 3 without the non-DH row 0) with a chosen tool offset.

    Args:
        d7: Tool offset d₇ along z₆ [m] (0.06 thesis, 0.0609 libbarrett).

    Returns:
        Seven :class:`DHRow` (a [m], α [rad], d [m]).
    """
    d = DH_D_M.copy()
    d[6] = d7
    return tuple(
        DHRow(float(a), float(al), float(di)) for a, al, di in zip(DH_A_M, DH_ALPHA_RAD, d)
    )


WAM_DH: tuple[DHRow, ...] = wam_dh(D7_THESIS_M)

# ---------------------------------------------------------------------------------------------
# Limits (OpenRAVE's WAM description, module docstring "Sources"). EFFORT_LIMITS_NM are OpenRAVE's peak torques, used as the URDF
# effort limits; libbarrett saturates its commands much lower (TORQUE_SATURATION_LIBBARRETT_NM).
# ---------------------------------------------------------------------------------------------
POSITION_LOWER_RAD: NDArray[np.float64] = np.array([-2.6, -2.0, -2.8, -0.9, -4.8, -1.6, -2.2])
POSITION_UPPER_RAD: NDArray[np.float64] = np.array([2.6, 2.0, 2.8, 3.1, 1.3, 1.6, 2.2])
#: Shape (7, 2): [lower, upper] per joint [rad].
POSITION_LIMITS_RAD: NDArray[np.float64] = np.stack(
    [POSITION_LOWER_RAD, POSITION_UPPER_RAD], axis=1
)
VELOCITY_LIMITS_RAD_S: NDArray[np.float64] = np.array([1.57, 1.05, 2.09, 2.09, 4.19, 4.19, 1.05])
EFFORT_LIMITS_NM: NDArray[np.float64] = np.array([77.3, 160.6, 95.6, 29.4, 11.6, 11.6, 2.7])
TORQUE_SATURATION_LIBBARRETT_NM: NDArray[np.float64] = np.array(
    [25.0, 20.0, 15.0, 15.0, 5.0, 5.0, 5.0]
)
#: Rotor inertias reflected at the joints (OpenRAVE); NOT in the URDF nor in the dynamics below.
ROTOR_INERTIAS_KG_M2: NDArray[np.float64] = np.array(
    [0.201, 0.182, 0.067, 0.034, 0.0033, 0.0033, 0.00047]
)

# ---------------------------------------------------------------------------------------------
# Inertial data: Barrett "WAM Inertial Specifications AC-02", 7-DOF (via OpenRAVE wam7.kinbody.xml;
# link-1 mass from libbarrett). COM and inertia tensor about the COM, expressed in DH frame i.
# ---------------------------------------------------------------------------------------------
LINK_MASSES_KG: NDArray[np.float64] = np.array(
    [10.76768767, 3.87493756, 1.80228141, 2.40016804, 0.12376019, 0.41797364, 0.06864753]
)
LINK_COMS_IN_DH_M: NDArray[np.float64] = np.array(
    [
        [-0.00443422, 0.12189039, -0.00066489],
        [-0.00236983, 0.03105614, 0.01542114],
        [-0.03825858, 0.20750770, 0.00003309],
        [0.00498512, -0.00022942, 0.13271662],
        [0.00008921, 0.00511217, 0.00435824],
        [-0.00012262, -0.01703194, 0.02468336],
        [-0.00007974, 0.00016313, -0.00323552],
    ]
)


def _symmetric(
    ixx: float, ixy: float, ixz: float, iyy: float, iyz: float, izz: float
) -> NDArray[np.float64]:
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


LINK_INERTIAS_ABOUT_COM_IN_DH_KG_M2: NDArray[np.float64] = np.array(
    [
        _symmetric(0.13488033, -0.00213041, -0.00012485, 0.11328369, 0.00068555, 0.09046330),
        _symmetric(0.02140958, 0.00027172, 0.00002461, 0.01377875, -0.00181920, 0.01558906),
        _symmetric(0.05911077, -0.00249612, 0.00000738, 0.00324550, -0.00001767, 0.05927043),
        _symmetric(0.01491672, 0.00001741, -0.00150604, 0.01482922, -0.00002109, 0.00294463),
        _symmetric(0.00005029, 0.00000020, -0.00000005, 0.00007582, -0.00000359, 0.00006270),
        _symmetric(0.00055516, 0.00000061, -0.00000074, 0.00024367, -0.00004590, 0.00045358),
        _symmetric(0.00003773, -0.00000019, 0.0, 0.00003806, 0.0, 0.00007408),
    ]
)
#: Fixed base housing (does not move, so it never enters the fixed-base arm dynamics).
BASE_MASS_KG = 9.97059584
BASE_COM_IN_SHOULDER_M: NDArray[np.float64] = np.array([-0.02017671, 0.0, -0.26604706])
BASE_INERTIA_ABOUT_COM_KG_M2: NDArray[np.float64] = _symmetric(
    0.10916849, 0.00640270, 0.02557874, 0.18294303, 0.00161433, 0.11760385
)
for _array in (
    POSITION_LOWER_RAD,
    POSITION_UPPER_RAD,
    POSITION_LIMITS_RAD,
    VELOCITY_LIMITS_RAD_S,
    EFFORT_LIMITS_NM,
    TORQUE_SATURATION_LIBBARRETT_NM,
    ROTOR_INERTIAS_KG_M2,
    LINK_MASSES_KG,
    LINK_COMS_IN_DH_M,
    LINK_INERTIAS_ABOUT_COM_IN_DH_KG_M2,
    BASE_COM_IN_SHOULDER_M,
    BASE_INERTIA_ABOUT_COM_KG_M2,
):
    _array.flags.writeable = False

GRAVITY_IN_SHOULDER_M_S2: NDArray[np.float64] = np.array([0.0, 0.0, -9.81])
GRAVITY_IN_SHOULDER_M_S2.flags.writeable = False

#: Shoulder (DH frame 0) in the mount frame: eq. (131) with its bottom-right entry corrected to 1.
T_SHOULDER_IN_MOUNT: NDArray[np.float64] = np.array(
    [[1.0, 0.0, 0.0, 0.22], [0.0, 1.0, 0.0, 0.14], [0.0, 0.0, 1.0, 0.346], [0.0, 0.0, 0.0, 1.0]]
)
#: Eq. (131) as printed (bottom-right 0: not a homogeneous transform; kept to document the slip).
T_SHOULDER_IN_MOUNT_THESIS_PRINTED: NDArray[np.float64] = np.array(
    [[1.0, 0.0, 0.0, 0.22], [0.0, 1.0, 0.0, 0.14], [0.0, 0.0, 1.0, 0.346], [0.0, 0.0, 0.0, 0.0]]
)
T_SHOULDER_IN_MOUNT.flags.writeable = False
T_SHOULDER_IN_MOUNT_THESIS_PRINTED.flags.writeable = False

# Named poses [rad] (thesis / ufrgs_wam scripts; libbarrett home).
HOME: NDArray[np.float64] = np.array([0.0, -2.0, 0.0, 3.1, 0.0, 0.0, 0.0])
HOME_LIBBARRETT: NDArray[np.float64] = np.array([0.0, -2.0, 0.0, 3.13, 0.0, 0.0, 0.0])
INITIAL: NDArray[np.float64] = np.array([0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0])
ZERO: NDArray[np.float64] = np.zeros(N_JOINTS)
for _array in (HOME, HOME_LIBBARRETT, INITIAL, ZERO):
    _array.flags.writeable = False


# ---------------------------------------------------------------------------------------------
# Forward kinematics (eqs. 128, 130)
# ---------------------------------------------------------------------------------------------
def _joint_vector(q: ArrayLike, name: str = "q") -> NDArray[np.float64]:
    array = np.asarray(q, dtype=float)
    if array.shape != (N_JOINTS,):
        raise ModelError(
            f"{name} must have shape (7,), got {array.shape}",
            hint="pass one value per WAM joint, wam_joint_1 first",
            shape=array.shape,
        )
    return array


def _d_vector(d7: float) -> NDArray[np.float64]:
    if d7 == D7_THESIS_M:
        return DH_D_M
    d = DH_D_M.copy()
    d[6] = d7
    return d


def link_transforms(q: ArrayLike, d7: float = D7_THESIS_M) -> NDArray[np.float64]:
    """The seven DH link transforms ⁱ⁻¹Aᵢ(qᵢ) of the WAM (eq. 128, Table 3).

    Args:
        q: Joint angles (7,) [rad].
        d7: Tool offset d₇ [m].

    Returns:
        Array (7, 4, 4); entry i−1 is ⁱ⁻¹Aᵢ.
    """
    return dh_transforms(_joint_vector(q), DH_A_M, DH_ALPHA_RAD, _d_vector(d7))


def joint_frames(q: ArrayLike, d7: float = D7_THESIS_M) -> NDArray[np.float64]:
    """Every DH frame of the WAM in the shoulder frame 0 (eq. 130 without ᵇᵃˢᵉT₀).

    Args:
        q: Joint angles (7,) [rad].
        d7: Tool offset d₇ [m].

    Returns:
        Array (8, 4, 4); entry i is ⁰Tᵢ (entry 0 the identity, entry 7 the tool).
    """
    return chain_frames(link_transforms(q, d7))


def forward_kinematics(q: ArrayLike, d7: float = D7_THESIS_M) -> NDArray[np.float64]:
    """Tool pose (DH frame 7) in the shoulder frame 0 (eq. 130 from frame 0).

    Args:
        q: Joint angles (7,) [rad].
        d7: Tool offset d₇ [m] (0.06 thesis, 0.0609 libbarrett).

    Returns:
        4×4 homogeneous transform ⁰T₇.
    """
    transforms = link_transforms(q, d7)
    pose = transforms[0]
    for i in range(1, N_JOINTS):
        pose = pose @ transforms[i]
    return cast("NDArray[np.float64]", pose)


def forward_kinematics_in_mount(q: ArrayLike, d7: float = D7_THESIS_M) -> NDArray[np.float64]:
    """Tool pose in the mount frame: ᵇᵃˢᵉT₇ = ᵇᵃˢᵉT₀ · ⁰T₇ (eqs. 130–131).

    Args:
        q: Joint angles (7,) [rad].
        d7: Tool offset d₇ [m].

    Returns:
        4×4 homogeneous transform of the tool in the mount frame.
    """
    return T_SHOULDER_IN_MOUNT @ forward_kinematics(q, d7)


def wrist_centre(q: ArrayLike) -> NDArray[np.float64]:
    """Wrist centre (origin of DH frames 5 and 6, where the three wrist axes meet) in frame 0.

    Args:
        q: Joint angles (7,) [rad] (only q₁..q₄ matter).

    Returns:
        Position (3,) [m] in the shoulder frame 0.
    """
    transforms = link_transforms(q)
    pose = transforms[0] @ transforms[1] @ transforms[2] @ transforms[3] @ transforms[4]
    return cast("NDArray[np.float64]", pose[:3, 3].copy())


# ---------------------------------------------------------------------------------------------
# Lagrange–Euler dynamics (thesis §2.4, eqs. 177–189)
# ---------------------------------------------------------------------------------------------
def pseudo_inertia(
    mass_kg: float, com_m: ArrayLike, inertia_about_com_kg_m2: ArrayLike
) -> NDArray[np.float64]:
    """Pseudo-inertia Jᵢ = ∫ ⁱrᵢ ⁱrᵢᵀ dm of a link, in the link's own frame (§2.4.2).

    With Σ = ∫ r rᵀ dm = m c cᵀ + (tr L / 2)·1 − L (L the inertia tensor about the COM c):
    Jᵢ = [[Σ, m c], [m cᵀ, m]].

    Args:
        mass_kg: Link mass [kg].
        com_m: Centre of mass (3,) in the link frame [m].
        inertia_about_com_kg_m2: Inertia tensor (3, 3) about the COM, link-frame axes [kg·m²].

    Returns:
        The 4×4 symmetric pseudo-inertia matrix.
    """
    com = np.asarray(com_m, dtype=float)
    inertia = np.asarray(inertia_about_com_kg_m2, dtype=float)
    second_moment = mass_kg * np.outer(com, com) + 0.5 * np.trace(inertia) * np.eye(3) - inertia
    j = np.empty((4, 4))
    j[:3, :3] = second_moment
    j[:3, 3] = mass_kg * com
    j[3, :3] = mass_kg * com
    j[3, 3] = mass_kg
    return j


#: Pseudo-inertias J₁..J₇ (7, 4, 4) in DH frames 1..7, from the AC-02 data above.
PSEUDO_INERTIAS: NDArray[np.float64] = np.array(
    [
        pseudo_inertia(m, c, inertia)
        for m, c, inertia in zip(
            LINK_MASSES_KG, LINK_COMS_IN_DH_M, LINK_INERTIAS_ABOUT_COM_IN_DH_KG_M2
        )
    ]
)
PSEUDO_INERTIAS.flags.writeable = False

#: Q of a revolute joint (§2.4.1): ∂A/∂θ = Q·A for a DH transform.
_Q_REVOLUTE = np.array(
    [[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
)
_GRAVITY_ROW = np.append(GRAVITY_IN_SHOULDER_M_S2, 0.0)
_LOWER = np.tril(np.ones((N_JOINTS, N_JOINTS)))
_MASS_MOMENTS = PSEUDO_INERTIAS[:, :, 3:4].copy()


_LEVI_CIVITA = np.zeros((3, 3, 3))
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0
# Δ's 16 entries are linear in w = (z, p × z): Δ.flat = w @ _TWIST_BASIS.
_TWIST_BASIS = np.zeros((6, 16))
for _row, _entries in enumerate(
    (
        ((2, 1, 1.0), (1, 2, -1.0)),  # z_x: S(z)[2,1] = z_x, S(z)[1,2] = −z_x
        ((0, 2, 1.0), (2, 0, -1.0)),  # z_y
        ((1, 0, 1.0), (0, 1, -1.0)),  # z_z
        ((0, 3, 1.0),),
        ((1, 3, 1.0),),
        ((2, 3, 1.0),),
    )
):
    for _a, _b, _value in _entries:
        _TWIST_BASIS[_row, 4 * _a + _b] = _value


def _frames_and_twists(q: ArrayLike, d7: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """⁰Aᵢ (i = 1..7) and Δⱼ = ⁰Aⱼ₋₁ Q ⁰Aⱼ₋₁⁻¹ (j = 1..7), so that Uᵢⱼ = Δⱼ ⁰Aᵢ (j ≤ i).

    Δⱼ = [[S(z), p × z], [0, 0]] with z, p the axis and origin of frame j−1 in frame 0.
    """
    frames = joint_frames(q, d7)
    w = np.empty((N_JOINTS, 6))
    z = frames[:-1, :3, 2]
    w[:, :3] = z
    w[:, 3:] = np.einsum(
        "ijk,nj,nk->ni", _LEVI_CIVITA, frames[:-1, :3, 3], z, optimize=False
    )  # p × z
    return frames[1:], (w @ _TWIST_BASIS).reshape(N_JOINTS, 4, 4)


def _world_pseudo_inertias(frames: NDArray[np.float64]) -> NDArray[np.float64]:
    """⁰Aᵢ Jᵢ ⁰Aᵢᵀ: the pseudo-inertias expressed in frame 0."""
    return frames @ PSEUDO_INERTIAS @ frames.transpose(0, 2, 1)


def _reverse_cumsum(array: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.cumsum(array[::-1], axis=0)[::-1]


def _mass_matrix(world_j: NDArray[np.float64], twists: NDArray[np.float64]) -> NDArray[np.float64]:
    # D_ik = Σ_{j ≥ max(i,k)} Tr(U_jk J_j U_jiᵀ) = Tr(Δ_k J̄_max(i,k) Δ_iᵀ), J̄_m = Σ_{j≥m} ⁰A_j J_j ⁰A_jᵀ.
    # For i ≥ k: Tr(Δ_k Y_i) with Y_i = J̄_i Δ_iᵀ, i.e. the dot product of Δ_k and Y_iᵀ as 16-vectors.
    y_t = twists @ _reverse_cumsum(world_j)  # Y_iᵀ = Δ_i J̄_i (J̄ symmetric)
    lower = y_t.reshape(N_JOINTS, 16) @ twists.reshape(N_JOINTS, 16).T
    lower *= _LOWER
    return lower + np.tril(lower, -1).T


def _velocity_terms(
    world_j: NDArray[np.float64], twists: NDArray[np.float64], qd: NDArray[np.float64]
) -> NDArray[np.float64]:
    # h_i = Σ_j Σ_k Σ_m Tr(U_jkm J_j U_jiᵀ) q̇_k q̇_m with U_jkm = Δ_min(k,m) Δ_max(k,m) ⁰A_j.
    # S_j = Σ_{k,m ≤ j} Δ_min Δ_max q̇_k q̇_m grows by (2 ω_{j-1} + Δ_j q̇_j) Δ_j q̇_j, ω_j = Σ_{k≤j} Δ_k q̇_k.
    weighted = twists * qd[:, None, None]
    omega_before = np.cumsum(weighted, axis=0)
    omega_before[1:] = omega_before[:-1].copy()
    omega_before[0] = 0.0
    omega_before *= 2.0
    omega_before += weighted
    s = np.cumsum(omega_before @ weighted, axis=0)
    composite = _reverse_cumsum(s @ world_j)
    return cast("NDArray[np.float64]", np.einsum("iab,iab->i", composite, twists))


def _gravity(frames: NDArray[np.float64], twists: NDArray[np.float64]) -> NDArray[np.float64]:
    # c_i = Σ_{j ≥ i} −m_j gᵀ U_ji r̄_j = −gᵀ Δ_i Σ_{j≥i} ⁰A_j (m_j r̄_j).
    moments = frames @ _MASS_MOMENTS  # (7, 4, 1): ⁰A_j (m_j c_j, m_j)
    composite = _reverse_cumsum(moments)
    return -(_GRAVITY_ROW @ (twists @ composite))[:, 0]


def lagrange_euler_dynamics(
    q: ArrayLike, qd: ArrayLike, d7: float = D7_THESIS_M
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """D(q), h(q, q̇) and c(q) of τ = D q̈ + h + c (eqs. 186–189), vectorised.

    The sums of (187)–(189) are evaluated with Uᵢⱼ = Δⱼ ⁰Aᵢ and Uᵢⱼₖ = Δ_min(j,k) Δ_max(j,k) ⁰Aᵢ,
    Δⱼ = ⁰Aⱼ₋₁ Q ⁰Aⱼ₋₁⁻¹ — the same products as (181), factored; see
    :func:`lagrange_euler_dynamics_literal` for the term-by-term version. Gravity is
    (0, 0, −9.81) m/s² in frame 0. Link 7's mass is placed with the same d₇ as the tool frame.

    Args:
        q: Joint angles (7,) [rad].
        qd: Joint velocities (7,) [rad/s].
        d7: Tool offset d₇ [m]; link-7 inertial data are relative to DH frame 7.

    Returns:
        (D [kg·m²] (7, 7), h [N·m] (7,), c [N·m] (7,)).
    """
    qd = _joint_vector(qd, "qd")
    frames, twists = _frames_and_twists(q, d7)
    world_j = _world_pseudo_inertias(frames)
    return (
        _mass_matrix(world_j, twists),
        _velocity_terms(world_j, twists, qd),
        _gravity(frames, twists),
    )


def lagrange_euler_mass_matrix(q: ArrayLike, d7: float = D7_THESIS_M) -> NDArray[np.float64]:
    """Inertia matrix D(q) (eq. 187) [kg·m²], shape (7, 7)."""
    frames, twists = _frames_and_twists(q, d7)
    return _mass_matrix(_world_pseudo_inertias(frames), twists)


def lagrange_euler_velocity_terms(
    q: ArrayLike, qd: ArrayLike, d7: float = D7_THESIS_M
) -> NDArray[np.float64]:
    """Coriolis and centrifugal torques h(q, q̇) (eq. 188) [N·m], shape (7,)."""
    qd = _joint_vector(qd, "qd")
    frames, twists = _frames_and_twists(q, d7)
    return _velocity_terms(_world_pseudo_inertias(frames), twists, qd)


def lagrange_euler_gravity(q: ArrayLike, d7: float = D7_THESIS_M) -> NDArray[np.float64]:
    """Gravity torques c(q) (eq. 189) [N·m], shape (7,): the torque that holds the arm still."""
    frames, twists = _frames_and_twists(q, d7)
    return _gravity(frames, twists)


def lagrange_euler_dynamics_literal(
    q: ArrayLike, qd: ArrayLike, d7: float = D7_THESIS_M
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """D, h, c term by term as printed: Uᵢⱼ, Uᵢⱼₖ of (181) from products of ⁱ⁻¹Aᵢ and Q, then (187)–(189).

    Slow (thousands of 4×4 products); a reference for tests and the benchmark, not for control loops.

    Args:
        q: Joint angles (7,) [rad].
        qd: Joint velocities (7,) [rad/s].
        d7: Tool offset d₇ [m].

    Returns:
        (D [kg·m²] (7, 7), h [N·m] (7,), c [N·m] (7,)).
    """
    qd = _joint_vector(qd, "qd")
    a = link_transforms(q, d7)
    n = N_JOINTS
    # chain[s][e] = ˢA_e = A_{s+1} ⋯ A_e (identity when s == e), frames numbered 0..n.
    chain = [[np.eye(4) for _ in range(n + 1)] for _ in range(n + 1)]
    for s in range(n + 1):
        for e in range(s + 1, n + 1):
            chain[s][e] = chain[s][e - 1] @ a[e - 1]
    q_op = _Q_REVOLUTE
    # 1-based link/joint indices as in the thesis; U[i][j] for 1 ≤ j ≤ i.
    u = {
        (i, j): chain[0][j - 1] @ q_op @ chain[j - 1][i]
        for i in range(1, n + 1)
        for j in range(1, i + 1)
    }

    def u_ijk(i: int, j: int, k: int) -> NDArray[np.float64]:
        if i < j or i < k:
            return np.zeros((4, 4))
        if k >= j:  # i ≥ k ≥ j
            return cast(
                "NDArray[np.float64]",
                chain[0][j - 1] @ q_op @ chain[j - 1][k - 1] @ q_op @ chain[k - 1][i],
            )
        return cast(
            "NDArray[np.float64]",
            chain[0][k - 1] @ q_op @ chain[k - 1][j - 1] @ q_op @ chain[j - 1][i],
        )  # i ≥ j ≥ k

    j_links = PSEUDO_INERTIAS
    d_matrix = np.zeros((n, n))
    for i in range(1, n + 1):
        for k in range(1, n + 1):
            d_matrix[i - 1, k - 1] = sum(
                np.trace(u[j, k] @ j_links[j - 1] @ u[j, i].T) for j in range(max(i, k), n + 1)
            )
    h = np.zeros(n)
    for i in range(1, n + 1):
        total = 0.0
        for k in range(1, n + 1):
            for m in range(1, n + 1):
                h_ikm = sum(
                    np.trace(u_ijk(j, k, m) @ j_links[j - 1] @ u[j, i].T)
                    for j in range(max(i, k, m), n + 1)
                )
                total += h_ikm * qd[k - 1] * qd[m - 1]
        h[i - 1] = total
    c = np.zeros(n)
    for i in range(1, n + 1):
        c[i - 1] = sum(
            -LINK_MASSES_KG[j - 1]
            * _GRAVITY_ROW
            @ u[j, i]
            @ np.append(LINK_COMS_IN_DH_M[j - 1], 1.0)
            for j in range(i, n + 1)
        )
    return d_matrix, h, c
