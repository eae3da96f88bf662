"""``joint_trajectory``: computed torque (257) along a time-optimal, jerk-limited trajectory.

The thesis (§5.6) notes that a step in the reference makes computed torque ask for large torques
and that "large motions need a trajectory generator". On each :class:`JointTarget` this
controller computes, once, the time-optimal trajectory from where it is to the target within the
velocity, acceleration and jerk limits (the ``ruckig`` library, offline calculation), then samples
it at the simulation time of every update and feeds (q_r, q̇r, q̈r) to (257). After the end it holds
the target.

Start state: if a trajectory is running, its sample at the arrival time (the reference stays
smooth); otherwise the measured q, q̇ with zero acceleration.

Default limits (WAM): velocity = the WAM's joint velocity limits 1.57, 1.05, 2.09, 2.09, 4.19,
4.19, 1.05 rad/s; acceleration 2, 2, 4, 4, 8, 8, 4 rad/s²; jerk 10× the acceleration [rad/s³].
With these, the move home (0, −2, 0, 3.1, 0, 0, 0) → initial (0, 0.75, 0, 1.5, 0, 0.9, 0) takes
3.24 s and its inverse-dynamics torques stay within 17 % of the WAM's peak torques (joint 4;
joint 2 at 15 %, mostly gravity; ``benchmarks/controllers.py`` prints the check). The thesis's
0.05 rad steps (§5.6) need no trajectory; these limits are for large moves.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from ruckig import InputParameter, Result, Ruckig, Trajectory

from mobman.control.computed_torque import (
    WAM_JOINTS,
    ArmDynamics,
    ComputedTorqueController,
    ComputedTorqueParams,
)
from mobman.control.interface import FloatArray, JointStateView, per_joint, register_controller_type
from mobman.errors import ControllerError
from mobman.msgs.types import JointTarget

__all__ = [
    "WAM_VELOCITY_LIMITS_RAD_S",
    "WAM_ACCELERATION_LIMITS_RAD_S2",
    "WAM_JERK_LIMITS_RAD_S3",
    "JointTrajectoryParams",
    "JointTrajectoryController",
    "plan_trajectory",
]

WAM_VELOCITY_LIMITS_RAD_S: tuple[float, ...] = (1.57, 1.05, 2.09, 2.09, 4.19, 4.19, 1.05)
WAM_ACCELERATION_LIMITS_RAD_S2: tuple[float, ...] = (2.0, 2.0, 4.0, 4.0, 8.0, 8.0, 4.0)
WAM_JERK_LIMITS_RAD_S3: tuple[float, ...] = tuple(10.0 * a for a in WAM_ACCELERATION_LIMITS_RAD_S2)
#: Other arms: the time [s] to reach the URDF's velocity limit at the default acceleration limit.
RAMP_TIME_S = 0.5


def plan_trajectory(
    q0: FloatArray,
    qd0: FloatArray,
    qdd0: FloatArray,
    q1: FloatArray,
    qd1: FloatArray,
    qdd1: FloatArray,
    max_velocity: FloatArray,
    max_acceleration: FloatArray,
    max_jerk: FloatArray,
    minimum_duration_s: float = 0.0,
) -> Trajectory:
    """Time-optimal (or ``minimum_duration_s``-long) synchronised trajectory (ruckig, offline).

    Raises:
        ControllerError: ruckig found no trajectory (e.g. target velocity beyond the limits).
    """
    n = len(q0)
    inp = InputParameter(n)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        q0.tolist(),
        qd0.tolist(),
        qdd0.tolist(),
    )
    inp.target_position, inp.target_velocity, inp.target_acceleration = (
        q1.tolist(),
        qd1.tolist(),
        qdd1.tolist(),
    )
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (
        max_velocity.tolist(),
        max_acceleration.tolist(),
        max_jerk.tolist(),
    )
    if minimum_duration_s > 0.0:
        inp.minimum_duration = minimum_duration_s
    trajectory = Trajectory(n)
    result = Ruckig(n).calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        raise ControllerError(
            f"no trajectory to the target: ruckig {result.name}",
            hint="check the target (and its velocity/acceleration) against the limits",
            result=result.name,
        )
    return trajectory


@dataclass(frozen=True)
class JointTrajectoryParams(ComputedTorqueParams):
    """Parameters of ``joint_trajectory`` (plus :class:`ComputedTorqueParams`).

    Attributes:
        max_velocity: [rad/s], one or per joint; ``None``: the WAM's limits for the WAM joints,
            the URDF's velocity limits for other joints.
        max_acceleration: [rad/s²]; ``None``: :data:`WAM_ACCELERATION_LIMITS_RAD_S2` for the
            WAM, the URDF's velocity limit / :data:`RAMP_TIME_S` for other joints.
        max_jerk: [rad/s³]; ``None``: :data:`WAM_JERK_LIMITS_RAD_S3` for the WAM, 10 × the
            acceleration limit per second for other joints.
    """

    max_velocity: float | tuple[float, ...] | None = None
    max_acceleration: float | tuple[float, ...] | None = None
    max_jerk: float | tuple[float, ...] | None = None


class JointTrajectoryController(ComputedTorqueController):
    """Computed torque along a ruckig trajectory to each :class:`JointTarget`.

    Its position, and optionally final velocity/acceleration.

    Status: as ``computed_torque`` (``goal_error_rad`` to the trajectory's end) plus
    ``trajectory_time_s`` (time along it, −1 when none) and ``trajectory_duration_s``.
    """

    type_name = "joint_trajectory"
    description = "WAM computed torque along a jerk-limited trajectory to a JointTarget (ruckig)"
    reference_type: ClassVar[type | None] = JointTarget
    params_type: ClassVar[type] = JointTrajectoryParams

    def __init__(self, name: str, model: ArmDynamics | None = None) -> None:
        super().__init__(name, model)
        self.trajectory: Trajectory | None = None
        self.trajectory_start_s = 0.0
        self.target_position: FloatArray | None = None
        self._vmax = self._amax = self._jmax = np.zeros(0)

    @property
    def status_names(self) -> tuple[str, ...]:
        """The computed-torque status plus the time along the trajectory and its duration [s]."""
        return super().status_names + ("trajectory_time_s", "trajectory_duration_s")

    def _urdf_defaults(self) -> tuple[FloatArray, FloatArray, FloatArray] | None:
        """Velocity, acceleration and jerk limits from the URDF's velocity limits, if it has them.

        a_max = v_max / :data:`RAMP_TIME_S` (full speed in that time), j_max = 10 a_max per second
        (the WAM's tables keep that ratio too).
        """
        joints = self.context.urdf_joint_limits(self.joints)
        if joints is None or not all(j.velocity > 0.0 for j in joints.values()):
            return None
        vmax = np.array([joints[j].velocity for j in self.joints], dtype=np.float64)
        amax = vmax / RAMP_TIME_S
        return vmax, amax, 10.0 * amax

    def _limit(self, value: Any, default: Any, key: str) -> FloatArray:
        n = len(self.joints)
        if value is None:
            if default is None:
                raise ControllerError(
                    f"'{key}' is required: the URDF gives no velocity limits for {self.joints}",
                    hint=f"set '{key}'",
                    key=key,
                )
            value = default
        arr = per_joint(value, n, key)
        if np.any(arr <= 0.0):
            raise ControllerError(f"'{key}' must be > 0", hint=f"give positive '{key}'", key=key)
        return arr

    def _limits_from(self, p: JointTrajectoryParams) -> None:
        defaults: tuple[Any, Any, Any]
        if self.joints == WAM_JOINTS:
            defaults = (
                WAM_VELOCITY_LIMITS_RAD_S,
                WAM_ACCELERATION_LIMITS_RAD_S2,
                WAM_JERK_LIMITS_RAD_S3,
            )
        else:
            defaults = self._urdf_defaults() or (None, None, None)
        self._vmax = self._limit(p.max_velocity, defaults[0], "max_velocity")
        self._amax = self._limit(p.max_acceleration, defaults[1], "max_acceleration")
        self._jmax = self._limit(p.max_jerk, defaults[2], "max_jerk")

    def on_configure(self, params: JointTrajectoryParams) -> None:
        """Configure the computed torque and the velocity, acceleration and jerk limits."""
        super().on_configure(params)
        self._limits_from(params)
        self.trajectory = None

    def on_parameters(self, old: Any, new: Any) -> None:
        """Apply new parameters and trajectory limits (a trajectory under way keeps its plan)."""
        super().on_parameters(old, new)
        self._limits_from(new)

    def on_activate(self, state: JointStateView) -> None:
        """Hold the activation pose, with no trajectory."""
        super().on_activate(state)
        self.trajectory = None

    def start_trajectory(
        self,
        t_s: float,
        state: JointStateView,
        q1: FloatArray,
        qd1: FloatArray | None = None,
        qdd1: FloatArray | None = None,
        minimum_duration_s: float = 0.0,
    ) -> None:
        """Plan from the current reference/state to (q1, q̇1, q̈1) and follow it from ``t_s``.

        Raises:
            ControllerError: No trajectory exists.
        """
        n = len(self.joints)
        if self.trajectory is not None:
            q0, qd0, qdd0 = self._sample(t_s)
        else:
            q, qd, _ = self.select(state)
            q0, qd0, qdd0 = q.copy(), qd.copy(), np.zeros(n)
        qd1 = np.zeros(n) if qd1 is None else qd1
        qdd1 = np.zeros(n) if qdd1 is None else qdd1
        self.trajectory = plan_trajectory(
            q0, qd0, qdd0, q1, qd1, qdd1, self._vmax, self._amax, self._jmax, minimum_duration_s
        )
        self.trajectory_start_s = t_s
        self.target_position = np.array(q1, dtype=np.float64)

    def accept_reference(self, reference: JointTarget, t_s: float, state: JointStateView) -> None:
        """Plan a jerk-limited trajectory from where the arm is going now to the target, from ``t_s``."""
        order = self.joint_order(reference.names)
        q1 = self._vector(reference.position, order, "position")
        qd1 = self._vector(reference.velocity, order, "velocity")
        qdd1 = self._vector(reference.acceleration, order, "acceleration")
        self.start_trajectory(t_s, state, q1, qd1, qdd1)

    def _sample(self, t_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        assert self.trajectory is not None
        tt = min(max(t_s - self.trajectory_start_s, 0.0), self.trajectory.duration)
        p, v, a = self.trajectory.at_time(tt)
        return np.asarray(p), np.asarray(v), np.asarray(a)

    def goal_position(self) -> FloatArray:
        """The end of the trajectory [rad] (the hold position before the first one)."""
        if self.trajectory is None or self.target_position is None:
            return self._q_r
        return self.target_position

    def reference_at(
        self, t_s: float, q: FloatArray, qd: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The trajectory's (q, q̇, q̈) at ``t_s`` (the hold reference before the first one)."""
        if self.trajectory is None:
            return self._q_r, self._qd_r, self._qdd_r
        return self._sample(t_s)

    def compute(
        self, tick: int, t_s: float, dt_s: float, state: JointStateView
    ) -> tuple[FloatArray, tuple[float, ...]]:
        """Computed torque along the trajectory; the status gains its time and duration."""
        out, status = super().compute(tick, t_s, dt_s, state)
        if self.trajectory is None:
            return out, status + (-1.0, 0.0)
        return out, status + (
            min(t_s - self.trajectory_start_s, self.trajectory.duration),
            self.trajectory.duration,
        )


register_controller_type(JointTrajectoryController.type_name, JointTrajectoryController)
