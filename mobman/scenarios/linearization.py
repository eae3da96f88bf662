"""Thesis §5.4: the feedback-linearized base (195) driven by constant accelerations u̇ = a.

Cases (a = 0.075 by default, as in the thesis): ``linear`` a = (0.075 m/s², 0): a straight line;
``angular`` a = (0, 0.075 rad/s²): a turn in place; ``both`` a = (0.075, 0.075): both grow at
once. The ``twil_linearizing`` controller runs in the Twil host; the acceleration reference is
sent once, at tick 1, and held. Measured: the slopes of v(t) and ω(t) from the simulator's ground
truth (least squares over t ≥ 0.5 s) against the commanded a, the largest distance from the
straight line through the start along the initial heading, the largest distance from the start,
and the path radius v/ω.

The analytic path: the commanded accelerations integrated from the measured state at the tick the
reference takes effect (u̇ = a, then the unicycle kinematics: :func:`mobman.models.unicycle.commanded_path`),
the path an exact linearization gives. The measured ground truth is compared with it sample by
sample (``path_error_max_m``, ``path_error_final_m``, ``heading_error_max_rad``) and in its
geometry: ``radius_analytic_m`` = a1/a2 (signed, 0 for the turn in place, null for the straight line)
against ``radius_measured_m`` (signed, least squares of v = R·ω over t ≥ 0.5 s, the radius v/ω of the
measured path), ``curvature_analytic_1_m`` = a2/a1 (null for the turn in place) against
``curvature_measured_1_m`` (least squares of ω = κ·v).

With an exact linearization and u(0) = 0, v = a1·t and ω = a2·t, so the curvature ω/v = a2/a1 is
constant: ``both`` moves on a circle of radius a1/a2 (1 m) whose distance from the start grows
over the 5 s of the experiment; the thesis calls its path a spiral.

Figures (``plot``): x(t), y(t) (thesis Figs. 59, 61, 63) and x–y (Figs. 60, 62, 64), each with the
analytic path dashed; u(t) with the analytic v, ω; the wheel torques.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from mobman.models.unicycle import (
    UnicyclePath,
    commanded_path,
    constant_acceleration_curvature_1_m,
    constant_acceleration_radius_m,
)
from mobman.msgs import BaseAcceleration, BasePose, JointEffortCommand
from mobman.scenarios.harness import (
    TWIL_WHEELS,
    Stack,
    claims_for,
    command_rows,
    pose_rows,
    twil_host,
)
from mobman.scenarios.plotting import line_plot

CONTROLLER = "twil_linearizing"
CASES: dict[str, tuple[float, float]] = {
    "linear": (1.0, 0.0),
    "angular": (0.0, 1.0),
    "both": (1.0, 1.0),
}
#: Thesis figure numbers per case: (x(t) and y(t), x–y).
FIGURES: dict[str, tuple[int, int]] = {"linear": (59, 60), "angular": (61, 62), "both": (63, 64)}
#: When the reference takes effect [s]: it is published after tick 0 and the command of tick 1
#: (t = 1 ms) is the first to use it.
COMMAND_START_S = 0.001


def run(
    case: str = "linear",
    *,
    acceleration: float = 0.075,
    duration_s: float = 5.0,
    log_dir: Path | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Run one case; returns (summary, data).

    Args:
        case: ``linear``, ``angular`` or ``both``.
        acceleration: Magnitude of the commanded accelerations [m/s², rad/s²].
        duration_s: Simulated time [s].
        log_dir: Where the processes' logs go.
    """
    if case not in CASES:
        raise ValueError(f"case must be one of {', '.join(CASES)}, got {case!r}")
    a1, a2 = (acceleration * c for c in CASES[case])
    stack = Stack(
        "twil", [twil_host(CONTROLLER)], claims_for(CONTROLLER, TWIL_WHEELS), log_dir=log_dir
    )
    with stack as s:
        truth = s.collect(s.keys.ground_truth("twil"), BasePose)
        commands = s.collect(s.keys.effort_command("twil", CONTROLLER), JointEffortCommand)
        s.step(1)
        s.publish(
            s.keys.reference("twil", CONTROLLER),
            BaseAcceleration(v_dot_m_s2=a1, omega_dot_rad_s2=a2),
        )
        time.sleep(0.05)
        s.step(int(round(duration_s * 1000)))
        time.sleep(0.1)
        gt = pose_rows(truth.messages())
        cmd = command_rows(commands.messages(), TWIL_WHEELS)
    data = {
        "ground_truth": gt,
        "commands": cmd,
        "commanded_acceleration": np.array([a1, a2]),
        "command_start_s": np.array(COMMAND_START_S),
    }
    return summarize(case, a1, a2, gt, cmd), data


def analytic_path(
    gt: np.ndarray, a1: float, a2: float, t0_s: float = COMMAND_START_S
) -> UnicyclePath:
    """The path of the commanded accelerations (eq. 195 exact: u̇ = a) at the ground truth's times.

    Args:
        gt: Ground truth rows (t [s], x [m], y [m], θ [rad], v [m/s], ω [rad/s]).
        a1: Commanded v̇ [m/s²].
        a2: Commanded ω̇ [rad/s²].
        t0_s: When the command takes effect [s]; the initial state is the ground truth's there.
    """
    t = gt[:, 0]
    i = int(np.clip(np.searchsorted(t, t0_s), 0, len(t) - 1))
    _, x0, y0, th0, v0, w0 = gt[i]
    return commanded_path(
        t, a1, a2, t0_s=float(t[i]), x0_m=x0, y0_m=y0, theta0_rad=th0, v0_m_s=v0, omega0_rad_s=w0
    )


def summarize(
    case: str, a1: float, a2: float, gt: np.ndarray, cmd: np.ndarray, t0_s: float = COMMAND_START_S
) -> dict[str, Any]:
    """The summary of one case from the ground truth rows and the command rows (keys: module docstring)."""
    t, x, y, th, v, w = gt.T
    fit = t >= 0.5
    v_slope = float(np.polyfit(t[fit], v[fit], 1)[0])
    w_slope = float(np.polyfit(t[fit], w[fit], 1)[0])
    x0, y0, th0 = x[0], y[0], th[0]
    line_distance = np.abs(-(x - x0) * np.sin(th0) + (y - y0) * np.cos(th0))
    distance = np.hypot(x - x0, y - y0)
    moving = (np.abs(v) > 1e-3) & (np.abs(w) > 1e-3)
    radius = v[moving] / w[moving] if np.any(moving) else np.array([])

    ref = analytic_path(gt, a1, a2, t0_s)
    path_error = np.hypot(x - ref.x_m, y - ref.y_m)
    heading_error = np.abs(np.angle(np.exp(1j * (th - ref.theta_rad))))
    vf, wf = v[fit], w[fit]
    radius_fit_m = (
        float(np.dot(vf, wf) / np.dot(wf, wf)) if a2 != 0 and np.dot(wf, wf) > 0 else None
    )
    curvature_fit_1_m = (
        float(np.dot(vf, wf) / np.dot(vf, vf)) if a1 != 0 and np.dot(vf, vf) > 0 else None
    )

    def rel(measured: float, commanded: float) -> float | None:
        return None if commanded == 0 else abs(measured - commanded) / abs(commanded)

    return {
        "scenario": "linearization",
        "case": case,
        "commanded_acceleration": [a1, a2],
        "measured_acceleration": [v_slope, w_slope],
        "relative_error": [rel(v_slope, a1), rel(w_slope, a2)],
        "duration_s": float(t[-1] - t[0]),
        "final_pose_ground_truth": [float(x[-1]), float(y[-1]), float(th[-1])],
        "max_distance_from_straight_line_m": float(line_distance.max()),
        "max_distance_from_start_m": float(distance.max()),
        "distance_from_start_monotonic": bool(np.all(np.diff(distance[t >= 0.1]) >= -1e-6)),
        "path_radius_m": [float(radius.min()), float(radius.max())] if radius.size else None,
        "analytic_path_start_s": float(ref.t_s[np.searchsorted(t, t0_s).clip(0, len(t) - 1)]),
        "path_error_max_m": float(path_error.max()),
        "path_error_final_m": float(path_error[-1]),
        "heading_error_max_rad": float(heading_error.max()),
        "final_pose_analytic": [float(ref.x_m[-1]), float(ref.y_m[-1]), float(ref.theta_rad[-1])],
        "radius_analytic_m": constant_acceleration_radius_m(a1, a2),
        "radius_measured_m": radius_fit_m,
        "curvature_analytic_1_m": constant_acceleration_curvature_1_m(a1, a2),
        "curvature_measured_1_m": curvature_fit_1_m,
        "max_abs_effort_nm": [float(np.abs(cmd[:, 1]).max()), float(np.abs(cmd[:, 2]).max())],
        "ticks": int(len(t)),
    }


def plot(data: dict[str, np.ndarray], directory: Path, case: str = "") -> list[Path]:
    """The thesis's Figs. 59–64 for one case, with the analytic path of the commanded accelerations.

    Writes ``<tag>_x_y.png`` (x(t), y(t): Figs. 59, 61, 63), ``<tag>_xy.png`` (x–y: Figs. 60, 62,
    64), ``<tag>_u.png`` (v(t), ω(t)) and ``<tag>_torques.png`` (wheel torques), ``<tag>`` =
    ``linearization_<case>``. The analytic curves (dashed) need ``commanded_acceleration`` in
    ``data`` (what :func:`run` returns); without it only the measured curves are drawn.

    Args:
        data: ``ground_truth`` rows (t [s], x [m], y [m], θ [rad], v [m/s], ω [rad/s]),
            ``commands`` rows (t [s], τ right, τ left [N·m]), ``commanded_acceleration``
            (a1 [m/s²], a2 [rad/s²]) and ``command_start_s`` [s].
        directory: Where the PNGs go.
        case: ``linear``, ``angular`` or ``both`` (names the files and the figure numbers).
    """
    gt, cmd = data["ground_truth"], data["commands"]
    t, x, y, th, v, w = gt.T
    tag = f"linearization_{case}" if case else "linearization"
    fig_t, fig_xy = (f" (thesis Fig. {n})" for n in FIGURES[case]) if case in FIGURES else ("", "")
    what = {
        "linear": "a = (0.075 m/s², 0)",
        "angular": "a = (0, 0.075 rad/s²)",
        "both": "a = (0.075 m/s², 0.075 rad/s²)",
    }.get(case, "")
    ref = None
    if "commanded_acceleration" in data:
        a1, a2 = (float(a) for a in np.asarray(data["commanded_acceleration"]))
        what = f"a = ({a1:g} m/s², {a2:g} rad/s²)"
        ref = analytic_path(gt, a1, a2, float(data.get("command_start_s", COMMAND_START_S)))
    dashed = {
        "x analytic": "k--",
        "y analytic": "k:",
        "analytic path": "k--",
        "v analytic [m/s]": "k--",
        "ω analytic [rad/s]": "k:",
    }
    xy: dict[str, np.ndarray] = {"measured (ground truth)": y}
    xt: dict[str, np.ndarray] = {"x measured": x, "y measured": y}
    ut: dict[str, np.ndarray] = {"v measured [m/s]": v, "ω measured [rad/s]": w}
    xs: dict[str, np.ndarray] = {}
    error = ""
    if ref is not None:
        xy["analytic path"], xs["analytic path"] = ref.y_m, ref.x_m
        xt["x analytic"], xt["y analytic"] = ref.x_m, ref.y_m
        ut["v analytic [m/s]"], ut["ω analytic [rad/s]"] = ref.v_m_s, ref.omega_rad_s
        error = (
            f"; largest distance {1000 * float(np.hypot(x - ref.x_m, y - ref.y_m).max()):.2g} mm"
        )
    # x–y: equal axes unless one extent is tiny beside the other (the straight line, whose
    # lateral drift would vanish); an axis spanning under a centimetre is drawn in millimetres
    extent_x_m = max(float(np.ptp(x)), float(np.ptp(ref.x_m)) if ref is not None else 0.0)
    extent_y_m = max(float(np.ptp(y)), float(np.ptp(ref.y_m)) if ref is not None else 0.0)
    equal = (
        min(extent_x_m, extent_y_m) > 0.1 * max(extent_x_m, extent_y_m)
        or max(extent_x_m, extent_y_m) < 0.01
    )
    if equal:
        scale_x = scale_y = 1000.0 if max(extent_x_m, extent_y_m) < 0.01 else 1.0
    else:
        scale_x, scale_y = (1000.0 if e < 0.01 else 1.0 for e in (extent_x_m, extent_y_m))
    unit_x, unit_y = ("mm" if sc == 1000.0 else "m" for sc in (scale_x, scale_y))
    xy = {k: scale_y * val for k, val in xy.items()}
    xs = {k: scale_x * val for k, val in xs.items()}
    not_to_scale = "" if equal else " (axes not to scale)"
    return [
        line_plot(
            directory / f"{tag}_xy.png",
            scale_x * x,
            xy,
            xlabel=f"x [{unit_x}]",
            ylabel=f"y [{unit_y}]{not_to_scale}",
            equal_axes=equal,
            xs=xs,
            styles=dashed,
            min_span=1.0 if "mm" in (unit_x, unit_y) else 0.05,
            markers={"start": (scale_x * float(x[0]), scale_y * float(y[0]))},
            title=f"linearized base: x–y{fig_xy}\n{what}; dashed: analytic (u̇ = a){error}",
        ),
        line_plot(
            directory / f"{tag}_x_y.png",
            t,
            xt,
            xlabel="t [s]",
            ylabel="position [m]",
            styles=dashed,
            title=f"linearized base: x(t), y(t){fig_t}\n{what}; dashed: analytic (u̇ = a)",
        ),
        line_plot(
            directory / f"{tag}_u.png",
            t,
            ut,
            xlabel="t [s]",
            ylabel="v [m/s], ω [rad/s]",
            styles=dashed,
            title=f"linearized base: u(t) = (v, ω)\n{what}; dashed: analytic (u̇ = a)",
        ),
        line_plot(
            directory / f"{tag}_torques.png",
            cmd[:, 0],
            {"τ right": cmd[:, 1], "τ left": cmd[:, 2]},
            xlabel="t [s]",
            ylabel="τ [N·m]",
            title=f"linearized base: wheel torques τ = G⁻¹(a + f(u)) (eq. 195)\n{what}",
        ),
    ]


__all__ = [
    "CASES",
    "COMMAND_START_S",
    "CONTROLLER",
    "FIGURES",
    "analytic_path",
    "plot",
    "run",
    "summarize",
]
