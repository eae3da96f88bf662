"""Scenario ``adaptive`` (thesis Fig. 75): backstepping with identified K's pushed on line.

``mobman scenario adaptive [--world twil|twil_wam] [--json FILE] [--plot DIR]``.

The modes run one after the other on one stack (simulator, Twil host, on ``twil_wam`` the WAM
host, excitation source; :func:`run`); between two modes the wheels go back to the excitation
source and the simulator is reset to tick 0 (the host restarts its odometry at the reset pose),
so each mode starts from the same initial state. ``services.ident`` (``--config
config/adapt.yaml``) and ``services.adapt`` are started for the adaptive mode only (it runs last
by default), so nothing can adapt the other modes. One mode, for ``mode`` ``true`` (controller K5...K8 = the model of the URDF),
``off`` (every K times ``k_scale``, default 0.7: 30 % off, the direction measured to degrade the tracking; 1.3 slightly improved it) or ``adaptive`` (starts 30 % off;
``services.ident`` + ``services.adapt`` push the identified K's), all with the same protocol:

1. **identification phase** (``excite_s``, default 4 s): the wheels belong to the excitation source
   (``services.ident.excitation``, controller ``excite``: torques that depend only on the base's
   own states, not on the controller's K's), so in lockstep this phase is identical in every
   mode and every mode starts the goal approach from the same state. ``twil_backstepping`` is
   already active (its commands are not applied: the simulator takes only the owner's); in the
   adaptive mode the identifier runs on these states and the adapt service pushes K's into
   ``twil_backstepping`` as soon as its gate opens (ActivityEvent on ``<prefix>/activity/adapt``).
2. **goal approach** (``horizon_s``, default 10 s): the goal, ``goal`` = (dx, dy, dθ) relative to
   the pose at the switch, is sent to ``twil_backstepping`` (odom frame: odometry pose ⊕ goal) and
   the claim table gives it the wheels at the next tick boundary (``set_claims``). Identification
   and adaptation go on during the approach in the adaptive mode.

Measured on the ground truth of the approach only: ``iae_m_s`` = ∫|e| dt, e = distance of the
axle centre to the goal position (world frame: ground-truth pose at the switch ⊕ goal), over the
fixed horizon (same start, goal and horizon in every mode); final position and heading errors.

On ``twil_wam`` (#18) :func:`run` runs :func:`run_whole_robot` instead: what is identified there
is what stays constant while the arm moves, the payload at the tool, and the controllers get it
through the gated path (the base's scheduled K(q_arm) with the payload, the arm's computed
torque with it); see that function. ``whole_robot=False`` keeps the constant-K variant below.

Constant-K variant on ``twil_wam``: the arm (``wam_trajectory`` on the WAM host, computed torque along jerk-limited
trajectories) starts at the forward ``initial`` pose and moves between ``arm_poses`` every
``arm_period_s`` during the approach, shifting the mass distribution (K5...K8 change with it);
"true" K's are those of the initial pose. The arm runs with the mobile_manipulator scenario's
parameters (:func:`mobman.scenarios.harness.arm_parameters`: half the fixed-base
WAM's speed, kp 400, kd 40); at the fixed-base defaults its reaction made the wheels slip and
every mode ended the 10 s approach 1.35 m from the goal (now 0.28–0.42 m). The identifier's
model is the base's alone: while the arm moves, its reaction torques enter the regression
(measured estimates K6 2.96 and K8 1.44 against 1.40 and 0.89 of the initial pose), the
convergence test never passes, and the gate, correctly, pushes nothing.

:func:`run` runs the three modes and returns their summaries with the ratios
``off_over_true`` and ``adaptive_over_true`` of ∫|e| dt.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mobman.models.differential_drive import wrap_angle
from mobman.models.twil import (
    ARM_INITIAL_Q,
    ARM_JOINTS,
    twil_parameters_from_urdf,
    twil_urdf_name,
)
from mobman.resources import config_file, robots_dir
from mobman.scenarios.harness import (
    TWIL_WHEELS,
    Stack,
    arm_parameters,
    claims_for,
    pose_rows,
    twil_host,
    wam_host,
)

CONTROLLER = "twil_backstepping"
ARM_CONTROLLER = "wam_trajectory"
MODES = ("true", "off", "adaptive")
ROBOTS = robots_dir()
CONFIG = config_file("adapt.yaml")
DEFAULT_GOAL = (1.0, 0.5, math.pi / 2)
ARM_POSES: dict[str, tuple[float, ...]] = {
    "initial": ARM_INITIAL_Q,
    "home": (0.0, -2.0, 0.0, 3.1, 0.0, 0.0, 0.0),
}

__all__ = [
    "run",
    "run_one",
    "plot",
    "true_parameters",
    "compose",
    "iae",
    "MODES",
    "CONTROLLER",
    "DEFAULT_GOAL",
]


def true_parameters(world: str) -> dict[str, float]:
    """Model K5...K8 (controller names k5...k8) of ``world`` (``twil_wam``: arm at the initial pose)."""
    p = twil_parameters_from_urdf(
        ROBOTS / twil_urdf_name(world), list(ARM_INITIAL_Q) if world == "twil_wam" else None
    )
    return {"k5": p.K5, "k6": p.K6, "k7": p.K7, "k8": p.K8}


def compose(pose: Sequence[float], delta: Sequence[float]) -> tuple[float, float, float]:
    """Pose ⊕ delta: ``delta`` = (dx, dy, dθ) in the frame of ``pose`` = (x, y, θ)."""
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    return x + c * delta[0] - s * delta[1], y + s * delta[0] + c * delta[1], th + float(delta[2])


def iae(rows: np.ndarray, goal_xy: Sequence[float], period_s: float) -> float:
    """∫|e| dt [m·s] of ground-truth rows (t, x, y, …): rectangle rule, one row per tick."""
    return float(np.hypot(rows[:, 1] - goal_xy[0], rows[:, 2] - goal_xy[1]).sum() * period_s)


def _stack(world: str, log_dir: Path) -> Stack:
    claims = claims_for("excite", TWIL_WHEELS)
    sim_args = ["--set", "lockstep_deadline_s=10.0"]  # a loaded machine must not cost a tick
    hosts = [twil_host(CONTROLLER, args=("--status-every", "10"))]
    if world == "twil_wam":
        claims.update(claims_for(ARM_CONTROLLER, ARM_JOINTS))
        for j, q in zip(ARM_JOINTS, ARM_INITIAL_Q):
            sim_args += ["--set", f"initial_joint_positions.{j}={q}"]
        hosts.append(wam_host(ARM_CONTROLLER))
    return Stack(world, hosts, claims, log_dir=log_dir, sim_args=sim_args)


def run(
    *,
    world: str = "twil",
    goal: Sequence[float] = DEFAULT_GOAL,
    excite_s: float = 4.0,
    horizon_s: float = 10.0,
    k_scale: float = 0.7,
    modes: Sequence[str] = MODES,
    arm_period_s: float = 3.0,
    ident_forgetting: float = 1.0,
    config: Path = CONFIG,
    log_dir: Path | None = None,
    chunk_ticks: int = 500,
    whole_robot: bool = True,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Every mode of ``modes``, in order, on one stack; returns (summary, data).

    The simulator is reset to tick 0 between modes: same start, goal and horizon. On
    ``twil_wam`` with ``whole_robot`` (the default) this is :func:`run_whole_robot` (the payload
    identified, K(q_arm) scheduled); ``whole_robot=False`` keeps the constant-K identification
    there, which cannot converge while the arm moves (module docstring).

    Raises:
        ValueError: Unknown mode or world.
        RuntimeError: A process did not come up or exited.
    """
    from mobman.msgs import ActivityEvent, BasePose, ParameterEstimate
    from mobman.runtime.launch import bus_args

    for mode in modes:
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: use one of {', '.join(MODES)}")
    if world not in ("twil", "twil_wam"):
        raise ValueError(f"world {world!r}: use twil or twil_wam")
    if world == "twil_wam" and whole_robot:
        return run_whole_robot(
            goal=goal, horizon_s=horizon_s, modes=modes, arm_period_s=arm_period_s, log_dir=log_dir
        )
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="mobman-adaptive-"))
    runs: dict[str, Any] = {}
    data: dict[str, Any] = {}
    t0 = time.monotonic()
    with _stack(world, log_dir) as s:
        keys = s.keys
        collectors = {
            "truth": s.collect(keys.ground_truth("twil"), BasePose),
            "odometry": s.collect(keys.odometry("twil"), BasePose),
            "activity": s.collect(keys.activity("adapt"), ActivityEvent),
            "estimates": s.collect(keys.estimate("twil"), ParameterEstimate),
        }
        watcher = s.bus.liveliness_watcher(keys.alive("**"))
        exc_args = ["--world", world, "--arm-controller", "arm_hold_unclaimed"]
        if world == "twil_wam":
            exc_args += ["--arm", *map(str, ARM_INITIAL_Q)]
        s.processes["excitation"] = s.group.start_module(
            "excitation", "services.ident.excitation", [*exc_args, *bus_args(s.peer_config())]
        )
        s._wait_alive(watcher, "excitation", keys.alive("effort_player/excite"))
        if world == "twil_wam":
            # the arm as in the mobile_manipulator scenario: at the fixed-base WAM's speed its
            # reaction makes the wheels slip, and the base's motion disturbs its model
            s.set_parameters("wam_ctrl", ARM_CONTROLLER, arm_parameters())
        for i, mode in enumerate(modes):
            if i > 0:
                _back_to_start(s, world)
            if mode == "adaptive":
                s.start_service(
                    "ident",
                    "services.ident",
                    [
                        "--robot",
                        "twil",
                        "--urdf",
                        str(ROBOTS / twil_urdf_name(world)),
                        "--decimation",
                        "100",
                        "--config",
                        str(config),
                        "--forgetting",
                        str(ident_forgetting),
                    ],
                )
                s.start_service(
                    "adapt",
                    "services.adapt",
                    ["--controller", f"{CONTROLLER}@twil_ctrl", "--config", str(config)],
                )
                s.wait_alive("ident", "adapt")
            time.sleep(0.5)  # subscriptions propagate to every peer
            for c in collectors.values():
                c.clear()
            runs[mode], data[mode] = _run_mode(
                s,
                collectors,
                mode,
                world=world,
                goal=goal,
                excite_s=excite_s,
                horizon_s=horizon_s,
                k_scale=k_scale,
                arm_period_s=arm_period_s,
                chunk_ticks=chunk_ticks,
            )
    summary: dict[str, Any] = {
        "scenario": "adaptive",
        "world": world,
        "runs": runs,
        "wall_s": time.monotonic() - t0,
    }
    iaes = {m: r["iae_m_s"] for m, r in runs.items()}
    summary["iae_m_s"] = iaes
    if "true" in iaes:
        for m in ("off", "adaptive"):
            if m in iaes:
                summary[f"{m}_over_true"] = iaes[m] / iaes["true"]
                summary[f"integral_error_ratio_{m}_over_true"] = iaes[m] / iaes["true"]
    return summary, data


def run_one(mode: str, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """One mode on a stack of its own; returns (summary, data) of that mode."""
    summary, data = run(modes=(mode,), **kwargs)
    return summary["runs"][mode], data[mode]


def _wait_identifier(s: Stack, name: str, tick: int, timeout_s: float = 120.0) -> bool:
    """Wait until identifier ``name`` has read the joint states up to ``tick``.

    The paused simulator does not wait for the identification service; on a loaded machine the
    service fell thousands of ticks behind, and its estimate came after the approach it was meant
    for. Waiting at each chunk's end makes what the identifier has seen a function of the ticks
    run, not of the machine's load. Returns False (and goes on) if it does not catch up in
    ``timeout_s`` [s].
    """
    from mobman.errors import QueryTimeout
    from mobman.msgs import ControllerStatus, Empty

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            st = s.bus.call(s.bus.key(name, "stats"), Empty(), ControllerStatus, timeout_s=5.0)
            if st.tick >= tick:
                return True
        except QueryTimeout:
            pass
        time.sleep(0.02)
    return False


def _step(s: Stack, ticks: int, chunk: int, counters: dict[str, int], start_tick: int) -> int:
    """Run the paused simulator ``ticks`` ticks from ``start_tick``; returns the next tick.

    A ``step`` reply that does not come (seen about once in 50 steps on a loaded 2-core
    machine) is not fatal: the simulator's ``stats`` tell whether the ticks ran
    (``counters["lost_step_replies"]`` counts those).
    """
    from mobman.errors import QueryTimeout
    from mobman.msgs import Empty, SimControlReply, SimStats, StepRequest

    tick = start_tick
    left = ticks
    while left > 0:
        n = min(chunk, left)
        target = tick + n
        try:
            reply = s.call_sim(
                "step", StepRequest(ticks=n), SimControlReply, timeout_s=max(10.0, 0.02 * n)
            )
            if not reply.ok:
                raise RuntimeError(f"step refused: {reply.message}")
        except QueryTimeout:
            deadline = time.monotonic() + 60.0
            while True:
                try:
                    st = s.call_sim("stats", Empty(), SimStats, timeout_s=2.0)
                    if st.tick >= target and st.paused:
                        break
                except QueryTimeout:
                    pass
                if time.monotonic() > deadline:
                    s.check_alive()
                    raise RuntimeError(f"the simulator did not reach tick {target}") from None
                time.sleep(0.2)
            counters["lost_step_replies"] = counters.get("lost_step_replies", 0) + 1
        tick = target
        left -= n
    return tick


def _back_to_start(s: Stack, world: str) -> None:
    """Wheels back to the excitation source, simulator reset to tick 0 (the host restarts its odometry)."""
    from mobman.msgs import ClaimsReply, Empty, SetClaimsRequest, SimControlReply

    claims = claims_for("excite", TWIL_WHEELS)
    if world == "twil_wam":
        claims.update(claims_for(ARM_CONTROLLER, ARM_JOINTS))
        from mobman.msgs import JointTarget

        s.publish(
            s.keys.reference("wam", ARM_CONTROLLER), JointTarget(position=ARM_POSES["initial"])
        )
    s.call_sim("set_claims", SetClaimsRequest(claims=claims), ClaimsReply)
    reply = s.call_sim("reset", Empty(), SimControlReply)
    if not reply.ok:
        raise RuntimeError(f"simulator reset refused: {reply.message}")


def _run_mode(
    s: Stack,
    collectors: dict[str, Any],
    mode: str,
    *,
    world: str,
    goal: Sequence[float],
    excite_s: float,
    horizon_s: float,
    k_scale: float,
    arm_period_s: float,
    chunk_ticks: int,
) -> tuple[dict[str, Any], dict[str, Any]]:
    from mobman.msgs import (
        BaseGoal,
        ClaimsReply,
        ControllerStatus,
        Empty,
        JointTarget,
        ParameterEstimate,
        SetClaimsRequest,
    )

    keys = s.keys
    wam = world == "twil_wam"
    true_k = true_parameters(world)
    start_k = dict(true_k) if mode == "true" else {k: v * k_scale for k, v in true_k.items()}
    s.set_parameters("twil_ctrl", CONTROLLER, start_k)
    truth, odometry = collectors["truth"], collectors["odometry"]
    excite_ticks = int(round(excite_s * 1000))
    horizon_ticks = int(round(horizon_s * 1000))
    t0 = time.monotonic()
    counters: dict[str, int] = {}
    # 1. identification phase
    tick = _step(s, excite_ticks, chunk_ticks, counters, 0)
    time.sleep(0.1)
    gt_switch = truth.messages()[-1]
    od_switch = odometry.messages()[-1]
    goal_world = compose((gt_switch.x_m, gt_switch.y_m, gt_switch.theta_rad), goal)
    goal_odom = compose((od_switch.x_m, od_switch.y_m, od_switch.theta_rad), goal)
    # 2. goal approach: the goal first, then the wheels
    s.publish(
        keys.reference("twil", CONTROLLER),
        BaseGoal(x_m=goal_odom[0], y_m=goal_odom[1], theta_rad=goal_odom[2], frame="odom"),
    )
    time.sleep(0.1)
    new_claims = claims_for(CONTROLLER, TWIL_WHEELS)
    if wam:
        new_claims.update(claims_for(ARM_CONTROLLER, ARM_JOINTS))
    switch = s.call_sim("set_claims", SetClaimsRequest(claims=new_claims), ClaimsReply)
    done = 0
    arm_names = list(ARM_POSES)
    arm_index = 0
    next_arm_s = 0.0
    while done < horizon_ticks:
        if wam and done * 1e-3 >= next_arm_s:
            arm_index = (arm_index + 1) % len(arm_names)
            s.publish(
                keys.reference("wam", ARM_CONTROLLER),
                JointTarget(position=ARM_POSES[arm_names[arm_index]]),
            )
            time.sleep(0.05)
            next_arm_s += arm_period_s
        n = min(chunk_ticks, horizon_ticks - done)
        tick = _step(s, n, n, counters, tick)
        done += n
    wall_s = time.monotonic() - t0
    s.check_alive()
    time.sleep(0.2)
    final_estimate: ParameterEstimate | None = None
    adapt_stats: dict[str, float] = {}
    if mode == "adaptive":
        from mobman.errors import QueryTimeout

        try:  # reports only: the pushes are counted from the ActivityEvents
            final_estimate = s.bus.call(
                s.bus.key("ident", "estimate"), Empty(), ParameterEstimate, timeout_s=30.0
            )
            st = s.bus.call(s.bus.key("adapt", "stats"), Empty(), ControllerStatus, timeout_s=30.0)
            adapt_stats = dict(zip(st.names, st.values))
        except QueryTimeout as exc:
            adapt_stats = {"unanswered_query": 1.0}
            s.check_alive()
            import logging

            logging.getLogger("mobman.scenarios").warning("adaptive: %s", exc.message)
    events = collectors["activity"].messages()
    gt_all = pose_rows(truth.messages())
    published = collectors["estimates"].messages()
    effective = int(switch.effective_tick)
    period_s = 1e-3
    approach = gt_all[
        (gt_all[:, 0] >= effective * period_s - 1e-9)
        & (gt_all[:, 0] < (effective + horizon_ticks) * period_s - 1e-9)
    ]
    fx, fy, fth = approach[-1, 1:4]
    pushes = [e for e in events if e.kind == "adapt"]
    summary: dict[str, Any] = {
        "mode": mode,
        "world": world,
        "goal_relative": [float(v) for v in goal],
        "goal_world": list(goal_world),
        "switch_tick": effective,
        "switch_pose_ground_truth": [gt_switch.x_m, gt_switch.y_m, gt_switch.theta_rad],
        "excite_s": excite_s,
        "horizon_s": horizon_s,
        "k_true": true_k,
        "k_start": start_k,
        "iae_m_s": iae(approach, goal_world[:2], period_s),
        "approach_ticks": int(len(approach)),
        "final_position_error_m": float(math.hypot(fx - goal_world[0], fy - goal_world[1])),
        "final_heading_error_rad": abs(wrap_angle(float(fth - goal_world[2]))),
        "pushes": [
            {
                "tick": e.tick,
                "via": e.details.get("via", ""),
                "reply": e.details.get("reply", ""),
                **{k: float(e.details[k]) for k in ("k5", "k6", "k7", "k8") if k in e.details},
            }
            for e in pushes
        ],
        "failed_pushes": len([e for e in events if e.kind == "adapt_failed"]),
        "final_estimate": dict(zip(final_estimate.names, final_estimate.values))
        if final_estimate
        else None,
        "final_estimate_converged": final_estimate.converged if final_estimate else None,
        "estimates_published": len(published),
        "adapt_stats": adapt_stats,
        "wall_s": wall_s,
        "lost_step_replies": counters.get("lost_step_replies", 0),
    }
    data = {
        "ground_truth": gt_all,
        "approach": approach,
        "goal_world": goal_world,
        "mode": mode,
        "estimates": [(m.stamp_ns * 1e-9, m.values, m.converged) for m in published],
    }
    return summary, data


# ---------------------------------------------------------------------- whole robot (#18)
#: The hidden payload of the whole-robot modes (``--world twil_wam``): mass [kg], COM in the tool
#: frame [m] (the main job's payload case).
WHOLE_ROBOT_PAYLOAD: tuple[float, tuple[float, float, float]] = (2.0, (0.05, 0.0, 0.03))
#: The arm's speed limits × this during the excitation pass (jerk-limited, as the payload scenario).
EXCITE_TIME_SCALE = 0.3
#: The payload's mass that the ``off`` and ``adaptive`` modes start from, relative to the true one.
PAYLOAD_SCALE = 0.7
#: Gate thresholds of the payload (packaged config file).
PAYLOAD_CONFIG = "adapt_payload.yaml"
#: The chassis's mass and yaw inertia that ``off`` and ``adaptive`` start from, relative to the
#: URDF's (the simulator's).
CHASSIS_SCALE = 0.7
#: Gate thresholds of the chassis (packaged config file).
BASE_CONFIG = "adapt_base.yaml"
#: The base's excitation drive between the arm's excitation and the approach, every mode: a goal
#: (x [m], y [m], θ [rad]) relative to the odometry pose then, given :data:`BASE_EXCITATION_S` [s].
BASE_EXCITATION_GOAL: tuple[float, float, float] = (0.6, -0.3, -math.pi / 3)
BASE_EXCITATION_S = 6.0


def _whole_robot_stack(log_dir: Path, payload: tuple[float, Sequence[float]]) -> Stack:
    from mobman.scenarios.payload import START

    mass, com = payload
    sim_args = [
        "--set",
        "lockstep_deadline_s=10.0",
        "--payload-kg",
        repr(float(mass)),
        "--payload-com",
        *(repr(float(v)) for v in com),
    ]
    for j, q in zip(ARM_JOINTS, START):
        sim_args += ["--set", f"initial_joint_positions.{j}={q}"]
    hosts = [
        twil_host(
            CONTROLLER, args=("--status-every", "10", "--robot-description", "twil_wam.urdf")
        ),
        wam_host(ARM_CONTROLLER),
    ]
    claims = {**claims_for(CONTROLLER, TWIL_WHEELS), **claims_for(ARM_CONTROLLER, ARM_JOINTS)}
    return Stack("twil_wam", hosts, claims, log_dir=log_dir, sim_args=sim_args)


def run_whole_robot(
    *,
    goal: Sequence[float] = DEFAULT_GOAL,
    horizon_s: float = 10.0,
    payload: tuple[float, Sequence[float]] = WHOLE_ROBOT_PAYLOAD,
    payload_scale: float = PAYLOAD_SCALE,
    modes: Sequence[str] = MODES,
    arm_period_s: float = 3.0,
    log_dir: Path | None = None,
    push_timeout_s: float = 120.0,
    excite_time_scale: float = EXCITE_TIME_SCALE,
    chassis_scale: float = CHASSIS_SCALE,
    chassis_scale_true: float = 1.0,
    base_excitation: Sequence[float] = BASE_EXCITATION_GOAL,
    base_excitation_s: float = BASE_EXCITATION_S,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The adaptive loop for the whole robot (``twil_wam``, the arm moving; #18).

    What is identified is what stays constant while the arm moves: the payload at the tool (mass
    and centre of mass, :mod:`mobman.ident.payload`), not K5…K8, which change with the arm's pose.
    The controllers carry it: the base's ``twil_backstepping`` schedules K(q_arm) on the
    whole-body model with the payload at the tool, the arm's ``wam_trajectory`` runs computed
    torque on the arm model with it. The base's own inertial parameters are constant too: the
    chassis's mass and yaw inertia (``chassis_mass_kg``, ``chassis_inertia_kgm2`` of the
    scheduler, :meth:`~mobman.models.whole_body_dynamics.WholeBodyModel.with_chassis`). Modes:
    ``true`` (both controllers know the simulator's payload, the base the URDF's chassis),
    ``off`` (both believe ``payload_scale`` × the payload's mass, the base ``chassis_scale`` ×
    the chassis's mass and yaw inertia: 30 % wrong), ``adaptive`` (start as ``off``;
    ``services.ident --estimator payload`` + ``services.adapt`` with ``adapt_payload.yaml`` push
    the identified payload into both, and ``services.ident --estimator base --name ident_base``
    + ``services.adapt --name adapt_base`` with ``adapt_base.yaml`` the identified chassis
    (:mod:`mobman.ident.base_inertia`) into the base, all through the gated path; the chassis
    is identified only while the base drives: during the base's excitation drive).

    Protocol per mode (simulator reset to tick 0 between modes): 1. the base holds its pose
    (backstepping before a goal) while the arm runs the payload scenario's excitation pass
    (:data:`mobman.scenarios.payload.EXCITATION`); in ``adaptive`` the scenario then waits until
    the gate has pushed to both controllers; 1b. the base drives to :data:`BASE_EXCITATION_GOAL`
    (relative) for :data:`BASE_EXCITATION_S`, the arm still; in ``adaptive`` the scenario then
    waits for the chassis's push (identify, then control, as Fig. 75); 2. the base's goal ``goal`` (relative to the
    odometry pose at the switch) is sent and, for ``horizon_s``, the arm moves between
    :data:`ARM_POSES` every ``arm_period_s``. Measured on ground truth over phase 2: ∫|e| dt.

    Measured before the chassis was added (payload only wrong): ∫|e| dt true 6.232, off 6.075,
    adaptive 6.232 m·s, so a 30 % light payload did not make the base track worse (off / true
    0.975: a 2 kg payload barely moves K(q_arm)). The chassis's mass and yaw inertia × 0.7 alone
    (K7 +17 %, K8 +13 %): ``true`` with that chassis 6.586 m·s, × 1.057; ``true`` run three
    times: 6.232130157505805 m·s each time (lockstep, bit-identical). Both × 0.7 (``off``):
    6.442 m·s, off / true 1.034 (the light payload partly offsets the light chassis).
    ``adaptive``: payload pushed (2.012 kg) to both; the base-inertia estimate (only while the
    base drives, so from the approach on) passes the gate 1.8 s into the approach: pushed
    20.553 kg / 0.5558 kg·m², then 20.547 / 0.5529 (URDF 20.603 / 0.5339); 6.439 m·s, adaptive
    / true 1.033, no better than off (the push comes after the approach's first 1.8 s, and the
    right payload no longer offsets the light chassis). With the gate's std bar at 2 % instead
    of 3 % nothing was pushed (yaw inertia's sqrt(σ²P) 2.1 %): 6.585 m·s, 1.057. With 4 kg the wheels slip under the arm's reaction in
    every mode (odometry 2.2 m from ground truth after 10 s), so the payload is 2 kg. The base ends
    0.13-0.15 m from the goal at 10 s in all modes (the approach is not over). One stack per mode:
    after a simulator reset the base controller held the previous mode's end pose.

    Until #18's last session the approach came right after the arm's excitation (no 1b), so the
    chassis was identified during the approach (the numbers above). With the base's excitation
    drive (1b): ∫|e| dt true 6.503, off 6.823, adaptive 6.524 m·s, off / true 1.049, adaptive /
    true 1.003, so the adaptive run removes 93 % of the excess. The chassis is pushed 4.6 s
    before the approach (20.600 kg / 0.548 kg·m², URDF 20.603 / 0.534), and then again as the
    estimate moves (20.59 / 0.552 at the end).

    Tried and dropped (measured): folding the arm to the payload scenario's ``CARRY`` before the
    drive (6.05 s at time scale 0.3). In ``true`` mode the fold alone yawed the base 0.32 rad, and
    its odometry ended 0.64 m from ground truth (slip). ∫|e| dt rose from 6.23 to 8.79 m·s, and
    the base ended 0.74 m from its goal.
    The payload identifier on the moving base (``--base-state twil``, as the payload scenario's):
    its push, exact (1.99999994 kg, COM 1e-8 m off), came during the arm's excitation instead of
    at its end, and the base-inertia estimate then converged to a chassis of -21.7 kg (every push
    refused by the controller's validation): adaptive / true 1.056, worse than ``off``. With the
    fixed-base payload identifier it stays at 20.55 kg (measured on the same code). Traced
    (without the base's excitation drive): with the payload known from 1.4 s the arm swings as
    planned, and at 21 s its third excitation move spins the holding base (ground truth: |ω| up to
    0.33 rad/s, |v| < 0.05 m/s), its wheels slipping. The base-inertia identifier's first base
    rows (it takes them once its wheel-derived |v| ≥ 0.05 m/s) come from that slip, which the
    planar no-slip regressor cannot explain: the chassis jumped from its prior 0 to -21.4 kg and
    the payload part from 1.99 kg to garbage, and the estimate never recovered. A slip guard on
    the base rows (wheel-derived against the 6-DOF base state's velocity) is left to do; the
    scenario keeps the fixed-base payload identifier.

    Returns:
        (summary, data): the summary has per mode ``iae_m_s`` and the ratios
        ``integral_error_ratio_adaptive_over_true`` and ``integral_error_ratio_off_over_true``.
    """
    from mobman.msgs import (
        ActivityEvent,
        BaseGoal,
        BasePose,
        JointTarget,
        ParameterEstimate,
    )
    from mobman.scenarios import payload as payload_scenario

    mass, com = float(payload[0]), [float(v) for v in payload[1]]
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="mobman-adaptive-wr-"))
    runs: dict[str, Any] = {}
    data: dict[str, Any] = {}
    t0 = time.monotonic()
    limits = payload_scenario._limits(excite_time_scale)
    durations = payload_scenario._durations(
        payload_scenario.EXCITATION, payload_scenario.START, limits
    )
    for mode in modes:
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: use one of {', '.join(MODES)}")
        # one stack per mode: after a simulator reset the base controller would hold the
        # previous mode's end pose (measured: 0.3 m and 1.7 rad off before the approach)
        with _whole_robot_stack(log_dir / mode, (mass, com)) as s:
            keys = s.keys
            truth = s.collect(keys.ground_truth("twil"), BasePose)
            odometry = s.collect(keys.odometry("twil"), BasePose)
            activity = s.collect(keys.activity("adapt"), ActivityEvent)
            estimates = s.collect(keys.estimate("wam"), ParameterEstimate)
            activity_base = s.collect(keys.activity("adapt_base"), ActivityEvent)
            estimates_base = s.collect(keys.estimate("twil"), ParameterEstimate)
            believed = mass if mode == "true" else mass * payload_scale
            carried = {"payload_mass_kg": believed, "payload_com_in_tool_m": com}
            believed_chassis = chassis_scale_true if mode == "true" else chassis_scale
            chassis = _chassis_parameters(believed_chassis)
            s.set_parameters("twil_ctrl", CONTROLLER, {"gain_schedule": True, **carried, **chassis})
            s.set_parameters("wam_ctrl", ARM_CONTROLLER, {**arm_parameters(), **carried})
            s.set_parameters("wam_ctrl", ARM_CONTROLLER, limits)
            if mode == "adaptive":
                s.start_service(
                    "ident",
                    "services.ident",
                    ["--estimator", "payload", "--robot", "wam", "--decimation", "100"],
                )
                s.start_adapter(
                    "adapt",
                    "wam",
                    [f"{CONTROLLER}@twil_ctrl", f"{ARM_CONTROLLER}@wam_ctrl"],
                    PAYLOAD_CONFIG,
                )
                s.start_service(
                    "ident_base",
                    "services.ident",
                    ["--estimator", "base", "--name", "ident_base", "--decimation", "100"],
                )
                s.start_adapter("adapt_base", "twil", [f"{CONTROLLER}@twil_ctrl"], BASE_CONFIG)
                s.wait_alive("ident", "adapt", "ident_base", "adapt_base")
            time.sleep(0.5)
            for c in (truth, odometry, activity, estimates, activity_base, estimates_base):
                c.clear()
            mode_t0 = time.monotonic()
            # 1. the arm's excitation pass, the base holding its pose
            s.step(1)
            excite = _excitation_pass(s, durations)
            events: list[Any] = []
            base_events: list[Any] = []
            if mode == "adaptive":
                deadline = time.monotonic() + push_timeout_s
                while time.monotonic() < deadline:
                    events = list(activity.messages())
                    base_events = list(activity_base.messages())
                    done = {e.details.get("controller") for e in events if e.kind == "adapt"}
                    if {CONTROLLER, ARM_CONTROLLER} <= done:
                        break
                    time.sleep(0.1)
            if base_excitation_s > 0.0:
                # 1b. the base's excitation drive, every mode: the chassis's mass and yaw inertia
                # are identified only while the base drives (identify, then control, Fig. 75)
                od_now = odometry.messages()[-1]
                excite_goal = compose((od_now.x_m, od_now.y_m, od_now.theta_rad), base_excitation)
                s.publish(
                    keys.reference("twil", CONTROLLER),
                    BaseGoal(
                        x_m=excite_goal[0],
                        y_m=excite_goal[1],
                        theta_rad=excite_goal[2],
                        frame="odom",
                    ),
                )
                time.sleep(0.05)
                for _ in range(int(round(base_excitation_s / 0.5))):
                    next_tick = s.step(500)
                    if mode == "adaptive":
                        _wait_identifier(s, "ident_base", next_tick - 2)
                if mode == "adaptive":
                    deadline = time.monotonic() + push_timeout_s
                    while time.monotonic() < deadline:
                        base_events = list(activity_base.messages())
                        if any(e.kind in ("adapt", "adapt_failed") for e in base_events):
                            break
                        time.sleep(0.1)
            time.sleep(0.2)
            gt_switch, od_switch = truth.messages()[-1], odometry.messages()[-1]
            goal_world = compose((gt_switch.x_m, gt_switch.y_m, gt_switch.theta_rad), goal)
            goal_odom = compose((od_switch.x_m, od_switch.y_m, od_switch.theta_rad), goal)
            switch_s = gt_switch.stamp_ns * 1e-9
            # 2. the goal approach, the arm moving
            s.publish(
                keys.reference("twil", CONTROLLER),
                BaseGoal(x_m=goal_odom[0], y_m=goal_odom[1], theta_rad=goal_odom[2], frame="odom"),
            )
            poses = list(ARM_POSES)
            done_s, k = 0.0, 0
            while done_s < horizon_s - 1e-9:
                k = (k + 1) % len(poses)
                s.publish(
                    keys.reference("wam", ARM_CONTROLLER), JointTarget(position=ARM_POSES[poses[k]])
                )
                time.sleep(0.05)
                n = min(arm_period_s, horizon_s - done_s)
                next_tick = s.step(int(round(n * 1000)))
                if mode == "adaptive":
                    _wait_identifier(s, "ident_base", next_tick - 2)
                done_s += n
            time.sleep(0.3)
            events = list(activity.messages())
            base_events = list(activity_base.messages())
            base_pushes = [e for e in base_events if e.kind == "adapt"]
            base_estimates = estimates_base.messages()
            gt = pose_rows(truth.messages())
            od = pose_rows(odometry.messages())
            approach = gt[(gt[:, 0] > switch_s + 1e-9) & (gt[:, 0] <= switch_s + horizon_s + 1e-9)]
            fx, fy, fth = approach[-1, 1:4]
            pushes = [e for e in events if e.kind == "adapt"]
            last = pushes[-1].details if pushes else {}
            runs[mode] = {
                "mode": mode,
                "payload_mass_believed_kg": believed,
                "payload_mass_pushed_kg": float(last["payload_mass_kg"]) if last else None,
                "payload_com_pushed_in_tool_m": [
                    float(last[f"payload_com_{a}_in_tool_m"]) for a in "xyz"
                ]
                if last
                else None,
                "pushes": len(pushes),
                "chassis_believed": chassis,
                "chassis_pushes": [
                    {
                        "estimate_tick": int(e.details.get("estimate_tick", -1)),
                        "switch_tick": int(round(switch_s * 1000)),
                        **{k: float(e.details[k]) for k in chassis if k in e.details},
                    }
                    for e in base_pushes
                ],
                "chassis_final_estimate": dict(
                    zip(base_estimates[-1].names, base_estimates[-1].values)
                )
                if base_estimates
                else None,
                "chassis_estimates": [
                    [e.tick, *e.values[:2], *(math.sqrt(c) for c in e.covariance[:2]), e.converged]
                    for e in base_estimates[::10]
                ],
                "chassis_final_estimate_converged": base_estimates[-1].converged
                if base_estimates
                else None,
                "pushed_to": sorted({e.details.get("controller", "") for e in pushes}),
                "failed_pushes": len([e for e in events if e.kind == "adapt_failed"]),
                "switch_pose_ground_truth": [gt_switch.x_m, gt_switch.y_m, gt_switch.theta_rad],
                "excite_s": list(excite),
                "iae_m_s": iae(approach, goal_world[:2], 1e-3),
                "approach_ticks": int(len(approach)),
                "final_position_error_m": float(math.hypot(fx - goal_world[0], fy - goal_world[1])),
                "final_heading_error_rad": abs(wrap_angle(float(fth - goal_world[2]))),
                "wall_s": time.monotonic() - mode_t0,
                # odometry against ground truth at the end (wheel slip shows here)
                "odometry_error_final_m": float(math.hypot(od[-1, 1] - fx, od[-1, 2] - fy))
                if len(od)
                else None,
            }
            data[mode] = {
                "approach": approach,
                "goal_world": goal_world,
                "ground_truth": gt,
                "mode": mode,
            }

    iaes = {m: r["iae_m_s"] for m, r in runs.items()}
    summary: dict[str, Any] = {
        "scenario": "adaptive",
        "world": "twil_wam",
        "identified": "payload (mass, centre of mass) at the tool; chassis mass and yaw inertia",
        "payload_mass_true_kg": mass,
        "payload_com_true_in_tool_m": com,
        "payload_scale_off": payload_scale,
        "chassis_scale_off": chassis_scale,
        "chassis_true": _chassis_parameters(1.0),
        "runs": runs,
        "iae_m_s": iaes,
        "wall_s": time.monotonic() - t0,
    }
    if "true" in iaes:
        for m in ("off", "adaptive"):
            if m in iaes:
                summary[f"{m}_over_true"] = iaes[m] / iaes["true"]
                summary[f"integral_error_ratio_{m}_over_true"] = iaes[m] / iaes["true"]
    return summary, data


def _excitation_pass(s: Stack, durations: Sequence[float]) -> tuple[float, float]:
    """The payload scenario's excitation pass (whichever signature its ``_one_pass`` has today)."""
    import inspect

    from mobman.scenarios import payload as payload_scenario

    one_pass: Any = payload_scenario._one_pass
    if "goals" in inspect.signature(one_pass).parameters:
        return one_pass(s, payload_scenario.EXCITATION, durations, 0.001)  # type: ignore[no-any-return]
    return one_pass(s, durations, 0.001)  # type: ignore[no-any-return]


def _chassis_parameters(scale: float) -> dict[str, float]:
    """``chassis_mass_kg`` and ``chassis_inertia_kgm2`` at ``scale`` × the URDF's (twil_wam)."""
    from mobman.models.whole_body_dynamics import WholeBodyModel

    urdf = WholeBodyModel(ROBOTS / "twil_wam.urdf")
    return {
        "chassis_mass_kg": scale * urdf.chassis_mass_kg,
        "chassis_inertia_kgm2": scale * urdf.chassis_inertia_kgm2,
    }


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """|e|(t) of every mode and the x–y paths of the approach."""
    from mobman.scenarios.plotting import line_plot

    out: list[Path] = []
    err: dict[str, np.ndarray] = {}
    xs: dict[str, np.ndarray] = {}
    ys: dict[str, np.ndarray] = {}
    t = None
    for mode, d in data.items():
        a, g = d["approach"], d["goal_world"]
        t = a[:, 0] - a[0, 0] if t is None else t
        n = min(len(t), len(a))
        err[mode] = np.hypot(a[:n, 1] - g[0], a[:n, 2] - g[1])
        xs[mode], ys[mode] = a[:, 1], a[:, 2]
    if t is None:
        return out
    n = min(len(v) for v in err.values())
    out.append(
        line_plot(
            directory / "adaptive_error.png",
            t[:n],
            {m: v[:n] for m, v in err.items()},
            xlabel="t [s]",
            ylabel="|e| [m]",
            title="distance to the goal (ground truth)",
        )
    )
    first = next(iter(xs))
    out.append(
        line_plot(
            directory / "adaptive_xy.png",
            xs[first],
            ys,
            xs=xs,
            xlabel="x [m]",
            ylabel="y [m]",
            title="x–y during the approach",
            equal_axes=True,
        )
    )
    return out
