"""Analytic inverse kinematics of the 7-DOF Barrett WAM (thesis §2.3.3, after Singh & Claassens 2010).

Frames are the standard-DH frames of the thesis's Table 3 (``T_i = Rz(θi)·Tz(di)·Tx(ai)·Rx(αi)``):
the target is the pose of DH frame 7 (the tool flange, ``d7`` beyond the wrist centre) in DH frame
0 (the shoulder). Lengths are in metres, angles in radians.

The construction follows the thesis:

1. the wrist centre ``W`` (origin of frames 5 and 6) from the tool pose, eq. (132);
2. its distance ``d = |SW|`` to the shoulder ``S`` (origin of frames 0–2), eq. (149), and the
   constant segment lengths ``L1 = l_U`` (140) from ``S`` to the elbow point ``A`` (origin of frame
   3, on the joint-4 axis) and ``L2 = l_F`` (144) from ``A`` to ``W``;
3. the triangle ``S A W``: angles γ1, γ2 (135)–(136), and the circle on which the elbow point
   ``A`` can lie, at distance ``d_C`` along ``SW`` with radius ``R_C`` (133)–(134);
4. θ4 for the two elbow branches (152)–(157), (166)–(167), which simplify to
   ``θ4 = φ_off ± δ`` with ``δ = π − ∠SAW`` and ``φ_off = atan(a3/d3) + atan(|a4|/d5)``;
5. the elbow point on its circle, ``A = R_nᵀ C_n(R_C, d_C, φ)`` (158)–(160), with ``R_n`` the
   rotation of Appendix F (295)–(301) that takes the direction of ``W`` onto ``z0``;
6. θ1, θ2, θ3 (162)–(165) and θ5, θ6, θ7 (168)–(176).

Where this module departs from the printed text (derived from the DH table, and tested):

- Steps 6 are done on rotation matrices instead of on the points ``L_J`` and ``D`` of the thesis:
  the frame ``⁰R₃`` is built from the arm plane (spanned by ``SW`` and the elbow direction), and
  because ``⁰R₃·Rx(π/2) = Rz(θ1)·Ry(θ2)·Rz(θ3)`` and ``⁴R₇ = Rz(θ5)·Ry(θ6)·Rz(θ7)`` for this DH
  table, both triples are z-y-z Euler angles. The first angle of each triple is the azimuth of
  the z-column, as in (162) and (169)–(170); the other two are taken from the residual
  ``Rz(θ1)ᵀ·M`` exactly like (174)–(176), so the forward kinematics of the result reproduces the
  target to rounding error even next to a singularity.
- The thesis's sign variants of (169)–(172) are replaced by the two z-y-z branches (sin θ6 ≥ 0 and
  sin θ6 ≤ 0, the *wrist flip*), and likewise for the shoulder (sin θ2 ≥ 0 / ≤ 0, the *shoulder
  flip*). With the two elbow branches this gives up to 8 solutions per arm angle.
- ``R_n`` of (301) is evaluated in its division-free form (no ``1/sin φ`` of (300)) and
  re-orthonormalised, see :func:`normalised_frame`.

The arm angle φ
---------------
φ is the angle of the elbow point ``A`` (origin of DH frame 3) on its circle about the
shoulder–wrist axis, measured in the *normalised frame* of eq. (159): the frame whose z axis is
``SW/|SW|`` and which is obtained from frame 0 by the smallest rotation taking ``z0`` onto
``SW/|SW|`` (the ``R_nᵀ`` of Appendix F). In that frame the elbow point is
``C_n(R_C, d_C, φ) = (R_C cos φ, R_C sin φ, d_C)`` (158). The same φ places the elbow point at
the same spot for the elbow-out and the elbow-in branch (they are mirror images in the arm
plane). When the arm is stretched (``R_C = 0``, θ4 = φ_off) φ is still defined, as the direction
the elbow-out elbow would bend to; a stretched configuration is classified as elbow-out.

φ = 0 is the reference value: it is the arm angle of the zero configuration (wrist straight above
the shoulder, elbow offset towards ``+x0``) and the default of :func:`inverse_kinematics`. To
follow a path without elbow jumps, pass ``phi=arm_angle(q_current)`` instead.

Singular cases (documented behaviour):

- **wrist** (θ6 = 0): only θ5 + θ7 is determined; θ5 is the azimuth returned by ``atan2`` of the
  (rounding-level) z-column components and θ7 absorbs the rest, so every solution reproduces the
  pose, but the split between θ5 and θ7 is arbitrary.
- **shoulder** (θ2 = 0, upper arm along ``z0``): same for θ1 + θ3.
- **stretched elbow** (``|SW| = l_U + l_F``, θ4 = φ_off): both elbow branches have the same θ4
  but opposite arm-plane normals, i.e. they are the configurations at φ and φ + π; θ4 is
  ill-conditioned next to this boundary (an error ε in ``|SW|`` gives ~√ε in θ4), inherent to the
  problem.
- **wrist centre on ``−z0``** (straight below the shoulder): the normalised frame, hence the
  origin of φ, is undefined there (``R_n`` is a half-turn about an arbitrary axis); this module
  takes the half-turn about ``y0``. Close to ``−z0`` φ's origin turns quickly with the target.
  Within the joint limits the wrist centre stays at least 0.47 rad from ``−z0`` (largest angle
  from ``z0`` about 2.664 rad, at θ2 = ±2, θ3 = 0, θ4 ≈ 2.4, by a grid search), so this
  singularity only concerns ``within_limits=False``.
- **wrist centre on ``+z0``**: ``R_n = I``, nothing special.
"""

from __future__ import annotations

import math
from typing import Final, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError, UnreachableError
from mobman.models.wam import D7_THESIS_M, DH_A_M, DH_D_M, POSITION_LOWER_RAD, POSITION_UPPER_RAD

FloatArray = NDArray[np.float64]

# DH constants of the 7-DOF WAM (thesis Table 3, libbarrett wam7w.conf), metres, from the single
# source (mobman.models.wam).
A3_M: Final = float(DH_A_M[2])
A4_M: Final = float(DH_A_M[3])
D3_M: Final = float(DH_D_M[2])
D5_M: Final = float(DH_D_M[4])
D7_M: Final = D7_THESIS_M
"""Tool offset of the thesis (libbarrett uses 0.0609 m)."""

UPPER_ARM_LENGTH_M: Final = math.hypot(D3_M, A3_M)
"""l_U = L1 = |S A|, eq. (140): 0.5518378 m."""
FOREARM_LENGTH_M: Final = math.hypot(D5_M, A4_M)
"""l_F = L2 = |A W|, eq. (144): 0.3033562 m."""
ELBOW_OFFSET_ANGLE_RAD: Final = math.atan(A3_M / D3_M) + math.atan(abs(A4_M) / D5_M)
"""φ_off: θ4 of the stretched arm, |SW|² = l_U² + l_F² + 2 l_U l_F cos(θ4 − φ_off): 0.2305263 rad."""
MAX_REACH_M: Final = UPPER_ARM_LENGTH_M + FOREARM_LENGTH_M
"""Largest shoulder–wrist-centre distance |SW|: 0.855194 m."""
MIN_REACH_M: Final = abs(UPPER_ARM_LENGTH_M - FOREARM_LENGTH_M)
"""Smallest geometric |SW| (arm folded, θ4 = φ_off + π, outside the θ4 limit): 0.248482 m."""

JOINT_LOWER_LIMITS_RAD: Final = POSITION_LOWER_RAD
JOINT_UPPER_LIMITS_RAD: Final = POSITION_UPPER_RAD
LIMIT_TOLERANCE_RAD: Final = 1e-9
"""A solution this far outside a limit still counts as inside (rounding of targets on a limit)."""
REFERENCE_ARM_ANGLE_RAD: Final = 0.0
"""Default arm angle: the arm angle of the zero configuration."""

_REACH_TOLERANCE_M: Final = 1e-12
_TWO_PI: Final = 2.0 * math.pi
_HALF_PI: Final = 0.5 * math.pi
_RX_HALF_PI: Final = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def normalised_frame(direction_shoulder_to_wrist: FloatArray) -> FloatArray:
    """Columns (e1, e2, ŵ) of ``R_nᵀ``, the normalised frame of eq. (159), in frame 0.

    ``R_n`` (Appendix F, (295)–(301)) is the rotation about ``ŵ × z0`` by the angle between ``ŵ``
    and ``z0`` that maps ``ŵ`` onto ``z0``. Its transpose, the smallest rotation taking ``z0`` to
    ``ŵ = (x, y, z)``, is written without the ``1/sin`` of (300)::

        R_nᵀ = [[1 − x²s, −xys, x], [−xys, 1 − y²s, y], [−x, −y, z]],  s = 1/(1 + z).

    The first column is re-orthogonalised against ``ŵ`` so the frame stays orthonormal close to
    ``ŵ = −z0``; at ``ŵ = −z0`` itself (within 1e-12) the half-turn about ``y0`` is used.

    Args:
        direction_shoulder_to_wrist: Unit vector ``ŵ`` from the shoulder to the wrist centre, frame 0.

    Returns:
        3x3 rotation matrix whose columns are e1, e2 and ŵ.
    """
    x, y, z = (float(v) for v in direction_shoulder_to_wrist)
    one_plus_z = 1.0 + z
    if one_plus_z <= 1e-12:
        e1 = np.array([-1.0, 0.0, 0.0])
    else:
        s = 1.0 / one_plus_z
        e1 = np.array([1.0 - x * x * s, -x * y * s, -x])
    w = np.array([x, y, z])
    e1 -= (e1 @ w) * w
    e1 /= math.sqrt(e1 @ e1)
    e2 = _cross(w, e1)
    return np.column_stack((e1, e2, w))


def _arm_plane_in_frame3(theta4: float, elbow_out: bool) -> tuple[FloatArray, FloatArray]:
    """Unit vectors, in DH frame 3, along ``SW`` and from the ``SW`` axis towards the elbow point.

    In frame 3 the shoulder is ``(−a3, d3, 0)``, the elbow point ``A`` the origin and the wrist
    centre ``(d5 sin θ4 + a4 cos θ4, −d5 cos θ4 + a4 sin θ4, 0)`` (eq. (143)). The elbow direction
    is ``±(w₃ × z₃)``: ``+`` for elbow-out (θ4 ≥ φ_off), ``−`` for elbow-in, which points at ``A``
    whenever the arm is bent and stays defined when it is stretched.
    """
    s4, c4 = math.sin(theta4), math.cos(theta4)
    wx = D5_M * s4 + A4_M * c4 + A3_M
    wy = -D5_M * c4 + A4_M * s4 - D3_M
    norm = math.hypot(wx, wy)
    wx, wy = wx / norm, wy / norm
    sign = 1.0 if elbow_out else -1.0
    return np.array([wx, wy, 0.0]), np.array([sign * wy, -sign * wx, 0.0])


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """A × b for 3-vectors (np.cross costs ~20 µs per call on these sizes)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _rz(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _zyz(m: FloatArray, sign: float) -> tuple[float, float, float]:
    """Angles (a, b, c) with ``m = Rz(a)·Ry(b)·Rz(c)`` and ``sign·sin b ≥ 0``.

    ``a`` is the azimuth of the z-column; ``b`` and ``c`` come from the residual ``Rz(a)ᵀ·m``, so
    ``Rz(a)·Ry(b)·Rz(c)`` equals ``m`` to rounding error whatever ``a`` is (which matters at
    ``sin b = 0``, where ``a`` is arbitrary).
    """
    a = math.atan2(sign * m[1, 2], sign * m[0, 2])
    ca, sa = math.cos(a), math.sin(a)
    b = math.atan2(ca * m[0, 2] + sa * m[1, 2], m[2, 2])
    c = math.atan2(-sa * m[0, 0] + ca * m[1, 0], -sa * m[0, 1] + ca * m[1, 1])
    return a, b, c


def _rotation_0_to_3(q: FloatArray) -> FloatArray:
    """``⁰R₃ = Rz(θ1)·Ry(θ2)·Rz(θ3)·Rx(−π/2)`` (the product of the first three DH rotations)."""
    return cast("FloatArray", _rz(q[0]) @ _ry(q[1]) @ _rz(q[2]) @ _RX_HALF_PI.T)


def _into_limits(q: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Shift each angle by a multiple of 2π into its joint range if possible.

    Every joint range is narrower than 2π, so the shifted angle is unique. Angles that fit no
    range are wrapped into (−π, π].

    Args:
        q: (n, 7) configurations [rad].

    Returns:
        The shifted configurations (n, 7) and, per configuration, whether all its angles lie
        within the limits (± :data:`LIMIT_TOLERANCE_RAD`).
    """
    lo = JOINT_LOWER_LIMITS_RAD - LIMIT_TOLERANCE_RAD
    hi = JOINT_UPPER_LIMITS_RAD + LIMIT_TOLERANCE_RAD
    shifted = q + _TWO_PI * np.ceil((lo - q) / _TWO_PI)
    inside = shifted <= hi
    wrapped = np.where(inside, shifted, np.pi - np.mod(np.pi - q, _TWO_PI))
    return wrapped, np.asarray(inside.all(axis=1), dtype=np.bool_)


def _check_pose(t: ArrayLike) -> FloatArray:
    pose = np.asarray(t, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ModelError(
            f"tool pose must be a finite 4x4 homogeneous transform, got shape {pose.shape}",
            hint="pass the pose of DH frame 7 in the shoulder frame as a 4x4 array",
            shape=pose.shape,
        )
    return pose


def inverse_kinematics(
    T_tool_in_shoulder: ArrayLike,
    phi: float | None = None,
    d7: float = D7_M,
    within_limits: bool = True,
) -> list[FloatArray]:
    """All joint configurations placing DH frame 7 at a pose, for a given arm angle.

    Thesis §2.3.3, eqs. (132)–(176) and Appendix F; see the module docstring for the definition
    of the arm angle φ, the deviations from the printed equations and the singular cases.

    Args:
        T_tool_in_shoulder: 4x4 pose of DH frame 7 (tool flange) in DH frame 0 (shoulder), metres.
        phi: Arm angle φ [rad] of the elbow point about the shoulder–wrist axis, eq. (158);
            any real value (periodic). ``None`` means :data:`REFERENCE_ARM_ANGLE_RAD` (0, the arm
            angle of the zero configuration).
        d7: Distance [m] from the wrist centre to the origin of frame 7 along z7 (0.06 in the
            thesis, 0.0609 in libbarrett).
        within_limits: Keep only solutions inside the joint limits (angles shifted by 2π into
            the range where that helps); otherwise return all, wrapped into the range where
            possible and into (−π, π] elsewhere.

    Returns:
        Up to 8 configurations, each a (7,) array [rad]: elbow-out (θ4 ≥ φ_off) before
        elbow-in; within each, shoulder with sin θ2 ≥ 0 before ≤ 0; within those, wrist with
        sin θ6 ≥ 0 before ≤ 0. Exact duplicates (possible only at singularities) are dropped.

    Raises:
        UnreachableError: The wrist centre is farther than :data:`MAX_REACH_M` from the
            shoulder or closer than :data:`MIN_REACH_M`, or (``within_limits``) no solution
            at this arm angle lies within the joint limits.
        ModelError: The pose is not a finite 4x4 array.
    """
    pose = _check_pose(T_tool_in_shoulder)
    arm_angle_rad = REFERENCE_ARM_ANGLE_RAD if phi is None else float(phi)
    rotation = pose[:3, :3]
    # (132): wrist centre, the common origin of frames 5 and 6.
    wrist = pose[:3, 3] - d7 * rotation[:, 2]
    # (149): d = |SW|.
    d = math.sqrt(float(wrist @ wrist))
    if d > MAX_REACH_M + _REACH_TOLERANCE_M:
        raise UnreachableError(
            f"wrist centre is {d:.6f} m from the shoulder, beyond the reach limit "
            f"|SW| <= {MAX_REACH_M:.6f} m",
            hint="bring the target closer to the shoulder (the wrist centre lies d7 behind the "
            "tool along its z axis) or express it in the shoulder frame (DH frame 0)",
            distance_m=d,
            limit_m=MAX_REACH_M,
        )
    if d < MIN_REACH_M - _REACH_TOLERANCE_M:
        raise UnreachableError(
            f"wrist centre is {d:.6f} m from the shoulder, closer than the minimum "
            f"|SW| >= {MIN_REACH_M:.6f} m",
            hint="move the target away from the shoulder",
            distance_m=d,
            limit_m=MIN_REACH_M,
        )
    d = min(max(d, MIN_REACH_M), MAX_REACH_M)
    l1, l2 = UPPER_ARM_LENGTH_M, FOREARM_LENGTH_M
    # (135)-(136): angles of the triangle S A W at W (γ2) and at S (γ1). γ1 faces the shorter
    # side l2 < l1, so it is acute and (136)'s arcsin is unambiguous.
    gamma2 = math.acos(min(1.0, max(-1.0, (d * d + l2 * l2 - l1 * l1) / (2.0 * d * l2))))
    gamma1 = math.asin(min(1.0, l2 * math.sin(gamma2) / l1))
    # (152)-(157), (166)-(167).
    gamma3 = _HALF_PI - math.atan2(abs(A4_M), D5_M)
    gamma4 = _HALF_PI - math.atan2(A3_M, D3_M)
    theta4_out = (math.pi - (_HALF_PI - gamma1) - gamma3) + (math.pi - (_HALF_PI - gamma2) - gamma4)
    theta4_in = -((gamma3 - (_HALF_PI - gamma1)) + (gamma4 - (_HALF_PI - gamma2)))
    # (158)-(160): the elbow point A = R_nᵀ C_n(R_C, d_C, φ); u is its direction from the SW axis.
    frame_n = normalised_frame(wrist / d)
    w_hat = frame_n[:, 2]
    u = math.cos(arm_angle_rad) * frame_n[:, 0] + math.sin(arm_angle_rad) * frame_n[:, 1]
    arm_plane_in_0 = np.column_stack((w_hat, u, _cross(w_hat, u)))
    # The elbow point itself, A = d_C·ŵ + R_C·u with d_C = l1 cos γ1 and R_C = l1 sin γ1 (133)-(134),
    # is implied by ⁰R₃ below (A = −⁰R₃·³P_S), so it is not computed.

    candidates: list[FloatArray] = []
    for theta4, elbow_out in ((theta4_out, True), (theta4_in, False)):
        w3, p3 = _arm_plane_in_frame3(theta4, elbow_out)
        arm_plane_in_3 = np.column_stack((w3, p3, _cross(w3, p3)))
        rotation_0_to_3 = arm_plane_in_0 @ arm_plane_in_3.T
        shoulder_zyz = rotation_0_to_3 @ _RX_HALF_PI  # = Rz(θ1) Ry(θ2) Rz(θ3), (162)-(165)
        c4, s4 = math.cos(theta4), math.sin(theta4)
        rotation_3_to_4 = np.array([[c4, 0.0, s4], [s4, 0.0, -c4], [0.0, 1.0, 0.0]])
        for shoulder_sign in (1.0, -1.0):
            t1, t2, t3 = _zyz(shoulder_zyz, shoulder_sign)
            q_arm = np.array([t1, t2, t3])
            rotation_0_to_4 = _rotation_0_to_3(q_arm) @ rotation_3_to_4
            # (168)-(176): ⁴R₇ = Rz(θ5) Ry(θ6) Rz(θ7).
            wrist_zyz = rotation_0_to_4.T @ rotation
            for wrist_sign in (1.0, -1.0):
                t5, t6, t7 = _zyz(wrist_zyz, wrist_sign)
                candidates.append(np.array([t1, t2, t3, theta4, t5, t6, t7]))

    wrapped, inside = _into_limits(np.array(candidates))
    keep = inside if within_limits else np.ones(len(candidates), dtype=bool)
    solutions: list[FloatArray] = []
    for q, kept in zip(wrapped, keep):
        if kept and not any(np.array_equal(q, other) for other in solutions):
            solutions.append(q)
    if not solutions:
        raise UnreachableError(
            f"the wrist centre is reachable (|SW| = {d:.6f} m <= {MAX_REACH_M:.6f} m) but none of "
            f"the {len(candidates)} solutions at arm angle phi = {arm_angle_rad:.6f} rad lies "
            "within the joint limits",
            hint="try another arm angle phi (e.g. arm_angle(q_current)) or another tool "
            "orientation, or pass within_limits=False to see the solutions",
            distance_m=d,
            limit_m=MAX_REACH_M,
            phi_rad=arm_angle_rad,
            candidates=candidates,
        )
    return solutions


def arm_angle(q: ArrayLike, d7: float = D7_M) -> float:
    """Arm angle φ [rad] of a configuration: the inverse of the redundancy parameterisation.

    For any configuration ``q`` within the joint limits and off the measure-zero singular sets
    of the module docstring, ``q`` is among
    ``inverse_kinematics(T, phi=arm_angle(q))`` where ``T`` is its forward kinematics.

    Args:
        q: (7,) joint angles [rad]; only θ1…θ4 matter.
        d7: Accepted for symmetry with :func:`inverse_kinematics`; φ does not depend on it.

    Returns:
        φ in (−π, π], the angle of the elbow point about the shoulder–wrist axis in the
        normalised frame, eq. (158).
    """
    del d7
    joints = np.asarray(q, dtype=np.float64).reshape(-1)
    if joints.shape[0] != 7:
        raise ModelError(
            f"expected 7 joint angles, got {joints.shape[0]}",
            hint="pass the WAM configuration as a (7,) array",
        )
    theta4 = float(joints[3])
    # Elbow-out iff θ4 ≥ φ_off, with θ4 taken in (φ_off − π, φ_off + π].
    elbow_out = math.remainder(theta4 - ELBOW_OFFSET_ANGLE_RAD, _TWO_PI) >= 0.0
    w3, p3 = _arm_plane_in_frame3(theta4, elbow_out)
    rotation_0_to_3 = _rotation_0_to_3(joints[:3])
    frame_n = normalised_frame(rotation_0_to_3 @ w3)
    u = rotation_0_to_3 @ p3
    return math.atan2(float(u @ frame_n[:, 1]), float(u @ frame_n[:, 0]))
