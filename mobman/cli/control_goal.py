"""``mobman control goal``.

Send a controller its reference from the shell, and optionally wait until the goal is reached (like
``ros2 action send_goal --feedback``).

The goal's form follows the controller's type (from the supervisor's ``list_controllers``):

==========================  ================================================================
type                        arguments
==========================  ================================================================
``nonsmooth_backstepping``  ``X Y THETA``: base pose in the odom frame [m, m, rad] → BaseGoal
``linearizing``             ``V_DOT OMEGA_DOT`` [m/s², rad/s²] → BaseAcceleration (no goal
                            to reach: ``--wait`` is refused)
``computed_torque``,        one position per joint [rad] (7 for the WAM), or a named pose
``joint_trajectory``        (:data:`NAMED_POSES`) → JointTarget
``cartesian_goal``          ``X Y Z QX QY QZ QW`` or ``X Y Z ROLL PITCH YAW``: tool pose in the
                            shoulder frame [m, unit quaternion or rad] → CartesianTarget
==========================  ================================================================

Angles may carry a ``deg`` suffix (``90deg``). The controller says when its goal is reached:
``ControllerStatus.goal_reached`` (tolerances and settle time are its parameters, see
:mod:`mobman.control.goal`), and ``accepted_references`` tells that the goal sent here was taken.
This module holds the parsing (pure) and the send-and-wait loop (given an open bus).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from mobman.errors import MobmanError

__all__ = [
    "EXIT_REACHED",
    "EXIT_FAILED",
    "EXIT_USAGE",
    "EXIT_TIMEOUT",
    "EXIT_DEACTIVATED",
    "EXIT_CONTROLLER_ERROR",
    "EXIT_CODES_HELP",
    "NAMED_POSES",
    "GOAL_KINDS",
    "GoalArgumentError",
    "GoalOutcome",
    "build_reference",
    "goal_errors",
    "feedback_line",
    "send_goal",
]

#: The goal was reached (with --wait), or taken by the controller (without).
EXIT_REACHED = 0
#: No stack or supervisor, the supervisor refused, the controller is not active, or no status came.
EXIT_FAILED = 1
#: The arguments do not fit the controller's type (or the type takes no goal).
EXIT_USAGE = 2
#: --timeout passed before the goal was reached.
EXIT_TIMEOUT = 3
#: The controller was switched away or deactivated while waiting.
EXIT_DEACTIVATED = 4
#: The controller reported an error status (failed update, safe command) or rejected the goal.
EXIT_CONTROLLER_ERROR = 5

EXIT_CODES_HELP = (
    "Exit codes: 0 goal reached (with --wait) or taken; 1 no stack/supervisor, refused, controller "
    "not active or silent; 2 arguments do not fit the controller's type; 3 --timeout passed; "
    "4 controller switched away or deactivated while waiting; 5 controller error status or goal rejected."
)


def _named_poses() -> dict[str, tuple[float, ...]]:
    from mobman.models import wam

    return {
        "home": tuple(float(v) for v in wam.HOME),
        "home_libbarrett": tuple(float(v) for v in wam.HOME_LIBBARRETT),
        "initial": tuple(float(v) for v in wam.INITIAL),
        "zero": tuple(float(v) for v in wam.ZERO),
    }


#: Named WAM poses [rad] (:mod:`mobman.models.wam`): home, home_libbarrett, initial, zero.
NAMED_POSES: dict[str, tuple[float, ...]] = _named_poses()


class GoalArgumentError(MobmanError):
    """The goal's arguments do not fit the controller's type (exit code :data:`EXIT_USAGE`)."""


@dataclass(frozen=True)
class GoalKind:
    """How one controller type takes a goal from the command line.

    Attributes:
        usage: The arguments, as in the help (``X Y THETA``).
        meaning: What they are, with units.
        has_goal: Whether the type reports ``goal_reached`` (``--wait`` makes sense).
    """

    usage: str
    meaning: str
    has_goal: bool = True


GOAL_KINDS: dict[str, GoalKind] = {
    "nonsmooth_backstepping": GoalKind("X Y THETA", "a base pose in the odom frame [m, m, rad]"),
    "linearizing": GoalKind("V_DOT OMEGA_DOT", "base accelerations [m/s², rad/s²]", has_goal=False),
    "computed_torque": GoalKind("Q1 … Qn | POSE", "one position per joint [rad] or a named pose"),
    "joint_trajectory": GoalKind("Q1 … Qn | POSE", "one position per joint [rad] or a named pose"),
    "cartesian_goal": GoalKind(
        "X Y Z QX QY QZ QW | X Y Z ROLL PITCH YAW",
        "a tool pose in the shoulder frame [m, unit quaternion or rad]",
    ),
}


def _kinds_text() -> str:
    return "; ".join(f"{t}: {k.usage}" for t, k in GOAL_KINDS.items())


def _number(text: str, what: str, *, angle: bool = False) -> float:
    """A finite number; angles may end in ``deg``."""
    raw = text.strip()
    scale = 1.0
    if angle and raw.lower().endswith("deg"):
        raw, scale = raw[:-3], math.pi / 180.0
    try:
        value = float(raw) * scale
    except ValueError:
        unit = " (an angle may end in 'deg')" if angle else ""
        raise GoalArgumentError(
            f"{what}: '{text}' is not a number{unit}", hint="give plain numbers, e.g. 1.5 or -0.25"
        ) from None
    if not math.isfinite(value):
        raise GoalArgumentError(f"{what}: '{text}' is not finite", hint="give finite numbers")
    return value


def _expect(
    controller: str, type_name: str, args: Sequence[str], expected: str
) -> GoalArgumentError:
    got = " ".join(args) if args else "nothing"
    return GoalArgumentError(
        f"'{controller}' ({type_name}) takes {expected}; got {len(args)} value(s): {got}",
        hint=f"mobman control goal {controller} {GOAL_KINDS[type_name].usage}",
    )


def build_reference(
    controller: str,
    type_name: str,
    args: Sequence[str],
    joints: Sequence[str] = (),
    *,
    arm_angle_rad: float | None = None,
    duration_s: float = 0.0,
) -> Any:
    """The reference message of a controller of type ``type_name`` from the command's arguments.

    Args:
        controller: Controller name (for the messages).
        type_name: Its type (``ControllerState.type``).
        args: The goal's arguments (module docstring).
        joints: The joints it commands, in its order (arm types; from its command interfaces).
        arm_angle_rad: ``cartesian_goal`` only: the IK's arm angle φ [rad] (None: keep).
        duration_s: ``cartesian_goal`` only: minimum duration of the motion [s].

    Returns:
        A BaseGoal, BaseAcceleration, JointTarget or CartesianTarget.

    Raises:
        GoalArgumentError: The type takes no goal, or the arguments do not fit it (the message
            says what was expected).
    """
    from mobman.msgs import BaseAcceleration, BaseGoal, CartesianTarget, JointTarget

    if type_name not in GOAL_KINDS:
        raise GoalArgumentError(
            f"'{controller}' is a {type_name} controller, which takes no goal from `mobman control goal`",
            hint=f"send a goal to a controller of one of these types: {_kinds_text()}",
        )
    if type_name == "nonsmooth_backstepping":
        if len(args) != 3:
            raise _expect(
                controller, type_name, args, "a base pose X Y THETA [m, m, rad] in the odom frame"
            )
        x, y = _number(args[0], "X [m]"), _number(args[1], "Y [m]")
        return BaseGoal(
            x_m=x, y_m=y, theta_rad=_number(args[2], "THETA [rad]", angle=True), frame="odom"
        )
    if type_name == "linearizing":
        if len(args) != 2:
            raise _expect(
                controller, type_name, args, "accelerations V_DOT OMEGA_DOT [m/s², rad/s²]"
            )
        return BaseAcceleration(
            v_dot_m_s2=_number(args[0], "V_DOT [m/s²]"),
            omega_dot_rad_s2=_number(args[1], "OMEGA_DOT [rad/s²]"),
        )
    if type_name in ("computed_torque", "joint_trajectory"):
        n = len(joints)
        expected = (
            f"{n} joint positions [rad] ({', '.join(joints)})"
            if n
            else "one position per joint [rad]"
        )
        if len(args) == 1 and not _looks_numeric(args[0]):
            name = args[0].lower()
            if name not in NAMED_POSES:
                raise GoalArgumentError(
                    f"'{controller}': unknown pose '{args[0]}'",
                    hint=f"use one of {', '.join(NAMED_POSES)}, or give {expected}",
                )
            from mobman.control.computed_torque import WAM_JOINTS

            if tuple(joints) and tuple(joints) != WAM_JOINTS:
                raise GoalArgumentError(
                    f"'{controller}': the named poses are WAM poses, and it commands {', '.join(joints)}",
                    hint=f"give {expected}",
                )
            return JointTarget(position=NAMED_POSES[name], names=tuple(joints) or WAM_JOINTS)
        if n and len(args) != n:
            raise _expect(
                controller,
                type_name,
                args,
                f"{expected} or a named pose ({', '.join(NAMED_POSES)})",
            )
        if not args:
            raise _expect(
                controller,
                type_name,
                args,
                f"{expected} or a named pose ({', '.join(NAMED_POSES)})",
            )
        position = tuple(_number(a, f"joint {i + 1} [rad]", angle=True) for i, a in enumerate(args))
        return JointTarget(position=position, names=tuple(joints))
    # cartesian_goal
    if len(args) not in (6, 7):
        raise _expect(
            controller,
            type_name,
            args,
            "a tool pose X Y Z QX QY QZ QW or X Y Z ROLL PITCH YAW [m, rad] in the shoulder frame",
        )
    position = tuple(_number(a, w) for a, w in zip(args[:3], ("X [m]", "Y [m]", "Z [m]")))
    if len(args) == 7:
        q = [_number(a, w) for a, w in zip(args[3:], ("QX", "QY", "QZ", "QW"))]
        norm = math.sqrt(sum(v * v for v in q))
        if norm < 1e-9:
            raise GoalArgumentError(
                f"'{controller}': the quaternion {' '.join(args[3:])} is zero",
                hint="give a unit quaternion QX QY QZ QW",
            )
        quaternion = tuple(v / norm for v in q)
    else:
        roll, pitch, yaw = (
            _number(a, w, angle=True)
            for a, w in zip(args[3:], ("ROLL [rad]", "PITCH [rad]", "YAW [rad]"))
        )
        quaternion = _quaternion_from_rpy(roll, pitch, yaw)
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise GoalArgumentError(
            f"--duration {duration_s} must be >= 0",
            hint="give a duration in seconds (0: as fast as the limits allow)",
        )
    return CartesianTarget(
        position_m=position,
        quaternion_xyzw=quaternion,
        arm_angle_rad=arm_angle_rad,
        duration_s=duration_s,
    )


def _looks_numeric(text: str) -> bool:
    raw = text.strip().lower()
    raw = raw[:-3] if raw.endswith("deg") else raw
    try:
        float(raw)
    except ValueError:
        return False
    return True


def _quaternion_from_rpy(
    roll: float, pitch: float, yaw: float
) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


# ---------------------------------------------------------------------- feedback


def goal_errors(type_name: str, status: Any) -> dict[str, float]:
    """The errors to the goal in a ControllerStatus, by name with units.

    Base: ``distance_m`` (e), ``heading_error_rad``; arm: ``joint_error_max_rad`` (max over the
    joints of |q_goal − q|); linearizing: ``v_m_s``, ``omega_rad_s``. Empty without a status.
    """
    if status is None:
        return {}
    values = dict(zip(status.names, status.values))
    picks = {
        "nonsmooth_backstepping": (("distance_m", "e"), ("heading_error_rad", "heading_error_rad")),
        "linearizing": (("v_m_s", "u1"), ("omega_rad_s", "u2")),
    }.get(type_name, (("joint_error_max_rad", "goal_error_rad"),))
    return {out: float(values[name]) for out, name in picks if name in values}


def feedback_line(type_name: str, status: Any, elapsed_s: float) -> str:
    """One line of feedback: the errors to the goal and the time waited."""
    errors = goal_errors(type_name, status)
    parts: list[str] = []
    if "distance_m" in errors:
        parts.append(f"distance {errors['distance_m']:.3f} m")
    if "heading_error_rad" in errors:
        parts.append(f"heading error {math.degrees(errors['heading_error_rad']):+.2f}°")
    if "joint_error_max_rad" in errors:
        parts.append(f"joint error {errors['joint_error_max_rad']:.4f} rad (max)")
    if status is not None:
        values = dict(zip(status.names, status.values))
        if type_name == "nonsmooth_backstepping" and "u1" in values:
            parts.append(f"v {values['u1']:+.3f} m/s")
        if "trajectory_duration_s" in values and values.get("trajectory_time_s", -1.0) >= 0.0:
            parts.append(
                f"trajectory {values['trajectory_time_s']:.2f}/{values['trajectory_duration_s']:.2f} s"
            )
    if not parts:
        parts.append("waiting for the controller's status")
    return "  ".join(parts) + f"  [{elapsed_s:.1f} s]"


# ---------------------------------------------------------------------- send and wait


@dataclass
class GoalOutcome:
    """How a goal ended.

    Attributes:
        code: Exit code (``EXIT_*``).
        outcome: ``reached``, ``taken``, ``sent``, ``timeout``, ``deactivated``, ``error``,
            ``rejected`` or ``no_status``.
        message: One line for the user.
        status: The last ControllerStatus seen (None if none).
        elapsed_s: Wall-clock time from sending the goal [s].
        sim_elapsed_s: Simulation time between the first and the last status seen [s].
    """

    code: int
    outcome: str
    message: str
    status: Any = None
    elapsed_s: float = 0.0
    sim_elapsed_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def reached(self) -> bool:
        """Whether the controller reported the goal reached."""
        return self.outcome == "reached"


#: How long to wait for the controller's first status [s] (it publishes at 100 Hz of sim time).
FIRST_STATUS_WAIT_S = 3.0
#: Re-send the goal this often until the controller's status shows it taken [s].
RESEND_EVERY_S = 0.5
#: How often to ask the supervisor whether the controller is still active [s].
STATE_POLL_EVERY_S = 1.0
#: Without --wait: how long to wait for the status saying the goal was taken [s].
CONFIRM_WAIT_S = 3.0


def send_goal(
    bus: Any,
    robot: str,
    controller: str,
    type_name: str,
    reference: Any,
    *,
    wait: bool,
    timeout_s: float,
    controller_state: Callable[[], Any],
    feedback: Callable[[str], None] | None = None,
    feedback_every_s: float = 1.0,
) -> GoalOutcome:
    """Send ``reference`` to ``controller`` and, with ``wait``, follow its status until the goal is reached or the wait ends.

    The controller's first status gives the count of references it has taken; the goal is
    re-sent every 0.5 s until a status shows that count grown (or the rejected count: the goal
    was refused), and from then on ``goal_reached`` is about this goal.

    Args:
        bus: An open :class:`mobman.bus.Bus` linked to the stack.
        robot: The controller's robot (``ControllerState.robot``).
        controller: Controller name.
        type_name: Its type.
        reference: The message to send (:func:`build_reference`).
        wait: Follow until reached (else return once the goal is taken).
        timeout_s: Wall-clock limit [s] from sending (0: none).
        controller_state: Returns the supervisor's ControllerState of it now (None if unknown);
            called every :data:`STATE_POLL_EVERY_S` while waiting.
        feedback: Called with a feedback line every ``feedback_every_s`` while waiting.
        feedback_every_s: Period of the feedback [s].
    """
    from mobman.bus import Keys
    from mobman.msgs import ControllerStatus

    keys = Keys(bus.prefix)
    status_key = keys.status(robot, controller)
    statuses = bus.subscriber(status_key, ControllerStatus, mode="queue", depth=1000)
    publisher = bus.publisher(keys.reference(robot, controller), type(reference))
    start = time.monotonic()
    deadline = start + timeout_s if timeout_s > 0.0 else math.inf

    def outcome(code: int, kind: str, message: str, status: Any, first: Any) -> GoalOutcome:
        sim = (
            (status.stamp_ns - first.stamp_ns) * 1e-9
            if status is not None and first is not None
            else 0.0
        )
        return GoalOutcome(code, kind, message, status, time.monotonic() - start, sim)

    first = statuses.recv(timeout_s=min(FIRST_STATUS_WAIT_S, max(deadline - start, 0.0)))
    baseline = first.message if first is not None else None
    if baseline is None:
        publisher.put(reference)
        if not wait:
            return outcome(
                EXIT_REACHED,
                "sent",
                f"goal sent to '{controller}' (not confirmed: no status from it on {status_key})",
                None,
                None,
            )
        return outcome(
            EXIT_FAILED,
            "no_status",
            f"no status from '{controller}' on {status_key} within {FIRST_STATUS_WAIT_S:g} s: is the simulator running "
            "(paused: `mobman sim resume`)?",
            None,
            None,
        )
    accepted0, rejected0 = baseline.accepted_references, baseline.rejected_references
    publisher.put(reference)
    last_put = time.monotonic()
    taken = False
    last = baseline
    next_poll = time.monotonic() + STATE_POLL_EVERY_S
    next_feedback = time.monotonic() + feedback_every_s
    confirm_deadline = min(deadline, time.monotonic() + CONFIRM_WAIT_S) if not wait else deadline
    while True:
        now = time.monotonic()
        if now >= (deadline if wait or taken else confirm_deadline):
            if not taken and not wait:
                return outcome(
                    EXIT_REACHED,
                    "sent",
                    f"goal sent to '{controller}' (not confirmed within {CONFIRM_WAIT_S:g} s)",
                    last,
                    baseline,
                )
            where = f"; {feedback_line(type_name, last, now - start)}" if last is not None else ""
            return outcome(
                EXIT_TIMEOUT,
                "timeout",
                f"'{controller}' did not reach the goal within --timeout {timeout_s:g} s{where}",
                last,
                baseline,
            )
        received = statuses.recv(timeout_s=min(0.1, max(deadline - now, 0.0)))
        batch = [received.message] if received is not None else []
        batch += [r.message for r in statuses.drain()]
        for msg in batch:
            last = msg
            if not msg.ok:
                return outcome(
                    EXIT_CONTROLLER_ERROR,
                    "error",
                    f"'{controller}' failed: {msg.error or 'update failed'} (it sends the safe command; see `mobman control list -v`)",
                    msg,
                    baseline,
                )
            if not taken:
                if msg.accepted_references > accepted0:
                    taken = True
                elif msg.rejected_references > rejected0:
                    return outcome(
                        EXIT_CONTROLLER_ERROR,
                        "rejected",
                        f"'{controller}' rejected the goal: {msg.reference_error or 'no reason given'}",
                        msg,
                        baseline,
                    )
            if taken and wait and msg.goal_reached:
                return outcome(
                    EXIT_REACHED,
                    "reached",
                    f"'{controller}' reached the goal: {feedback_line(type_name, msg, time.monotonic() - start)}",
                    msg,
                    baseline,
                )
        if taken and not wait:
            return outcome(EXIT_REACHED, "taken", f"goal taken by '{controller}'", last, baseline)
        now = time.monotonic()
        if not taken and now - last_put >= RESEND_EVERY_S:
            publisher.put(reference)
            last_put = now
        if now >= next_poll:
            next_poll = now + STATE_POLL_EVERY_S
            state = controller_state()
            if state is not None and state.state != "active":
                return outcome(
                    EXIT_DEACTIVATED,
                    "deactivated",
                    f"'{controller}' was switched away while waiting (now {state.state})",
                    last,
                    baseline,
                )
        if wait and feedback is not None and now >= next_feedback:
            next_feedback = now + feedback_every_s
            feedback(feedback_line(type_name, last if taken else None, now - start))
