"""An unknown payload at the WAM's tool, identified on line and pushed into the arm's computed torque (#18).

The simulator carries a point mass at the tool (``--payload-kg``, ``--payload-com`` in the tool
frame ``wam_tool``) that the arm's controller ``wam_trajectory`` (computed torque (257) along
ruckig trajectories) does not know. World ``wam`` (fixed base), lockstep.

1. **Excite** (payload unknown): the arm moves through :data:`EXCITATION` (joint goals at half
   the WAM's speed limits, ``time_scale``) while the identification service
   (``services.ident --estimator payload``: RLS on joint 7's columns of Pinocchio's torque
   regressor, :mod:`mobman.ident.payload`) reads the joint states.
2. **Gate and push**: ``services.adapt --robot wam --config adapt_payload.yaml`` (the gated
   adaptation path, :class:`mobman.ident.adaptation.AdaptationGate`: converged, covariance,
   stable over 3 estimates, a change worth a push) sends ``payload_mass_kg`` and
   ``payload_com_in_tool_m`` by ``set_parameters`` to the arm's ``wam_trajectory`` and, on
   ``twil_wam``, to the base's ``twil_backstepping`` (its scheduled K(q_arm) then carry the
   payload at the tool); each host applies them at a tick boundary. The scenario waits until
   every target has had a push.
3. **Measure**: back to the start pose (:data:`RECOVER_S`, not measured), then the same moves again; the tracking error is max |q_r − q| over the joints and
   this phase (the controller's ``error_<joint>`` status).

A second run knows the payload from the start (the true values set before phase 1) and measures
the same phase 3: ``arm_tracking_error_rad`` should be within 1.5× its
``arm_tracking_error_known_rad``. ``arm_tracking_error_unknown_rad`` is phase 1's error with the
payload unknown (what the identification buys).

Why 4 kg failed (measured, 4 kg at (0.05, 0, 0.03) m): computed torque's feedback is
D(q)(Kp e + Kd ė), and without the payload the wrist's D_77 is 1e-4 kg·m² (0.0101 with it), so
the unknown payload's ~2 N·m of gravity drags the wrist onto its position limits during the
excitation. The simulator's limit constraint forces are not in the effort state, and those samples
biased the estimate to 3.90 kg, 2.9 mm off; pushed, that model left 2.37 rad of wrist error (the
known run: 0.00037 rad). The identifier now refuses samples within 0.02 rad of a limit
(:mod:`mobman.ident.payload`, flag ``limit``): 4 kg is then identified to 2e-8 relative, and the
tracking equals the known run's (ratio 1.00).

``world="twil_wam"``: the base holds its pose under ``twil_backstepping`` while the arm moves
(excitation at :data:`TIME_SCALE` 0.25, the shoulder tilted back by
:data:`MOBILE_SHOULDER_OFFSET_RAD`, the arm at :data:`ARM_MOBILE_KP` / :data:`ARM_MOBILE_KD` with
the feedback inertia floor :data:`ARM_FEEDBACK_INERTIA_FLOOR_KGM2`); with the payload unknown the
arm first holds its start pose until the gate pushed a first model (at most :data:`HOLD_MAX_S`),
and the gate is stopped after the excitation (identify, then use); then the arm folds to
:data:`CARRY` and the base drives to :data:`BASE_GOAL` for :data:`BASE_S` with K(q_arm) carrying
the pushed payload (``position_error_m``, ``heading_error_rad`` in ground truth; on ``wam`` they
are ``null``).

The cause of the base's failure (measured, #18): not the wheel contacts (μ = 1 rubber on floor,
pyramid friction, unchanged) but the robot's balance. The Twil stands on two wheels and one rear
castor; at :data:`START` the whole robot's centre of mass is 6.0 cm behind the wheel axle with no
payload, 1.3 cm with 4 kg (``WholeBodyModel.with_payload(...).base_constants(q).mass_com_x_kgm``),
so braking or the wrist sagging tips the base forward, its rear castor lifted: knowing the payload, with no
excitation at all, the base spun 0.82 rad within 1 s and ended 1.22 m / 2.4 rad from its goal
(0 kg and 2 kg: 5.5 / 5.3 mm). In :data:`CARRY` the centre of mass is 11 cm behind the axle for
0–4 kg: the known 4 kg run ends 5.5 mm / 1.2 mrad from the goal. The tipped base also biases the
fixed-base identifier (gravity no longer along the arm's base z).

The identifier on ``twil_wam`` reads the chassis's 6-DOF motion (the simulator's
``publish_base_state``, ``services.ident --base-state twil``) and regresses on the arm rows of the
robot on a free-flyer root (:mod:`mobman.models.floating_base`). Measured with 4 kg at
(0.05, 0, 0.03) m, lockstep, colocated. The fixed-base regressor it replaces left 0.3-0.9 N·m rms of
residual on joints 1-3 with the true payload: the chassis pitches and rolls on its wheels and
castor and drifts 1.3 cm under the arm's swing. Its best estimate was 3.995 kg with the COM 0.43-0.47
mm off. That is 18 mN·m on joint 7, whose stiffness (D_77 + Λ_7) Kp_7 is 26 N·m/rad. So the arm
tracked to 0.66-0.91 mrad with the identified payload against 0.34 mrad knowing it: 1.9-2.7x,
over the issue's 1.5x. With the floating-base regressor the residual is 1e-6 N·m rms. The
hold's first push (1.4 s) is 3.9999997 kg with the COM 3e-8 m off, and the ratio is 1.00.

Measured on ``twil_wam`` with the COM at (0.05, 0, 0.03) m (identified / known payload):

| payload | mass estimate | COM error | arm, identified / known | ratio | base goal (identified) |
|---|---|---|---|---|---|
| 1 kg | 0.99999992 kg | 1.6e-7 m | 0.163 / 0.163 mrad | 1.00 | 5.7 mm, 1.7 mrad |
| 2.5 kg | 2.4999998 kg | 5.1e-8 m | 0.249 / 0.249 mrad | 1.00 | 5.6 mm, 1.4 mrad |
| 4 kg | 3.9999997 kg | 3.2e-8 m | 0.343 / 0.343 mrad | 1.00 | 5.6 mm, 1.4 mrad |

What was tried on the fixed-base regressor before that, and dropped (measured):

- Kp_7 400: COM 0.16 mm off but 1.75 mrad, 5.1x.
- Kp_7 6400 with Λ_7 = 2e-4: the hold's early pushes were 9 cm off along the unobservable
  direction of one static pose, then threw the arm (5.6 rad).
- No hold, the excitation with the payload unknown: 4 kg was fine to 3.99 kg / 3 mm until a swing
  tipped the base, then 2.4 kg and 5.3 rad. 1 kg: 0.997 kg, but COM 1.5 mm off and 13.7x.
- An excitation test in the identifier's convergence (P itself, not σ²P), with wrist-only passes
  in place of the static hold: 1 kg passed everything but the ratio (4.2x), and 4 kg flailed
  after a push mid-motion (5.4 rad, base 2-3 m off).
- The fixed-base regressor on the wrist rows only (joints 4-7; offline, on a recorded excitation):
  COM 0.31 mm off, against 0.69 mm on all rows. The planar whole-body regressor (the base's v and ω
  from its wheels): 0.66 mm.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mobman.models.differential_drive import wrap_angle
from mobman.msgs import ControllerStatus, JointTarget, ParameterEstimate
from mobman.scenarios.harness import (
    TWIL_WHEELS,
    WAM_JOINTS,
    Stack,
    claims_for,
    joint_rows,
    pose_rows,
    status_table,
    twil_host,
    wam_host,
)
from mobman.scenarios.plotting import line_plot

CONTROLLER = "wam_trajectory"
HOST = "wam_ctrl"
START: tuple[float, ...] = (0.0, 0.75, 0.0, 1.5, 0.0, 0.9, 0.0)
#: Joint goals of one pass [rad] (every joint moves; within the WAM's limits).
EXCITATION: tuple[tuple[float, ...], ...] = (
    (0.6, 0.3, 0.5, 1.9, 0.8, -0.5, 1.2),
    (-0.5, 1.0, -0.6, 1.0, -0.9, 0.8, -1.2),
    (0.3, 0.5, 0.8, 2.2, 0.5, -0.9, 0.6),
    START,
)
#: Shoulder (joint 2) offset of the whole excitation on ``twil_wam`` [rad]: tilted back, the robot's
#: centre of mass stays >= 5.4 cm behind the wheel axle at every goal with 4 kg (1.3 cm at
#: :data:`START`, where the base tips forward on its wheels under the arm).
MOBILE_SHOULDER_OFFSET_RAD = -0.6


def _poses(world: str) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...]]:
    """The start pose and the excitation goals of ``world`` [rad]."""
    if world != "twil_wam":
        return START, EXCITATION

    def shift(q: tuple[float, ...]) -> tuple[float, ...]:
        return (q[0], q[1] + MOBILE_SHOULDER_OFFSET_RAD, *q[2:])

    return shift(START), tuple(shift(g) for g in EXCITATION)


#: The arm's feedback inertia floor Λ on ``twil_wam`` [kg·m²] (``feedback_inertia_floor_kgm2`` of
#: :mod:`mobman.control.computed_torque`): the feedback's stiffness does not fall with the wrist's
#: payload-free inertia, so the arm holds the payload before it is identified.
ARM_FEEDBACK_INERTIA_FLOOR_KGM2: tuple[float, ...] = (0.0, 0.5, 0.0, 0.3, 0.005, 0.005, 0.0005)
#: The arm's gains on ``twil_wam`` (Kp [1/s²], Kd [1/s]): ωn 20 rad/s, 40 on joints 5-6 and 50 on
#: joint 7, ζ = 1 (measured stable with :data:`ARM_FEEDBACK_INERTIA_FLOOR_KGM2`; Kp_7 6400 was
#: not). The wrist's stiffness (D_jj + Λ_j) Kp_j sets the error a payload estimate's residual
#: leaves (4 kg: 0.16 mm of COM error is 6 mN·m on joint 7, 1.4 mrad at Kp 400).
ARM_MOBILE_KP: tuple[float, ...] = (400.0, 400.0, 400.0, 400.0, 1600.0, 1600.0, 2500.0)
ARM_MOBILE_KD: tuple[float, ...] = (40.0, 40.0, 40.0, 40.0, 80.0, 80.0, 100.0)
#: Base controller on ``twil_wam`` (K(q_arm) scheduled, with the payload once pushed).
BASE_CONTROLLER = "twil_backstepping"
#: The gate's thresholds (``services.adapt --config``; packaged config file).
ADAPT_CONFIG = "adapt_payload.yaml"
#: The base's goal on ``twil_wam`` (x [m], y [m], θ [rad]), odometry frame.
BASE_GOAL: tuple[float, float, float] = (1.0, 0.5, math.pi / 2)
#: The arm's pose while the base drives on ``twil_wam`` [rad]: upper arm tilted back, forearm folded
#: over the base, so the whole robot's centre of mass stays 11 cm behind the wheel axle with any
#: payload of 0-4 kg (at :data:`START` a 4 kg payload brings it to 1.3 cm behind the axle, and the
#: base, on two wheels and one rear castor, tips forward when it brakes).
CARRY: tuple[float, ...] = (0.0, -0.5, 0.0, 2.0, 0.0, 0.5, 0.0)
#: Simulation time given to the base for its goal [s] (the backstepping scenario's horizon).
BASE_S = 30.0
#: The excitation's time scale per world (the WAM's limits × s, s², s³): slower on the mobile
#: base, whose two wheels and one castor take the arm's reaction (at 0.5 the 4 kg estimate was
#: 3.81 kg, 2.8 cm off, with the base rocking; at 0.25, 3.97 kg, 4.7 mm).
TIME_SCALE: dict[str, float] = {"wam": 0.5, "twil_wam": 0.25}
#: On ``twil_wam``, longest hold at :data:`START` before the excitation, waiting for a first push [s].
HOLD_MAX_S = 20.0
#: Time after each move's planned end [s].
SETTLE_S = 0.3
#: Between the push and the measured pass: back to :data:`START` [s].
RECOVER_S = 4.0


def _limits(time_scale: float) -> dict[str, Any]:
    from mobman.control.joint_trajectory import (
        WAM_ACCELERATION_LIMITS_RAD_S2,
        WAM_JERK_LIMITS_RAD_S3,
        WAM_VELOCITY_LIMITS_RAD_S,
    )

    s = float(time_scale)
    return {
        "max_velocity": [float(v) * s for v in WAM_VELOCITY_LIMITS_RAD_S],
        "max_acceleration": [float(v) * s**2 for v in WAM_ACCELERATION_LIMITS_RAD_S2],
        "max_jerk": [float(v) * s**3 for v in WAM_JERK_LIMITS_RAD_S3],
    }


def _durations(
    goals: Sequence[Sequence[float]], start: Sequence[float], limits: dict[str, Any]
) -> list[float]:
    from mobman.control.joint_trajectory import plan_trajectory

    z = np.zeros(7)
    out, here = [], np.asarray(start, dtype=float)
    for goal in goals:
        g = np.asarray(goal, dtype=float)
        out.append(
            float(
                plan_trajectory(
                    here,
                    z,
                    z,
                    g,
                    z,
                    z,
                    np.array(limits["max_velocity"]),
                    np.array(limits["max_acceleration"]),
                    np.array(limits["max_jerk"]),
                ).duration
            )
        )
        here = g
    return out


def _one_pass(
    s: Stack,
    goals: Sequence[Sequence[float]],
    durations: Sequence[float],
    t0_s: float,
) -> tuple[float, float]:
    """Send the excitation goals in turn from simulation time ``t0_s``.

    Each goal goes after the previous one's planned end (+ :data:`SETTLE_S`). Returns the pass's
    (start, end) times [s].
    """
    key = s.keys.reference("wam", CONTROLLER)
    now = t0_s
    for goal, duration in zip(goals, durations):
        s.publish(key, JointTarget(position=tuple(float(v) for v in goal)))
        time.sleep(0.05)
        ticks = int(round((duration + SETTLE_S) * 1000))
        s.step(ticks)
        now += ticks / 1000
    return t0_s, now


def _phase_error(status: dict[str, np.ndarray], t0: float, t1: float) -> float:
    t = status["t"]
    window = (t >= t0) & (t <= t1)
    if not window.any():
        return float("nan")
    errors = np.column_stack([status[f"error_{j}"] for j in WAM_JOINTS])[window]
    return float(np.abs(errors).max())


def _base_goal_errors(
    truth: Sequence[Any], goal: Sequence[float], t_from_s: float
) -> dict[str, float]:
    """Ground-truth errors of the base at the end, goal (x, y, θ) in the world frame [m, rad]."""
    rows = pose_rows([m for m in truth if m.stamp_ns * 1e-9 >= t_from_s])
    if not len(rows):
        return {"position_error_m": float("nan"), "heading_error_rad": float("nan")}
    x, y, th = rows[-1, 1:4]
    dth = wrap_angle(float(th - goal[2]))
    return {
        "position_error_m": float(math.hypot(x - goal[0], y - goal[1])),
        "heading_error_rad": float(abs(dth)),
        "base_drift_before_goal_m": float(math.hypot(rows[0, 1], rows[0, 2])),
    }


def _run_once(
    mass_kg: float,
    com_in_tool_m: Sequence[float],
    *,
    known: bool,
    time_scale: float,
    log_dir: Path | None,
    ident_timeout_s: float,
    world: str = "wam",
    base_goal: Sequence[float] = BASE_GOAL,
    base_s: float = BASE_S,
) -> dict[str, Any]:
    from mobman.msgs import ActivityEvent, BaseGoal, BasePose

    mobile = world == "twil_wam"
    sim_args = [
        "--payload-kg",
        repr(float(mass_kg)),
        "--payload-com",
        *(repr(float(v)) for v in com_in_tool_m),
    ]
    hosts = [wam_host(CONTROLLER, args=("--status-every", "1", "--no-preload"))]
    claims = claims_for(CONTROLLER, WAM_JOINTS)
    ident_args = ["--estimator", "payload", "--robot", "wam", "--decimation", "100"]
    if mobile:
        # the identifier reads the chassis's 6-DOF motion (mobman.models.floating_base)
        sim_args += ["--set", "lockstep_deadline_s=10.0", "--set", "publish_base_state=true"]
        ident_args += ["--base-state", "twil"]
        hosts.append(
            twil_host(
                BASE_CONTROLLER,
                args=("--status-every", "50", "--robot-description", "twil_wam.urdf"),
            )
        )
        claims.update(claims_for(BASE_CONTROLLER, TWIL_WHEELS))
    stack = Stack(world, hosts, claims, log_dir=log_dir, sim_args=sim_args)
    limits = _limits(time_scale)
    start, goals = _poses(world)
    durations = _durations(goals, start, limits)
    payload_params = {
        "payload_mass_kg": float(mass_kg),
        "payload_com_in_tool_m": [float(v) for v in com_in_tool_m],
    }
    with stack as s:
        targets = [f"{CONTROLLER}@{HOST}"] + ([f"{BASE_CONTROLLER}@twil_ctrl"] if mobile else [])
        s.start_service("ident", "services.ident", ident_args)
        s.wait_alive("ident")
        if not known:  # the estimate reaches the controllers only through the gated path
            s.start_adapter("adapt", "wam", targets, ADAPT_CONFIG)
            s.wait_alive("adapt")
        estimates = s.collect(s.keys.estimate("wam"), ParameterEstimate)
        activity = s.collect(s.keys.activity("adapt"), ActivityEvent)
        states = s.joint_states("wam")
        status = s.collect(s.keys.status("wam", CONTROLLER), ControllerStatus)
        truth = s.collect(s.keys.ground_truth("twil"), BasePose) if mobile else None
        time.sleep(0.3)
        s.set_initial_state(
            dict(zip(WAM_JOINTS, start)), **({"base_pose": (0.0, 0.0, 0.0)} if mobile else {})
        )
        params: dict[str, Any] = dict(limits)
        if mobile:  # the base's motion disturbs the arm's fixed-base model: stiffer gains
            params.update(
                kp=list(ARM_MOBILE_KP),
                kd=list(ARM_MOBILE_KD),
                feedback_inertia_floor_kgm2=list(ARM_FEEDBACK_INERTIA_FLOOR_KGM2),
            )
        if known:
            params.update(payload_params)
            if mobile:
                s.set_parameters("twil_ctrl", BASE_CONTROLLER, payload_params)
        s.set_parameters(HOST, CONTROLLER, params)
        s.step(1)
        t_excite_s = 0.001
        events: list[Any] = []
        if mobile and not known:
            # hold START until the gate pushed a first model (the feedback inertia floor holds
            # the unknown payload there): excited with the payload unknown from the start, the
            # 4 kg estimate was good (3.99 kg, 3 mm) until a swing tipped the base, then jumped
            # to 2.4 kg / 21 cm and the pushed model threw the arm about (5.3 rad, 4.3 m of drift)
            for _ in range(int(HOLD_MAX_S / 0.5)):
                events = list(activity.messages())
                if {e.details.get("controller") for e in events if e.kind == "adapt"} >= set(
                    targets
                ):
                    break
                s.step(500)
                t_excite_s += 0.5
                time.sleep(0.2)
        excite = _one_pass(s, goals, durations, t_excite_s)
        # the identifier and the gate read at their own pace: wait until the gate opened (the
        # push's activity events from every target) or the identifier has the whole pass
        last_tick = int(round(excite[1] * 1000)) - 1
        deadline = time.monotonic() + ident_timeout_s
        while time.monotonic() < deadline:
            events = list(activity.messages())
            got = estimates.messages()
            pushed_to = {e.details.get("controller") for e in events if e.kind == "adapt"}
            caught_up = bool(got) and got[-1].tick >= last_tick - 100
            if not known and len(pushed_to) == len(targets) and (caught_up or not mobile):
                break
            if known and got and got[-1].tick >= last_tick - 100:
                break
            time.sleep(0.1)
        time.sleep(0.3)
        if mobile and not known:
            # identify, then use: the gate's last push is the excitation's estimate; the measured
            # pass and the base's drive run on it
            time.sleep(1.0)
            s.processes["adapt"].stop()
        events = list(activity.messages())
        pushes = [e for e in events if e.kind == "adapt"]
        failed = [e for e in events if e.kind == "adapt_failed"]
        pushed: dict[str, Any] | None = None
        if pushes:
            d = pushes[-1].details
            pushed = {
                "payload_mass_kg": float(d["payload_mass_kg"]),
                "payload_com_in_tool_m": [float(d[f"payload_com_{a}_in_tool_m"]) for a in "xyz"],
            }
        # back to the start pose under the pushed model, unmeasured: the first pass may have left
        # the wrist far off (its tiny inertia gives the unknown payload's torques little resistance)
        s.publish(s.keys.reference("wam", CONTROLLER), JointTarget(position=start))
        time.sleep(0.05)
        recover_s = RECOVER_S * max(1.0, 0.5 / time_scale)
        s.step(int(round(recover_s * 1000)))
        measure = _one_pass(s, goals, durations, excite[1] + recover_s)
        base: dict[str, float] = {}
        if mobile:
            # the arm folds to CARRY (COM well behind the axle), then holds it while the base drives
            carry_s = _durations((CARRY,), start, limits)[0] + SETTLE_S
            s.publish(s.keys.reference("wam", CONTROLLER), JointTarget(position=CARRY))
            time.sleep(0.05)
            s.step(int(round(carry_s * 1000)))
            goal_t0 = measure[1] + carry_s
            s.publish(
                s.keys.reference("twil", BASE_CONTROLLER),
                BaseGoal(
                    x_m=float(base_goal[0]),
                    y_m=float(base_goal[1]),
                    theta_rad=float(base_goal[2]),
                    frame="odom",
                ),
            )
            time.sleep(0.05)
            s.step(int(round(base_s * 1000)))
            time.sleep(0.2)
            base = _base_goal_errors(truth.messages(), base_goal, goal_t0)  # type: ignore[union-attr]
        time.sleep(0.2)
        t, q, _, tau = joint_rows(states.messages(), WAM_JOINTS)
        st = status_table(status.messages())
        got = estimates.messages()
    final = got[-1] if got else None
    return {
        "t": t,
        "q": q,
        "tau": tau,
        "status": st,
        "pushed": pushed,
        "pushes": len(pushes),
        "failed_pushes": len(failed),
        "pushed_to": sorted({e.details.get("controller", "") for e in pushes}),
        "estimates": [(e.stamp_ns * 1e-9, *e.values[:4], e.converged) for e in got],
        "estimate_at_push": pushed,
        "final_estimate": None if final is None else list(final.values[:4]),
        "excite_s": excite,
        "measure_s": measure,
        "error_excite_rad": _phase_error(st, 0.001, excite[1]),
        "error_measure_rad": _phase_error(st, *measure),
        "base": base,
    }


def run(
    mass_kg: float = 2.0,
    com_in_tool_m: Sequence[float] = (0.05, 0.0, 0.0),
    *,
    time_scale: float | None = None,
    log_dir: Path | None = None,
    ident_timeout_s: float = 60.0,
    world: str = "wam",
    base_goal: Sequence[float] = BASE_GOAL,
    base_s: float = BASE_S,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The payload scenario (module docstring); returns (summary, data).

    Args:
        mass_kg: The simulator's payload mass [kg].
        com_in_tool_m: Its centre of mass in the tool frame [m].
        time_scale: The WAM's velocity/acceleration/jerk limits × s, s², s³ for the moves;
            None: :data:`TIME_SCALE` of the world (0.5 on ``wam``, 0.25 on ``twil_wam``).
        log_dir: Where the processes' logs go.
        ident_timeout_s: How long to wait for the identifier to catch up with the pass [s].
        world: ``wam`` (fixed base) or ``twil_wam`` (then the base drives to ``base_goal``).
        base_goal: Goal (x [m], y [m], θ [rad]) of the base in the odometry frame (= the world
            frame at the start) on ``twil_wam``.
        base_s: Simulation time [s] the base is given for its goal.
    """
    if world not in ("wam", "twil_wam"):
        raise ValueError(f"world {world!r}: use wam or twil_wam")
    if time_scale is None:
        time_scale = TIME_SCALE[world]
    com = [float(v) for v in com_in_tool_m]
    unknown = _run_once(
        mass_kg,
        com,
        known=False,
        time_scale=time_scale,
        log_dir=log_dir,
        ident_timeout_s=ident_timeout_s,
        world=world,
        base_goal=base_goal,
        base_s=base_s,
    )
    known = _run_once(
        mass_kg,
        com,
        known=True,
        time_scale=time_scale,
        log_dir=log_dir,
        ident_timeout_s=ident_timeout_s,
        world=world,
        base_goal=base_goal,
        base_s=base_s,
    )
    pushed = unknown["pushed"]
    est = unknown["estimate_at_push"] or {}
    m_hat = est.get("payload_mass_kg", float("nan"))
    c_hat = est.get("payload_com_in_tool_m", [float("nan")] * 3)
    err = unknown["error_measure_rad"]
    err_known = known["error_measure_rad"]
    summary = {
        "scenario": "payload",
        "payload_mass_true_kg": float(mass_kg),
        "payload_com_true_in_tool_m": com,
        "payload_mass_estimate_kg": float(m_hat),
        "payload_com_estimate_in_tool_m": [float(v) for v in c_hat],
        "payload_mass_error_relative": float(abs(m_hat - mass_kg) / mass_kg)
        if mass_kg > 0
        else float("nan"),
        "payload_com_error_m": float(np.linalg.norm(np.subtract(c_hat, com))),
        "pushed": pushed is not None,
        "estimates_published": len(unknown["estimates"]),
        "arm_tracking_error_rad": err,
        "arm_tracking_error_known_rad": err_known,
        "arm_tracking_error_ratio_identified_over_known": float(err / err_known)
        if err_known > 0
        else float("nan"),
        "arm_tracking_error_unknown_rad": unknown["error_excite_rad"],
        "position_error_m": unknown["base"].get("position_error_m"),
        "heading_error_rad": unknown["base"].get("heading_error_rad"),
        "position_error_known_m": known["base"].get("position_error_m"),
        "heading_error_known_rad": known["base"].get("heading_error_rad"),
        "base_drift_before_goal_m": unknown["base"].get("base_drift_before_goal_m"),
        "world": world,
        "base_goal": list(base_goal) if world == "twil_wam" else None,
        "pushes": unknown["pushes"],
        "failed_pushes": unknown["failed_pushes"],
        "pushed_to": unknown["pushed_to"],
        "time_scale": float(time_scale),
        "duration_per_pass_s": float(unknown["measure_s"][1] - unknown["measure_s"][0]),
    }
    return summary, {"unknown": unknown, "known": known}


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """The payload estimate against time, and the tracking error of both runs."""
    files: list[Path] = []
    est = np.array([row[:5] for row in data["unknown"]["estimates"]], dtype=float).reshape(-1, 5)
    if len(est):
        files.append(
            line_plot(
                directory / "payload_estimate.png",
                est[:, 0],
                {"mass [kg]": est[:, 1]},
                xlabel="t [s]",
                ylabel="m [kg]",
                title="payload: identified mass",
            )
        )
        files.append(
            line_plot(
                directory / "payload_com_estimate.png",
                est[:, 0],
                {f"c_{a} [m]": est[:, 2 + i] for i, a in enumerate("xyz")},
                xlabel="t [s]",
                ylabel="COM in tool frame [m]",
                title="payload: identified centre of mass",
            )
        )
    series = {}
    for name in ("unknown", "known"):
        st = data[name]["status"]
        if len(st["t"]):
            series[f"{name} run"] = (st["t"], st["error_norm"])
    if series:
        t_ref = next(iter(series.values()))[0]
        files.append(
            line_plot(
                directory / "payload_tracking_error.png",
                t_ref,
                {k: np.interp(t_ref, t, v) for k, (t, v) in series.items()},
                xlabel="t [s]",
                ylabel="|q_r − q| [rad]",
                title="payload: tracking error (identified payload pushed after the first pass)",
            )
        )
    return files


__all__ = ["run", "plot", "EXCITATION", "CONTROLLER", "BASE_CONTROLLER", "BASE_GOAL"]
