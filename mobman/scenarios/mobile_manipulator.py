"""Scenario ``mobile_manipulator``.

Both controllers at once on the ``twil_wam`` world — the thesis's proposal (chapter 6) of driving
the base and moving the arm simultaneously.

* the base: ``twil_backstepping`` (twil_ctrl) drives from (0, 0, 0) to ``base_goal`` (odom frame),
  with K5...K8 scheduled on the arm's configuration (below), or, with ``gain_schedule=False``,
  the constant K's of the whole body (``twil_wam.urdf``) with the arm at its forward ``initial``
  pose, where it spends most of the run, set through ``set_parameters`` before it starts (the
  bare base's K's (``twil.urdf``), about a third of the mass, left the base 25 cm and 13° off at
  25 s, measured);
* the arm, at the same time: ``wam_trajectory`` (wam_ctrl) moves home → initial along a jerk-limited
  trajectory; then the arm's claims switch at a tick boundary to ``wam_cartesian`` (activate the
  incoming controller on the host, install the new claim table in the simulator, deactivate the
  outgoing one — the transaction the supervisor performs), which takes the tool to a Cartesian
  goal (shoulder frame, reachable by construction) while the base is still driving. Both arm
  controllers run with :func:`~mobman.scenarios.harness.arm_parameters`: half the fixed-base
  WAM's time scale (``ARM_TIME_SCALE``: at full speed the arm's reaction made the wheels slip)
  and stiffer gains (``ARM_KP``, ``ARM_KD``: the base's motion is a disturbance to the arm's
  fixed-base model), both set through ``set_parameters``.

Gain scheduling (issue 18, an extension: thesis chapter 6). With ``gain_schedule`` (the default)
the base controller takes K5…K8 and the coupling H_vω from the whole-body model at the arm's
joint positions (:mod:`mobman.control.linearization`), refreshed every ``schedule_period_s``
(the host gets ``twil_wam.urdf`` as its robot description, as ``mobman up`` gives it on this
world). :func:`compare` runs the scenario with constant and with scheduled K's and reports their
ratios.

Measured: base position/heading errors and time to reach the goal (2 cm, 2°), ∫e dt to the goal
in ground truth, the base's deviation from its designed path (the same controller on the ideal
double integrator u̇ = a its linearization promises, :func:`ideal_base_path`), the arm's largest
tracking error along the trajectory and its joint error at the switch, the tool position and
orientation errors at the end, efforts against the limits, how long both moved together, and how
fast K(q_arm) changes along the arm's motion (:func:`k_hold_errors`: the error of K's held for a
refresh period).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.models.differential_drive import arc_step, u_to_wheel_speeds, wrap_angles
from mobman.msgs import (
    ActivateRequest,
    BaseGoal,
    BasePose,
    CartesianTarget,
    ClaimsReply,
    ControllerStatus,
    DeactivateRequest,
    JointEffortCommand,
    JointTarget,
    LifecycleReply,
    SetClaimsRequest,
)
from mobman.runtime.launch import Machine
from mobman.scenarios.adaptive import true_parameters
from mobman.scenarios.harness import (
    ARM_KD,
    ARM_KP,
    ARM_TIME_SCALE,
    TWIL_WHEELS,
    WAM_JOINTS,
    Stack,
    arm_parameters,
    claims_for,
    command_rows,
    joint_rows,
    pose_rows,
    status_table,
    twil_host,
    wam_host,
)
from mobman.scenarios.plotting import line_plot

BASE = "twil_backstepping"
ARM_TRAJECTORY = "wam_trajectory"
ARM_CARTESIAN = "wam_cartesian"
D7_M = 0.06
#: Default base goal (x [m], y [m], θ [rad]).
BASE_GOAL = (1.0, 1.0, math.pi / 2)
#: Refresh periods [s] whose K hold error the summary reports.
HOLD_PERIODS_S = (0.001, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5)


def cartesian_goal(seed: int = 1234) -> tuple[np.ndarray, np.ndarray]:
    """A reachable tool goal: (joint configuration, 4x4 tool pose in the shoulder frame)."""
    from mobman.scenarios.wam_cartesian import reachable_goals

    return reachable_goals(1, seed)[0]


def run(
    base_goal: tuple[float, float, float] = BASE_GOAL,
    *,
    duration_s: float = 30.0,
    seed: int = 1234,
    arm_time_scale: float = ARM_TIME_SCALE,
    settle_s: float = 0.5,
    tolerance_m: float = 0.02,
    tolerance_rad: float = math.radians(2.0),
    chunk_ticks: int = 500,
    log_dir: Path | None = None,
    on_stack: Any = None,
    placement: str | None = None,
    sim_args: tuple[str, ...] = (),
    hosts_on: Machine | None = None,
    address: str = "127.0.0.1",
    gain_schedule: bool = True,
    schedule_period_s: float | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run both controllers together; returns (summary, data).

    ``gain_schedule``: the base's K's scheduled on the arm (else the constant K's of the
    ``initial`` pose); ``schedule_period_s``: its refresh period (None: the controller's default).

    ``on_stack(stack)`` is called once the stack is up (e.g. to start a recorder beside it);
    ``placement``, ``sim_args``, ``hosts_on`` and ``address`` go to the :class:`Stack` (default
    placement, no extra args, the hosts on this machine, loopback).
    """
    from scipy.spatial.transform import Rotation

    from mobman.control.joint_trajectory import plan_trajectory
    from mobman.scenarios.wam_step import POSES

    q_home, q_initial = np.array(POSES["home"]), np.array(POSES["initial"])
    z = np.zeros(7)
    arm_params = arm_parameters(arm_time_scale)
    planned_s = float(
        plan_trajectory(
            q_home,
            z,
            z,
            q_initial,
            z,
            z,
            *(np.array(arm_params[k]) for k in ("max_velocity", "max_acceleration", "max_jerk")),
        ).duration
    )
    _, goal_pose = cartesian_goal(seed)
    base_k = true_parameters("twil_wam")  # the arm at ``initial``
    quat = Rotation.from_matrix(goal_pose[:3, :3]).as_quat()
    gx, gy, gth = (float(v) for v in base_goal)
    stack = Stack(
        "twil_wam",
        [
            twil_host(BASE, args=("--status-every", "50", "--robot-description", "twil_wam.urdf")),
            wam_host(ARM_TRAJECTORY, args=("--status-every", "5")),
        ],
        {**claims_for(BASE, TWIL_WHEELS), **claims_for(ARM_TRAJECTORY, WAM_JOINTS)},
        log_dir=log_dir,
        sim_args=sim_args,
        hosts_on=hosts_on,
        address=address,
        **({"placement": placement} if placement else {}),
    )
    with stack as s:
        if on_stack is not None:
            on_stack(s)
        s.set_initial_state(
            dict(zip(WAM_JOINTS, (float(v) for v in q_home))), base_pose=(0.0, 0.0, 0.0)
        )
        # constant: the K's of the initial pose, given; scheduled: none given (the schedule takes
        # them all from the model; the host's configuration leaves k5..k8 unset)
        base_params: dict[str, Any] = (
            {"gain_schedule": True} if gain_schedule else {**base_k, "gain_schedule": False}
        )
        if schedule_period_s is not None:
            base_params["schedule_period_s"] = float(schedule_period_s)
        s.set_parameters("twil_ctrl", BASE, base_params)
        for arm_controller in (ARM_TRAJECTORY, ARM_CARTESIAN):
            s.set_parameters("wam_ctrl", arm_controller, arm_params)
        truth = s.collect(s.keys.ground_truth("twil"), BasePose)
        arm = s.joint_states("wam")
        base_cmd = s.collect(s.keys.effort_command("twil", BASE), JointEffortCommand)
        arm_cmd = s.collect(s.keys.effort_command("wam", "*"), JointEffortCommand)
        traj_status = s.collect(s.keys.status("wam", ARM_TRAJECTORY), ControllerStatus)
        cart_status = s.collect(s.keys.status("wam", ARM_CARTESIAN), ControllerStatus)
        base_status = s.collect(s.keys.status("twil", BASE), ControllerStatus)
        collectors = (truth, arm, base_cmd, arm_cmd, traj_status, cart_status, base_status)

        def step(
            ticks: int,
        ) -> None:  # in chunks, draining the collectors (keeps the session's queues short)
            while ticks > 0:
                n = min(chunk_ticks, ticks)
                s.step(n)
                ticks -= n
                for c in collectors:
                    c.messages()

        s.step(1)
        s.publish(
            s.keys.reference("twil", BASE), BaseGoal(x_m=gx, y_m=gy, theta_rad=gth, frame="odom")
        )
        s.publish(
            s.keys.reference("wam", ARM_TRAJECTORY),
            JointTarget(position=tuple(float(v) for v in q_initial)),
        )
        time.sleep(0.05)
        phase1 = int(round((planned_s + settle_s) * 1000))
        step(phase1)
        # switch the arm's claims: activate the incoming controller, commit the claim table, deactivate the outgoing one
        s.call_host("wam_ctrl", "activate", ActivateRequest(name=ARM_CARTESIAN), LifecycleReply)
        claims = s.call_sim(
            "set_claims",
            SetClaimsRequest(
                claims={**claims_for(BASE, TWIL_WHEELS), **claims_for(ARM_CARTESIAN, WAM_JOINTS)}
            ),
            ClaimsReply,
        )
        s.call_host(
            "wam_ctrl", "deactivate", DeactivateRequest(name=ARM_TRAJECTORY), LifecycleReply
        )
        switch_tick = int(claims.effective_tick)
        s.publish(
            s.keys.reference("wam", ARM_CARTESIAN),
            CartesianTarget(
                position_m=tuple(float(v) for v in goal_pose[:3, 3]),
                quaternion_xyzw=tuple(float(v) for v in quat),
            ),
        )
        time.sleep(0.05)
        step(int(round(duration_s * 1000)) - phase1 - 1)
        time.sleep(0.1)
        gt = pose_rows(truth.messages())
        t, q, qd, _ = joint_rows(arm.messages(), WAM_JOINTS)
        data = {
            "ground_truth": gt,
            "t": t,
            "q": q,
            "qd": qd,
            "base_commands": command_rows(base_cmd.messages(), TWIL_WHEELS),
            "arm_commands": command_rows(arm_cmd.messages(), WAM_JOINTS),
            "trajectory_status": status_table(traj_status.messages()),
            "cartesian_status": status_table(cart_status.messages()),
            "base_status": status_table(base_status.messages()),
            "switch_tick": switch_tick,
            "planned_s": planned_s,
            "goal_pose": goal_pose,
            "base_goal": (gx, gy, gth),
            "q_initial": q_initial,
            "base_k": base_k,
            "gain_schedule": gain_schedule,
            "schedule_period_s": schedule_period_s,
        }
    return summarize(data, tolerance_m, tolerance_rad), data


def summarize(
    data: dict[str, Any], tolerance_m: float = 0.02, tolerance_rad: float = math.radians(2.0)
) -> dict[str, Any]:
    """The summary of one run (see the module docstring)."""
    from mobman.models import wam
    from mobman.scenarios.wam_step import effort_limits

    gx, gy, gth = data["base_goal"]
    gt, t, q, qd = data["ground_truth"], data["t"], data["q"], data["qd"]
    err_m = np.hypot(gt[:, 1] - gx, gt[:, 2] - gy)
    err_rad = np.abs(wrap_angles(gt[:, 3] - gth))
    inside = (err_m < tolerance_m) & (err_rad < tolerance_rad)
    reached = None
    if inside[-1]:
        outside = np.nonzero(~inside)[0]
        reached = float(gt[outside[-1] + 1, 0]) if len(outside) else float(gt[0, 0])
    switch_s = data["switch_tick"] * 1e-3
    k_switch = max(int(np.searchsorted(t, switch_s)) - 1, 0)
    ts = data["trajectory_status"]
    errors = (
        np.column_stack([ts[f"error_{j}"] for j in WAM_JOINTS])
        if f"error_{WAM_JOINTS[0]}" in ts
        else np.zeros((0, 7))
    )
    tool = wam.forward_kinematics(q[-1], D7_M)
    goal = data["goal_pose"]
    rot = tool[:3, :3].T @ goal[:3, :3]
    base_moving = np.interp(t, gt[:, 0], np.abs(gt[:, 4])) > 0.01
    arm_moving = np.abs(qd).max(axis=1) > 0.01
    arm_max = (
        np.abs(data["arm_commands"][:, 1:]).max(axis=0)
        if len(data["arm_commands"])
        else np.zeros(7)
    )
    limits = np.asarray(effort_limits())
    statuses = [
        data[k]["ok"]
        for k in ("trajectory_status", "cartesian_status", "base_status")
        if len(data[k].get("ok", ()))
    ]
    dt_gt = float(np.median(np.diff(gt[:, 0]))) if len(gt) > 1 else 1e-3
    ideal = ideal_base_path((gx, gy, gth), gt[:, 0], data.get("base_k", {}))
    deviation_m = np.hypot(gt[:, 1] - ideal[:, 0], gt[:, 2] - ideal[:, 1])
    deviation_rad = np.abs(wrap_angles(gt[:, 3] - ideal[:, 2]))
    period = data.get("schedule_period_s")
    hold = k_hold_errors(q, HOLD_PERIODS_S, data.get("q_initial"))
    return {
        "scenario": "mobile_manipulator",
        "base_goal": [gx, gy, gth],
        "base_controller_k": dict(data.get("base_k", {})),
        "base_gain_schedule": bool(data.get("gain_schedule", False)),
        "base_schedule_period_s": _default_schedule_period_s() if period is None else float(period),
        "base_error_integral_m_s": float(err_m.sum() * dt_gt),
        "base_heading_error_integral_rad_s": float(err_rad.sum() * dt_gt),
        "base_path_deviation_integral_m_s": float(deviation_m.sum() * dt_gt),
        "base_path_deviation_max_m": float(deviation_m.max()) if len(deviation_m) else 0.0,
        "base_heading_deviation_integral_rad_s": float(deviation_rad.sum() * dt_gt),
        "k_hold_error_max_relative": hold["hold"],
        "k_coupling_hold_error_max_relative": hold["coupling_hold"],
        "k_constant_error_max_relative": hold["constant"],
        "k_range": hold["range"],
        "final_pose_ground_truth": [float(v) for v in gt[-1, 1:4]],
        "base_position_error_m": float(err_m[-1]),
        "base_heading_error_rad": float(err_rad[-1]),
        "base_time_s": reached,
        "arm_planned_trajectory_s": data["planned_s"],
        "arm_max_tracking_error_rad": float(np.abs(errors).max()) if len(errors) else 0.0,
        "arm_joint_error_at_switch_rad": float(np.abs(q[k_switch] - data["q_initial"]).max()),
        "arm_switch_s": switch_s,
        "tool_goal_m": [float(v) for v in goal[:3, 3]],
        "tool_position_error_m": float(np.linalg.norm(tool[:3, 3] - goal[:3, 3])),
        "tool_orientation_error_rad": float(
            np.arccos(np.clip((np.trace(rot) - 1.0) / 2.0, -1.0, 1.0))
        ),
        "max_abs_wheel_effort_nm": float(np.abs(data["base_commands"][:, 1:]).max())
        if len(data["base_commands"])
        else 0.0,
        "arm_effort_within_limits": bool(np.all(arm_max <= limits + 1e-9)),
        "simultaneous_motion_s": float(np.count_nonzero(base_moving & arm_moving) * (t[1] - t[0]))
        if len(t) > 1
        else 0.0,
        "status_ok": bool(all(np.all(s) for s in statuses)),
        "duration_s": float(t[-1]) if len(t) else 0.0,
    }


def _default_schedule_period_s() -> float:
    """The base controller's refresh period [s] in ``controllers.yaml`` (else the parameter's default)."""
    from mobman.control.config import load_controllers_config
    from mobman.control.linearization import TwilBaseParams

    params = dict(load_controllers_config().controllers[BASE].params)
    return float(params.get("schedule_period_s", TwilBaseParams().schedule_period_s))


def k_hold_errors(
    q_arm_rad: np.ndarray,
    periods_s: Any = HOLD_PERIODS_S,
    q_constant_rad: Any = None,
    tick_s: float = 1e-3,
) -> dict[str, Any]:
    """How fast K(q_arm) changes along an arm motion: the error of K's held for a refresh period.

    Args:
        q_arm_rad: Arm joint positions (n, 7) [rad], one row per tick of ``tick_s`` [s].
        periods_s: Refresh periods [s] to evaluate.
        q_constant_rad: The frozen pose of the constant K's (7,) [rad] (None: not evaluated).
        tick_s: Time between rows [s].

    Returns:
        ``hold``: {period: max over the run and over K5…K8 of |K(t) − K(t_refresh)| / |K(t)|},
        with t_refresh the last refresh at a multiple of the period; ``coupling_hold``: the same
        for H_vω, relative to max |H_vω| over the run; ``constant``: {K: max |K(t) − K_const| / |K(t)|};
        ``range``: {K: [min, max]} over the run (K5 [m], K6 [1/m], K7 [1/(kg·m)], K8 [1/(kg·m²)],
        H_vω [kg·m]).
    """
    from mobman.models.whole_body_dynamics import WholeBodyModel

    model = WholeBodyModel()
    names = ("K5", "K6", "K7", "K8", "inertia_coupling_kgm")
    values = np.array(
        [[getattr(c, n) for n in names] for c in map(model.base_constants, np.asarray(q_arm_rad))]
    ).reshape(-1, 5)
    out: dict[str, Any] = {"hold": {}, "coupling_hold": {}, "constant": {}, "range": {}}
    if not len(values):
        return out
    index = np.arange(len(values))
    coupling_scale = max(float(np.abs(values[:, 4]).max()), 1e-12)
    for period in periods_s:
        n = max(int(round(float(period) / tick_s)), 1)
        held = values[(index // n) * n]
        out["hold"][str(float(period))] = float(
            (np.abs(held[:, :4] - values[:, :4]) / np.abs(values[:, :4])).max()
        )
        out["coupling_hold"][str(float(period))] = float(
            np.abs(held[:, 4] - values[:, 4]).max() / coupling_scale
        )
    if q_constant_rad is not None:
        c = model.base_constants(q_constant_rad)
        for i, name in enumerate(names[:4]):
            out["constant"][name] = float(
                (np.abs(values[:, i] - getattr(c, name)) / np.abs(values[:, i])).max()
            )
    for i, name in enumerate(names):
        out["range"][name] = [float(values[:, i].min()), float(values[:, i].max())]
    return out


def ideal_base_path(
    base_goal: tuple[float, float, float],
    t_s: np.ndarray,
    base_k: dict[str, float] | None = None,
    tick_s: float = 1e-3,
) -> np.ndarray:
    """The base's designed path.

    The scenario's backstepping controller (its configured parameters) on the ideal base its
    linearization promises, u̇ = a (195), from rest at the origin with the goal from t = 0,
    integrated per tick (unicycle kinematics (91): the exact arc of each tick's (v, ω),
    :func:`~mobman.models.differential_drive.arc_step`).

    Returns:
        (x [m], y [m], θ [rad]) at the times ``t_s`` [s] (nearest tick), shape (len(t_s), 3).
    """
    from mobman.control.backstepping import NonSmoothBacksteppingController
    from mobman.control.config import load_controllers_config
    from mobman.control.interface import JointStateView
    from mobman.control.linearization import model_acceleration
    from mobman.msgs import BaseGoal

    entry = load_controllers_config().controllers[BASE]
    params = {
        **dict(entry.params),
        **dict(base_k or {}),
        "urdf": "twil_wam.urdf",
        "gain_schedule": False,
        "effort_limits": math.inf,
    }
    c = NonSmoothBacksteppingController(BASE)
    c.configure(params)
    r, b = c.radius_m, c.half_track_m
    names = c.joints
    x = y = th = v = w = 0.0
    phi_r = phi_l = 0.0
    n = int(round(float(t_s[-1]) / tick_s)) + 1 if len(t_s) else 0
    path = np.zeros((max(n, 1), 3))
    c.activate(JointStateView.from_arrays(names, (0.0, 0.0)))
    goal = BaseGoal(x_m=base_goal[0], y_m=base_goal[1], theta_rad=base_goal[2], frame="odom")
    for k in range(n):
        path[k] = (x, y, th)
        qd = u_to_wheel_speeds(v, w, r, b)
        state = JointStateView.from_arrays(
            names, (phi_r, phi_l), qd, tick=k, stamp_ns=k * int(tick_s * 1e9)
        )
        result = c.update(k, k * tick_s, tick_s, state, goal if k == 0 else None)
        a1, a2 = model_acceleration(
            v, w, float(result.efforts[0]), float(result.efforts[1]), c.model
        )
        x, y, th = arc_step(x, y, th, v * tick_s, w * tick_s)
        phi_r += qd[0] * tick_s
        phi_l += qd[1] * tick_s
        v += a1 * tick_s
        w += a2 * tick_s
    ticks = np.clip(np.rint(np.asarray(t_s) / tick_s).astype(int), 0, len(path) - 1)
    return path[ticks]


#: Keys of :func:`compare`'s ratios (scheduled over constant K's): the summary key each divides.
RATIO_KEYS = {
    "base_error_integral_scheduled_over_constant": "base_error_integral_m_s",
    "base_path_deviation_integral_scheduled_over_constant": "base_path_deviation_integral_m_s",
    "base_path_deviation_max_scheduled_over_constant": "base_path_deviation_max_m",
    "base_heading_deviation_integral_scheduled_over_constant": "base_heading_deviation_integral_rad_s",
    "base_position_error_scheduled_over_constant": "base_position_error_m",
}


def compare(**kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run the scenario with constant K's, then with scheduled K's, and compare.

    The same arguments otherwise, lockstep. Returns the scheduled run's (summary, data) with the
    constant run's summary under ``constant_k`` and the ratios of :data:`RATIO_KEYS` (< 1:
    scheduling helps).
    """
    log_dir = kwargs.pop("log_dir", None)
    constant, _ = run(
        **kwargs,
        gain_schedule=False,
        log_dir=None if log_dir is None else Path(log_dir) / "constant_k",
    )
    scheduled, data = run(
        **kwargs,
        gain_schedule=True,
        log_dir=None if log_dir is None else Path(log_dir) / "scheduled_k",
    )
    ratios = {
        key: (scheduled[base] / constant[base] if constant[base] > 0 else math.inf)
        for key, base in RATIO_KEYS.items()
    }
    return {**scheduled, **ratios, "constant_k": constant}, data


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """Base x–y path, arm joint positions (switch marked in the title), wheel and arm torques."""
    gt, t, q = data["ground_truth"], data["t"], data["q"]
    d = directory
    switch = data["switch_tick"] * 1e-3
    return [
        line_plot(
            d / "mobile_manipulator_xy.png",
            gt[:, 1],
            {"base": gt[:, 2]},
            xlabel="x [m]",
            ylabel="y [m]",
            title="base x–y (backstepping)",
            equal_axes=True,
        ),
        line_plot(
            d / "mobile_manipulator_arm.png",
            t,
            {j: q[:, i] for i, j in enumerate(WAM_JOINTS)},
            xlabel="t [s]",
            ylabel="q [rad]",
            title=f"arm: trajectory, then Cartesian goal from t = {switch:.2f} s",
        ),
        line_plot(
            d / "mobile_manipulator_torques.png",
            data["base_commands"][:, 0],
            {"τ right": data["base_commands"][:, 1], "τ left": data["base_commands"][:, 2]},
            xlabel="t [s]",
            ylabel="τ [N·m]",
            title="wheel torques",
        ),
    ]


__all__ = [
    "run",
    "compare",
    "summarize",
    "k_hold_errors",
    "ideal_base_path",
    "RATIO_KEYS",
    "HOLD_PERIODS_S",
    "plot",
    "cartesian_goal",
    "arm_parameters",
    "BASE_GOAL",
    "ARM_TIME_SCALE",
    "ARM_KP",
    "ARM_KD",
]
