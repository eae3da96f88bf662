"""Numerical inverse kinematics of any arm group: damped least squares on the 6-D pose error.

For a model with ``tool_pose_in_root(q)`` (4×4, the URDF's root frame) and ``tool_jacobian(q)``
(6×n, rows (v, ω), Pinocchio's ``LOCAL_WORLD_ALIGNED``), such as
:class:`mobman.models.arm_pinocchio.ArmPinocchioModel`, :func:`solve_ik` finds joint angles
within the joint limits whose tool pose is a target pose given in the same root frame.

The pose error of q is e = (p* − p(q), log₃(R* R(q)ᵀ)): the position error [m] and the rotation
that takes the tool's orientation onto the target's, as a rotation vector [rad], both in root
axes, so that the Jacobian's rows map joint steps onto it to first order. The cost is
E = ½ eᵀ W e with W = diag(1, 1, 1, ℓ², ℓ², ℓ²), ℓ = :attr:`IkOptions.orientation_weight_m`
(a radian of orientation error weighs like ℓ metres of position error). Each iteration solves
the Levenberg–Marquardt step of Sugihara (2011, "Solvability-unconcerned inverse kinematics by the
Levenberg–Marquardt method")

    (Jᵀ W J + (E + λ̄) I) Δq = Jᵀ W e,

whose damping E + λ̄ is large far from the target (short, safe steps; an unreachable target is
approached as closely as the arm can) and small next to it (Gauss–Newton's fast convergence). λ̄
starts at :attr:`IkOptions.damping`; a step that does not lower E is refused and λ̄ multiplied by
10, one that does divides it by 10 (down to 1e-9). An attempt stops when it converges, after
:attr:`IkOptions.max_iterations`, or when five steps in a row lowered E by less than 0.1 % (it
sits in a minimum that is not the target: an unreachable target, or the joint limits).

Joint limits: the step is projected (a joint at a limit whose step would push it out is frozen
and the step solved again without it), then q + Δq is clamped into the limits. A revolute joint
whose range is a whole turn or more (a UR5's ±2π) is never stopped at a limit: it is brought back
within it by whole turns, which leaves the pose unchanged. Each revolute joint of the solution is
finally shifted by whole turns towards the current q when that keeps it within its limits.

Attempts: the first starts from the current q (clamped into the limits); only when it does not
converge, :attr:`IkOptions.restarts` more start from seeds drawn uniformly within the limits by a
random generator with a fixed seed (:attr:`IkOptions.seed`; an unbounded joint: the current
angle ± π), so a solve is deterministic. Of the converged attempts the one nearest the current q
(Euclidean joint distance) is returned; none converged raises
:class:`~mobman.errors.UnreachableError` (a :class:`~mobman.errors.ModelError`) with the position
and orientation residuals of the best attempt.

Convergence, measured when this was written on 500 targets per arm (the FK of joint angles drawn
uniformly within the limits, the current q the robot file's initial pose): the UR5, the Panda,
pybullet_data's kuka_iiwa and the TIAGo's arm all converged; the converging attempt took a median
of 10–12 iterations (at most 99); the first attempt failed, so that restarts ran, for 3 % (kuka_iiwa)
to 27 % (TIAGo) of the targets. A target within 0.3 rad per joint of the current pose took a
median of 4 iterations (at most 16) and no restart. An unreachable target runs all the attempts
(400–600 iterations in all). An iteration is two Pinocchio calls and a few small numpy
operations: 0.1–0.2 ms on the loaded two-core machine of the measurement, so about 1 ms for a
nearby target and 0.1 s for an unreachable one. tests/test_models_arm_ik.py checks 50 targets
per arm.

Lengths are in metres, angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from mobman.errors import ModelError, UnreachableError

__all__ = ["ArmKinematics", "IkOptions", "IkSolution", "JointLimits", "pose_error", "solve_ik"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_TWO_PI = 2.0 * math.pi
_MAX_DAMPING = 1e8
_MIN_DAMPING = 1e-9
_STALL_ITERATIONS = 5
_STALL_RELATIVE_DECREASE = 1e-3


class ArmKinematics(Protocol):
    """What :func:`solve_ik` needs of an arm model (joint order = the model's)."""

    def tool_pose_in_root(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tool pose in the root frame, 4×4 (translation [m])."""
        ...

    def tool_jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tool Jacobian, rows (v [m/s], ω [rad/s]) in root axes at the tool origin, (6, n)."""
        ...


@dataclass(frozen=True)
class JointLimits:
    """Position limits of an arm's joints, in the model's joint order.

    Attributes:
        lower: Lower limits [rad or m] (−inf: none).
        upper: Upper limits [rad or m] (+inf: none).
        revolute: Whether a joint is revolute (a whole turn leaves the tool pose unchanged).
    """

    lower: FloatArray
    upper: FloatArray
    revolute: BoolArray

    def __post_init__(self) -> None:
        n = len(self.lower)
        if (
            self.upper.shape != (n,)
            or self.revolute.shape != (n,)
            or np.any(np.isnan(self.lower))
            or np.any(np.isnan(self.upper))
            or np.any(self.lower > self.upper)
        ):
            raise ModelError(
                f"bad joint limits: lower {self.lower}, upper {self.upper}",
                hint="give one lower <= upper per joint (±inf: none)",
            )

    @classmethod
    def of_model(cls, model: object) -> JointLimits:
        """The limits of an :class:`~mobman.models.arm_pinocchio.ArmPinocchioModel` (its URDF's).

        A continuous joint (Pinocchio's unbounded revolute) has none.

        Raises:
            ModelError: ``model`` is not a Pinocchio arm model.
        """
        pin_model = getattr(model, "model", None)
        joints = getattr(model, "joints", None)
        if not isinstance(pin_model, pin.Model) or joints is None:
            raise ModelError(
                f"{type(model).__name__} is not a Pinocchio arm model",
                hint="pass an ArmPinocchioModel, or give JointLimits yourself",
            )
        lower, upper, revolute = [], [], []
        for name in joints:
            j = pin_model.joints[pin_model.getJointId(name)]
            if j.nq == 1:
                lower.append(float(pin_model.lowerPositionLimit[j.idx_q]))
                upper.append(float(pin_model.upperPositionLimit[j.idx_q]))
            else:  # unbounded revolute: (cos, sin)
                lower.append(-math.inf)
                upper.append(math.inf)
            revolute.append(j.shortname().startswith("JointModelR"))
        return cls(np.array(lower), np.array(upper), np.array(revolute, dtype=np.bool_))


@dataclass(frozen=True)
class IkOptions:
    """Settings of :func:`solve_ik`.

    Attributes:
        position_tolerance_m: Converged when the tool is this close to the target [m] ...
        orientation_tolerance_rad: ... and its orientation this close (rotation angle) [rad].
        orientation_weight_m: ℓ [m]: one radian of orientation error costs as much as ℓ metres
            of position error (module docstring).
        damping: λ̄ [m²] at the start of an attempt, the damping added to E (Sugihara's W̄_N).
        max_iterations: Iterations per attempt at most.
        restarts: Attempts from random seeds when the one from the current q does not converge.
        seed: Seed of the random generator of the restart seeds.
    """

    position_tolerance_m: float = 1e-6
    orientation_tolerance_rad: float = 1e-5
    orientation_weight_m: float = 0.2
    damping: float = 1e-4
    max_iterations: int = 100
    restarts: int = 16
    seed: int = 0

    def __post_init__(self) -> None:
        values = (
            self.position_tolerance_m,
            self.orientation_tolerance_rad,
            self.orientation_weight_m,
            self.damping,
        )
        if not all(math.isfinite(v) and v > 0.0 for v in values):
            raise ModelError(
                "IK tolerances, orientation weight and damping must be finite and > 0",
                hint="give positive values",
            )
        if self.max_iterations < 1 or self.restarts < 0:
            raise ModelError(
                "IK max_iterations must be >= 1 and restarts >= 0", hint="give sensible counts"
            )


@dataclass(frozen=True)
class IkSolution:
    """A converged solve of :func:`solve_ik`.

    Attributes:
        q: Joint angles [rad or m], within the limits, model order.
        position_error_m: |p* − p(q)| [m].
        orientation_error_rad: Angle of the rotation from the tool's orientation to the target's [rad].
        iterations: Iterations of the attempt that gave ``q``.
        total_iterations: Iterations of all the attempts.
        attempts: Attempts made (1: the one from the current q converged).
        converged_attempts: How many of them converged.
    """

    q: FloatArray
    position_error_m: float
    orientation_error_rad: float
    iterations: int
    total_iterations: int
    attempts: int
    converged_attempts: int


def pose_error(pose: ArrayLike, target: ArrayLike) -> FloatArray:
    """The 6-D error (p* − p [m], log₃(R* Rᵀ) [rad]) of a 4×4 pose against a 4×4 target, root axes."""
    t = np.asarray(pose, dtype=np.float64)
    g = np.asarray(target, dtype=np.float64)
    out = np.empty(6)
    out[:3] = g[:3, 3] - t[:3, 3]
    out[3:] = pin.log3(g[:3, :3] @ t[:3, :3].T)
    return out


@dataclass
class _Attempt:
    q: FloatArray
    position_error_m: float
    orientation_error_rad: float
    iterations: int
    converged: bool


def _into_limits(q: FloatArray, limits: JointLimits, turn: BoolArray) -> FloatArray:
    """``q`` within the limits: joints in ``turn`` by whole turns, the others clamped."""
    out = np.clip(q, limits.lower, limits.upper)
    if turn.any():
        t = q[turn]
        lo, hi = limits.lower[turn], limits.upper[turn]
        t = t + _TWO_PI * (np.ceil(np.maximum(lo - t, 0.0) / _TWO_PI))
        t = t - _TWO_PI * (np.ceil(np.maximum(t - hi, 0.0) / _TWO_PI))
        out[turn] = t
    return out


def _attempt(
    model: ArmKinematics,
    target: FloatArray,
    q0: FloatArray,
    limits: JointLimits,
    options: IkOptions,
) -> _Attempt:
    """One Levenberg–Marquardt descent from ``q0`` (module docstring)."""
    n = len(q0)
    w = np.array([1.0, 1.0, 1.0] + [options.orientation_weight_m**2] * 3)
    eye = np.eye(n)
    # revolute joints with a range of a whole turn or more never stop at a limit: they turn back
    turn = limits.revolute & (limits.upper - limits.lower >= _TWO_PI)
    lower = np.where(turn, -math.inf, limits.lower)
    upper = np.where(turn, math.inf, limits.upper)
    q = _into_limits(q0, limits, turn)
    e = pose_error(model.tool_pose_in_root(q), target)
    cost = 0.5 * float(e @ (w * e))
    lam = options.damping
    stalls = 0
    iterations = 0
    for iterations in range(options.max_iterations + 1):
        p_err, o_err = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        if p_err <= options.position_tolerance_m and o_err <= options.orientation_tolerance_rad:
            return _Attempt(q, p_err, o_err, iterations, True)
        if iterations == options.max_iterations or stalls >= _STALL_ITERATIONS:
            break
        jac = model.tool_jacobian(q)
        jw = jac * w[:, None]  # W J
        h_full = jac.T @ jw + (cost + lam) * eye
        g_full = jw.T @ e
        dq = np.linalg.solve(h_full, g_full)
        free = np.ones(n, dtype=np.bool_)
        for _ in range(n):  # freeze the joints a step would push out of their limits
            blocked = free & (((q <= lower) & (dq < 0.0)) | ((q >= upper) & (dq > 0.0)))
            if not blocked.any():
                break
            free &= ~blocked
            dq = np.zeros(n)
            if free.any():
                dq[free] = np.linalg.solve(h_full[np.ix_(free, free)], g_full[free])
        q_new = _into_limits(q + dq, limits, turn)
        e_new = pose_error(model.tool_pose_in_root(q_new), target)
        cost_new = 0.5 * float(e_new @ (w * e_new))
        stalls = stalls + 1 if cost - cost_new <= _STALL_RELATIVE_DECREASE * cost else 0
        if cost_new < cost:
            q, e, cost = q_new, e_new, cost_new
            lam = max(0.1 * lam, _MIN_DAMPING)
        else:
            lam *= 10.0
            if lam > _MAX_DAMPING:
                break
    return _Attempt(
        q, float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])), iterations, False
    )


def _nearest_turn(q: FloatArray, q_ref: FloatArray, limits: JointLimits) -> FloatArray:
    """``q`` with each revolute joint shifted by whole turns towards ``q_ref``, within the limits."""
    out = q.copy()
    turns = np.round((q_ref - q) / _TWO_PI)
    shifted = q + _TWO_PI * turns
    ok = limits.revolute & (turns != 0.0) & (shifted >= limits.lower) & (shifted <= limits.upper)
    out[ok] = shifted[ok]
    return out


def solve_ik(
    model: ArmKinematics,
    target: ArrayLike,
    q_current: ArrayLike,
    limits: JointLimits,
    options: IkOptions | None = None,
) -> IkSolution:
    """Joint angles within ``limits`` whose tool pose is ``target`` (module docstring).

    Args:
        model: The arm's kinematics (:class:`ArmKinematics`).
        target: The tool pose, 4×4, in the model's root frame (translation [m]).
        q_current: The current joint angles [rad or m]: the first seed, and the one the returned
            solution is nearest to.
        limits: The joints' position limits (:meth:`JointLimits.of_model`).
        options: Tolerances, weights, iteration and restart counts (default :class:`IkOptions`).

    Returns:
        The converged solution nearest ``q_current``.

    Raises:
        UnreachableError: No attempt converged (the message gives the best attempt's position
            [m] and orientation [rad] residuals).
        ModelError: Mis-shaped or non-finite inputs.
    """
    opts = options if options is not None else IkOptions()
    goal = np.asarray(target, dtype=np.float64)
    q_ref = np.asarray(q_current, dtype=np.float64).reshape(-1)
    n = len(q_ref)
    if goal.shape != (4, 4) or not np.all(np.isfinite(goal)):
        raise ModelError("the IK target is not a finite 4×4 pose", hint="give a 4×4 transform")
    if not np.all(np.isfinite(q_ref)) or len(limits.lower) != n:
        raise ModelError(
            f"the IK needs {len(limits.lower)} finite current joint angles, got {q_ref}",
            hint="give one angle per joint of the model",
        )
    rot = goal[:3, :3]
    if np.abs(rot @ rot.T - np.eye(3)).max() > 1e-6 or np.linalg.det(rot) <= 0.0:
        raise ModelError(
            "the IK target's rotation is not a rotation matrix", hint="orthonormalise it"
        )
    lower, upper = limits.lower, limits.upper
    attempts = [_attempt(model, goal, q_ref, limits, opts)]
    if not attempts[0].converged and opts.restarts:
        rng = np.random.default_rng(opts.seed)
        lo = np.where(np.isfinite(lower), lower, q_ref - math.pi)
        hi = np.where(np.isfinite(upper), upper, q_ref + math.pi)
        for _ in range(opts.restarts):
            attempts.append(_attempt(model, goal, rng.uniform(lo, hi), limits, opts))
    converged = [a for a in attempts if a.converged]
    if not converged:
        best = min(
            attempts,
            key=lambda a: (
                a.position_error_m**2 + (opts.orientation_weight_m * a.orientation_error_rad) ** 2
            ),
        )
        raise UnreachableError(
            f"no joint angles within the limits reach the target: the best of {len(attempts)} "
            f"attempts ended {best.position_error_m:.3g} m and {best.orientation_error_rad:.3g} rad "
            f"from it (tolerances {opts.position_tolerance_m:g} m, "
            f"{opts.orientation_tolerance_rad:g} rad)",
            hint="give a pose the arm can reach, in its URDF's root frame",
            position_error_m=best.position_error_m,
            orientation_error_rad=best.orientation_error_rad,
            attempts=len(attempts),
        )
    for a in converged:
        a.q = _nearest_turn(a.q, q_ref, limits)
    chosen = min(converged, key=lambda a: float(np.sum((a.q - q_ref) ** 2)))
    return IkSolution(
        q=chosen.q,
        position_error_m=chosen.position_error_m,
        orientation_error_rad=chosen.orientation_error_rad,
        iterations=chosen.iterations,
        total_iterations=sum(a.iterations for a in attempts),
        attempts=len(attempts),
        converged_attempts=len(converged),
    )
