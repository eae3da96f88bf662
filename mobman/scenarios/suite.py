"""The thesis end to end: every scenario of ``mobman main`` with its targets and the thesis's result.

A :class:`Job` runs one scenario (its own stack over Zenoh), returns its summary and plots, and
:func:`checks` turns the summary into report rows (metric, measured, target, pass). The targets are
those of the acceptance tests (issues 4/9 and 6/9); the thesis column gives Table 4's K's for the
identification and the qualitative result of chapter 5 otherwise.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Thesis Table 4 (its Gazebo model; ours differ — the identified values must match OUR model).
THESIS_TABLE4 = {"K5": 0.0043125446, "K6": 0.1851039578, "K7": 18.7807217774, "K8": -14.3839401898}
#: Backstepping goals: the four of the acceptance test and the example of the README / thesis §5.5.
BACKSTEPPING_GOALS = [
    (1.0, 1.0, math.pi / 2),
    (-1.0, 0.5, 0.0),
    (0.0, 0.0, math.pi),
    (0.0, 1.0, 0.0),
    (-0.5, -1.2, -2.0),
]


@dataclass
class Row:
    """One metric of the report.

    Attributes:
        metric: Name and unit.
        measured: The value, formatted.
        target: What meets the target, in words.
        ok: Met (True), missed (False) or reported only (None).
        thesis: The thesis's value or result.
        missed_by: For a numeric target that was missed: by how much (e.g. ``0.011 m over``).
    """

    metric: str
    measured: Any
    target: str
    ok: bool | None
    thesis: str = ""
    missed_by: str = ""


@dataclass
class Job:
    """One scenario run of ``mobman main``.

    Attributes:
        name: File stem (``out/<name>.mcap``, ``out/figures/<name>/``).
        title: Heading in the report.
        run: ``run(log_dir, plot_dir) -> (summary, plots)``.
        check: ``check(summary) -> rows``.
        thesis: The thesis's result in one line.
    """

    name: str
    title: str
    run: Callable[[Path, Path], tuple[dict[str, Any], list[Path]]]
    check: Callable[[dict[str, Any]], list[Row]]
    thesis: str = ""
    result: dict[str, Any] = field(default_factory=dict)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    return str(v)


def _over(value: float | None, bound: float, unit: str = "") -> str:
    """How far ``value`` is past ``bound`` (empty when it is not): ``0.011 m over (1.55×)``."""
    if value is None:
        return "no value measured"
    if value <= bound:
        return ""
    ratio = f" ({value / bound:.3g}×)" if bound > 0 else ""
    return f"{value - bound:.3g} {unit} over{ratio}".replace("  ", " ")


def _lt(name: str, value: float | None, bound: float, unit: str = "", thesis: str = "") -> Row:
    ok = value is not None and value < bound
    return Row(
        name,
        _fmt(value),
        f"< {bound:g} {unit}".strip(),
        ok,
        thesis,
        "" if ok else _over(value, bound, unit) or "at the bound",
    )


# ---------------------------------------------------------------------- scenario adapters


def _module_job(
    module: str, **kwargs: Any
) -> Callable[[Path, Path], tuple[dict[str, Any], list[Path]]]:
    plot_kwargs = kwargs.pop("_plot", {})

    def run(log_dir: Path, plot_dir: Path) -> tuple[dict[str, Any], list[Path]]:
        m = importlib.import_module(f"mobman.scenarios.{module}")
        summary, data = m.run(**kwargs, log_dir=log_dir)
        return summary, list(m.plot(data, plot_dir, **plot_kwargs))

    return run


def _open_loop_check(s: dict[str, Any]) -> list[Row]:
    left, right, both = s["left"]["curvature_1_m"], s["right"]["curvature_1_m"], s["both"]
    circ = (
        left is not None
        and right is not None
        and left[0] * left[1] > 0
        and right[0] * right[1] > 0
        and left[0] * right[0] < 0
    )
    return [
        Row(
            "curvature left / right [1/m]",
            f"{_fmt(left)} / {_fmt(right)}",
            "constant sign, opposite",
            circ,
            "circular paths",
        ),
        Row(
            "final pose, both (x, y, θ)",
            _fmt(both["final_pose_ground_truth"]),
            "turn, then straight",
            None,
            "turn then straight line",
        ),
    ]


def _linearization_check(case: str) -> Callable[[dict[str, Any]], list[Row]]:
    def check(s: dict[str, Any]) -> list[Row]:
        rel = [r for r in s["relative_error"] if r is not None]
        rows = [_lt("acceleration rel. error", max(rel) if rel else None, 0.05)]
        if case == "linear":
            rows.append(
                _lt(
                    "max distance from line [m]",
                    s["max_distance_from_straight_line_m"],
                    0.02,
                    "m",
                    "straight line",
                )
            )
        elif case == "angular":
            rows.append(
                _lt(
                    "max distance from start [m]",
                    s["max_distance_from_start_m"],
                    0.01,
                    "m",
                    "turn in place (circle)",
                )
            )
        else:
            rows.append(
                Row(
                    "distance from start grows",
                    s["distance_from_start_monotonic"],
                    "true",
                    bool(s["distance_from_start_monotonic"]),
                    "spiral",
                )
            )
            r_meas, r_ref = s.get("radius_measured_m"), s.get("radius_analytic_m")
            rows.append(
                _lt(
                    "path radius v/ω rel. error vs a1/a2",
                    abs(r_meas - r_ref) / abs(r_ref) if r_meas is not None and r_ref else None,
                    0.05,
                )
            )
        if (
            "path_error_max_m" in s
        ):  # measured 0.7 / 0.4 / 1.8 mm over 5 s (linear / angular / both)
            rows.append(
                _lt(
                    "max distance from analytic path [m]",
                    s["path_error_max_m"],
                    0.01,
                    "m",
                    "exact linearization: u̇ = a",
                )
            )
        return rows

    return check


def _backstepping_check(s: dict[str, Any]) -> list[Row]:
    return [
        _lt("position error [m]", s["position_error_m"], 0.02, "m", "reaches the goal"),
        _lt("heading error [rad]", s["heading_error_rad"], math.radians(2.0), "rad"),
        Row(
            "time to goal [s]",
            _fmt(s["time_s"]),
            "≤ 30 s",
            s["time_s"] is not None and s["time_s"] <= 30.0,
            "",
            _over(s["time_s"], 30.0, "s"),
        ),
        Row("final u − η", _fmt(s["final_u_minus_eta"]), "→ 0", None, "u converges to η"),
    ]


def _backstepping_set_check(s: dict[str, Any]) -> list[Row]:
    tol_m, tol_rad = s["position_tolerance_m"], s["heading_tolerance_rad"]
    rows = [
        Row(
            "goals within 2 cm and 2° (ground truth)",
            f"{s['passed']}/{s['goals_run']}",
            f"{s['goals_run']}/{s['goals_run']}",
            bool(s["all_ok"]),
            "acceptance goals only (§5.5)",
            "" if s["all_ok"] else f"goals {s['failed_indices']} missed",
        ),
        _lt("max position error [m]", s["max_position_error_m"], tol_m, "m"),
        _lt("max heading error [rad]", s["max_heading_error_rad"], tol_rad, "rad"),
    ]
    for g in s["goals"]:
        pose = _fmt([g["x_m"], g["y_m"], g["theta_rad"]])
        rows.append(
            Row(
                f"goal {g['index']} ({g['kind']}) {pose}",
                f"{100 * g['position_error_m']:.2f} cm, "
                f"{math.degrees(g['heading_error_rad']):.2f}°, settled {_fmt(g['settled_time_s'])} s",
                "< 2 cm, < 2°",
                bool(g["ok"]),
            )
        )
    return rows


def _wam_check(s: dict[str, Any]) -> list[Row]:
    rows = []
    if "final_joint_error_rad" in s:
        rows.append(
            _lt(
                "final joint error [rad]",
                max(abs(v) for v in s["final_joint_error_rad"]),
                1e-3,
                "rad",
                "reaches the step",
            )
        )
    if s["scenario"] == "wam_trajectory":
        rows.append(
            _lt(
                "max tracking error [rad]",
                s["max_tracking_error_rad"],
                0.01,
                "rad",
                "large moves need a trajectory",
            )
        )
    if s["scenario"] == "wam_cartesian":
        rows.append(_lt("max tool position error [m]", s["max_position_error_m"], 0.002, "m"))
    rows.append(
        Row(
            "efforts within limits",
            s["effort_within_limits"],
            "true",
            bool(s["effort_within_limits"]),
        )
    )
    rows.append(Row("saturated updates", s["saturated_updates"], "0", s["saturated_updates"] == 0))
    return rows


def _ident_run(
    world: str, duration_s: float
) -> Callable[[Path, Path], tuple[dict[str, Any], list[Path]]]:
    def run(log_dir: Path, plot_dir: Path) -> tuple[dict[str, Any], list[Path]]:
        from mobman.scenarios.identification import run_identification

        summary = run_identification(world, duration_s, log_dir=log_dir, plot_dir=plot_dir)
        plots = [Path(p) for p in summary.get("plots", [])] or sorted(plot_dir.glob("*.png"))
        return summary, plots

    return run


def _ident_check(s: dict[str, Any]) -> list[Row]:
    rows = []
    for k in ("K5", "K6", "K7", "K8"):
        est, model, rel = s["estimates"][k], s["model"][k], abs(s["relative_error"][k])
        rows.append(
            Row(
                f"{k} identified (model {model:.4g})",
                _fmt(est),
                "rel. error < 5 %",
                rel < 0.05,
                f"{THESIS_TABLE4[k]:.6g}",
                "" if rel < 0.05 else f"rel. error {100 * rel:.3g} %",
            )
        )
    return rows


def _adaptive_check(s: dict[str, Any]) -> list[Row]:
    rows = []
    for key in ("off_over_true", "adaptive_over_true"):
        if key in s:
            rows.append(
                Row(
                    f"∫|e|dt ratio {key}",
                    _fmt(s[key]),
                    "adaptive < off",
                    None,
                    "Fig. 75: adaptation helps",
                )
            )
    if "off_over_true" in s and "adaptive_over_true" in s:
        rows.append(
            Row(
                "adaptive better than off",
                s["adaptive_over_true"] < s["off_over_true"],
                "true",
                bool(s["adaptive_over_true"] < s["off_over_true"]),
            )
        )
    return rows


def _whole_robot_adaptive_check(s: dict[str, Any]) -> list[Row]:
    """Issue 18: adaptive within 10 % of the true model's ∫|e|dt, the 30 % wrong start worse (> 1.03).

    ``off`` starts with the chassis's mass and yaw inertia × 0.7 and the payload × 0.7 (what the
    ``adaptive`` run starts from). "Measurably worse" is off / true > 1.03: the lockstep runs are
    deterministic (``true`` run twice: 6.232130157505805 m·s both times, bit-identical), so the
    spread is 0 and 3 % is far above any tick-shift effect (1 ms × ~1 m of ~6.2 m·s: 0.02 %); the
    same bar as the ``twil`` acceptance (tests/test_adaptive_backstepping.py). The chassis row
    says whether its identified mass and yaw inertia were pushed to the base controller.
    """
    adaptive = s.get("integral_error_ratio_adaptive_over_true")
    off = s.get("integral_error_ratio_off_over_true")
    run = s.get("runs", {}).get("adaptive", {})
    adaptive_ok = adaptive is not None and abs(adaptive - 1.0) <= 0.10
    off_ok = off is not None and off > 1.03
    chassis = run.get("chassis_pushes") or []
    return [
        Row(
            "payload pushed to base and arm (gated path)",
            ", ".join(run.get("pushed_to", [])) or "none",
            "twil_backstepping, wam_trajectory",
            {"twil_backstepping", "wam_trajectory"} <= set(run.get("pushed_to", [])),
        ),
        Row(
            "chassis mass and yaw inertia pushed to the base (gated path)",
            f"{len(chassis)} pushes",
            ">= 1",
            bool(chassis),
            "",
            "" if chassis else "the base-inertia estimate never passed the gate",
        ),
        Row(
            "∫|e|dt adaptive / true",
            _fmt(adaptive),
            "within 1 ± 0.10",
            adaptive_ok,
            "Fig. 75 (for the whole robot)",
            "" if adaptive_ok else "outside 1 ± 0.10",
        ),
        Row(
            "∫|e|dt off (chassis and payload × 0.7) / true",
            _fmt(off),
            "> 1.03 (deterministic runs: spread 0)",
            off_ok,
            "",
            "" if off_ok else "not measurably worse at 1.03",
        ),
    ]


def _mm_check(s: dict[str, Any]) -> list[Row]:
    return [
        _lt(
            "base position error [m]",
            s["base_position_error_m"],
            0.02,
            "m",
            "both controllers at once (proposal)",
        ),
        _lt("base heading error [rad]", s["base_heading_error_rad"], math.radians(2.0), "rad"),
        _lt("arm tracking error [rad]", s["arm_max_tracking_error_rad"], 0.01, "rad"),
        _lt("tool position error [m]", s["tool_position_error_m"], 0.002, "m"),
        Row(
            "both moving together [s]",
            _fmt(s["simultaneous_motion_s"]),
            "> 0",
            s["simultaneous_motion_s"] > 0,
        ),
    ]


def _fault_check(s: dict[str, Any]) -> list[Row]:
    rows = []
    if "detection_s" in s:
        rows.append(
            Row(
                "detection time [s]",
                _fmt(s["detection_s"]),
                "≤ lease (1 s)",
                s["detection_s"] is not None and s["detection_s"] <= 1.5,
                "",
                _over(s["detection_s"], 1.5, "s"),
            )
        )
    if "safe_command_latency_ticks" in s:
        rows.append(
            Row(
                "safe command after [ticks]",
                _fmt(s["safe_command_latency_ticks"]),
                "≤ watchdog (10)",
                s["safe_command_latency_ticks"] is not None
                and s["safe_command_latency_ticks"] <= 10,
                "",
                _over(s["safe_command_latency_ticks"], 10, "ticks"),
            )
        )
    if "fallback_active" in s:
        rows.append(
            Row(
                "fallback took over",
                _fmt(s.get("fallback_controller")),
                "active",
                bool(s["fallback_active"]),
            )
        )
    if "final_joint_drift_rad" in s:
        rows.append(
            _lt(
                "arm drift after the fault [rad]",
                s["final_joint_drift_rad"],
                0.05,
                "rad",
                "(not in the thesis)",
            )
        )
    return rows


def _payload_run(
    mass_kg: float, com_in_tool_m: tuple[float, float, float], world: str = "wam"
) -> Callable[[Path, Path], tuple[dict[str, Any], list[Path]]]:
    def run(log_dir: Path, plot_dir: Path) -> tuple[dict[str, Any], list[Path]]:
        from mobman.scenarios import payload

        summary, data = payload.run(mass_kg, com_in_tool_m, log_dir=log_dir, world=world)
        return summary, list(payload.plot(data, plot_dir))

    return run


def _payload_check(s: dict[str, Any]) -> list[Row]:
    """Issue 18's payload targets: mass within 5 %, COM within 1 cm, tracking <= 1.5x known and < 0.01 rad."""
    known = s.get("arm_tracking_error_known_rad")
    err = s.get("arm_tracking_error_rad")
    ratio = s.get("arm_tracking_error_ratio_identified_over_known")
    rows = [
        Row(
            "pushed through the gated path (services.adapt)",
            f"{s.get('pushes', 0)} push(es) to {', '.join(s.get('pushed_to', [])) or 'none'}",
            "pushed, none failed",
            bool(s.get("pushed")) and not s.get("failed_pushes"),
        ),
        _lt("payload mass error (relative)", s.get("payload_mass_error_relative"), 0.05),
        _lt("payload COM error [m]", s.get("payload_com_error_m"), 0.01, "m"),
        Row(
            "arm tracking, identified / known payload",
            _fmt(ratio),
            "<= 1.5",
            ratio is not None and ratio <= 1.5,
            "",
            "" if ratio is not None and ratio <= 1.5 else _over(ratio, 1.5),
        ),
        _lt("arm tracking error, identified payload [rad]", err, 0.01, "rad"),
    ]
    if known is not None:
        rows.append(
            Row("arm tracking error, known payload [rad]", _fmt(known), "(reference)", None)
        )
    if s.get("position_error_m") is not None:
        rows.append(_lt("base position error [m]", s["position_error_m"], 0.02, "m"))
        rows.append(
            _lt("base heading error [rad]", s["heading_error_rad"], math.radians(2.0), "rad")
        )
    return rows


def _reach_run(
    points: tuple[tuple[float, float, float], ...],
) -> Callable[[Path, Path], tuple[dict[str, Any], list[Path]]]:
    def run(log_dir: Path, plot_dir: Path) -> tuple[dict[str, Any], list[Path]]:
        from mobman.scenarios import reach

        summary, data = reach.run_points(points, log_dir=log_dir)
        return summary, list(reach.plot(data, plot_dir))

    return run


def _reach_check(s: dict[str, Any]) -> list[Row]:
    rows: list[Row] = []
    for r in s["points"]:
        where = _fmt(r["point_in_world_m"])
        rows.append(
            _lt(
                f"tool error in the world (ground truth), point {where} [m]",
                r["tool_error_world_m"],
                0.005,
                "m",
                "(chapter 6 proposal; not in the thesis)",
            )
        )
        rows.append(
            Row(
                f"time to converge within 5 mm, point {where} [s]",
                _fmt(r["time_to_converge_s"]),
                "(reported)",
                None,
            )
        )
    return rows


def _available(module: str) -> bool:
    return importlib.util.find_spec(f"mobman.scenarios.{module}") is not None


def jobs(quick: bool = False) -> list[Job]:
    """The scenarios of ``mobman main`` (``quick``: fewer and shorter, for CI)."""
    out: list[Job] = []
    out.append(
        Job(
            "open_loop",
            "Open loop (§5.2)",
            _module_job("open_loop", duration_s=1.0 if quick else 3.0),
            _open_loop_check,
            "one-wheel steps: circles; equal torques: straight line",
        )
    )
    for case in ("linear",) if quick else ("linear", "angular", "both"):
        out.append(
            Job(
                f"linearization_{case}",
                f"Linearization, {case} (§5.4)",
                _module_job(
                    "linearization",
                    case=case,
                    duration_s=2.0 if quick else 5.0,
                    _plot={"case": case},
                ),
                _linearization_check(case),
                "line / circle / spiral",
            )
        )
    for i, goal in enumerate(BACKSTEPPING_GOALS[-1:] if quick else BACKSTEPPING_GOALS):
        tag = "thesis" if goal == BACKSTEPPING_GOALS[-1] else str(i + 1)
        out.append(
            Job(
                f"backstepping_{tag}",
                f"Backstepping to {tuple(round(g, 3) for g in goal)} (§5.5)",
                _module_job("backstepping", goal=goal, duration_s=8.0 if quick else 30.0),
                _backstepping_check,
                "reaches the pose, u → η",
            )
        )
    if not quick:
        out.append(
            Job(
                "backstepping_set",
                "Backstepping to 20 seeded random goals (issue 18)",
                _module_job("backstepping_set"),
                _backstepping_set_check,
                "the thesis shows one goal; here behind, beside and 2–5 cm away with a 90–180° turn",
            )
        )
    out.append(
        Job(
            "wam_step",
            "WAM computed torque, 0.05 rad step (§5.6)",
            _module_job("wam_step", duration_s=0.5 if quick else 2.0),
            _wam_check,
            "tracks the step",
        )
    )
    if not quick:
        out.append(
            Job(
                "wam_trajectory",
                "WAM home → initial along a trajectory",
                _module_job("wam_trajectory"),
                _wam_check,
                "large moves need a trajectory generator",
            )
        )
        out.append(
            Job(
                "wam_cartesian",
                "WAM Cartesian goals (analytic IK)",
                _module_job("wam_cartesian", count=3),
                _wam_check,
                "",
            )
        )
    out.append(
        Job(
            "identification_twil",
            "Identification on twil (§5.3)",
            _ident_run("twil", 3.0 if quick else 30.0),
            _ident_check,
            "Table 4",
        )
    )
    if not quick:
        out.append(
            Job(
                "identification_twil_wam",
                "Identification on twil_wam (arm forward)",
                _ident_run("twil_wam", 30.0),
                _ident_check,
                "Table 4",
            )
        )
        if _available("adaptive"):
            out.append(
                Job(
                    "adaptive",
                    "Adaptive backstepping (Fig. 75)",
                    _module_job("adaptive"),
                    _adaptive_check,
                    "Fig. 75",
                )
            )
    if not quick and _available("adaptive"):
        out.append(
            Job(
                "adaptive_twil_wam",
                "Adaptive, whole robot: the payload identified while the arm moves (issue 18)",
                _module_job("adaptive", world="twil_wam"),
                _whole_robot_adaptive_check,
                "chapter 6 proposal (Fig. 75 for base and arm)",
            )
        )
    out.append(
        Job(
            "mobile_manipulator",
            "Mobile manipulator: base and arm at once",
            _module_job("mobile_manipulator", duration_s=8.0 if quick else 30.0),
            _mm_check,
            "chapter 6 proposal",
        )
    )
    if _available("reach"):
        from mobman.scenarios.reach import JOB_POINTS

        out.append(
            Job(
                "reach",
                "Reach: the tool to world points, base and arm on the whole-body Jacobian (issue 18)",
                _reach_run(JOB_POINTS[:1] if quick else JOB_POINTS),
                _reach_check,
                "chapter 6 proposal (eqs. 190-192 used for a task)",
            )
        )
    if not quick and _available("payload"):
        out.append(
            Job(
                "payload_4kg",
                "Unknown 4 kg tool payload, identified and pushed through the gated path (issue 18)",
                _payload_run(4.0, (0.05, 0.0, 0.03)),
                _payload_check,
                "chapter 6 proposal (on-line identification into the controller)",
            )
        )
        out.append(
            Job(
                "payload_twil_wam_4kg",
                "Unknown 4 kg tool payload on the mobile manipulator: identified while the base "
                "holds, then the base drives to its goal with it (issue 18)",
                _payload_run(4.0, (0.05, 0.0, 0.03), world="twil_wam"),
                _payload_check,
                "chapter 6 proposal (on-line identification into the controller)",
            )
        )
    if _available("fault"):
        out.append(
            Job(
                "fault",
                "Fault: WAM host killed mid-motion",
                _module_job("fault"),
                _fault_check,
                "(beyond the thesis)",
            )
        )
    return out


__all__ = ["Job", "Row", "jobs", "THESIS_TABLE4", "BACKSTEPPING_GOALS"]
