"""Backstepping everywhere (issue 18): a seeded set of random goals, each from (0, 0, 0).

The acceptance goals of thesis §5.5 (:data:`mobman.scenarios.suite.BACKSTEPPING_GOALS`) are a
sample. This scenario draws ``count`` goals (x [m], y [m], θ [rad], odom frame = world frame at
the start) with ``numpy.random.default_rng(seed)`` (:data:`DEFAULT_SEED`) and drives to each one
in a fresh lockstep stack (:func:`mobman.scenarios.backstepping.run`, deterministic), so every goal
starts from rest at the origin and no odometry drift carries over from one goal to the next.

The set always contains, before the uniform draws (:func:`generate_goals`):

* ``near``: a few centimetres away (2–5 cm, any bearing) with a heading change of 90–180°
  (either sign) — the non-smooth transform's singular region (ψ undefined at e = 0);
* ``behind``: 0.5–3 m away at a bearing beyond ±135° (the base must turn round or reverse);
* ``beside``: 0.5–3 m away at a bearing of 60–120° to either side (a pure sideways offset, the
  direction the nonholonomic base cannot move in);
* ``random``: the rest, uniform in the disc of radius :data:`RADIUS_M` (uniform in area), any
  heading in (−π, π].

Each run ends ``settle_s`` after the controller's own ``goal_reached`` flag (on its odometry) has
risen and held (``until="settled"``), or at the time bound of :func:`time_bound_s`; the error is
then measured in the simulator's ground truth (``<robot>/ground_truth``), never the odometry.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mobman.models.differential_drive import wrap_angle

#: The documented seed of the set (``mobman scenario backstepping-set --seed``): issue 18.
DEFAULT_SEED = 18
#: Goals in the set.
DEFAULT_COUNT = 20
#: Goals lie within this distance of the start [m].
RADIUS_M = 3.0
#: Acceptance: every goal ends within these in ground truth.
POSITION_TOLERANCE_M = 0.02
HEADING_TOLERANCE_RAD = math.radians(2.0)
#: Kinds of goals, in the order :func:`generate_goals` lays them out.
KINDS = ("near", "behind", "beside", "random")


@dataclass(frozen=True)
class SetGoal:
    """One goal of the set.

    Attributes:
        index: Position in the set.
        kind: One of :data:`KINDS`.
        x_m, y_m: Goal position in the start (odom/world) frame [m].
        theta_rad: Goal heading in (−π, π] [rad].
    """

    index: int
    kind: str
    x_m: float
    y_m: float
    theta_rad: float

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], θ [rad])."""
        return (self.x_m, self.y_m, self.theta_rad)

    @property
    def distance_m(self) -> float:
        """Distance from the start [m]."""
        return math.hypot(self.x_m, self.y_m)

    @property
    def bearing_rad(self) -> float:
        """Bearing of the goal position seen from the start pose, in (−π, π] [rad] (0: ahead)."""
        return math.atan2(self.y_m, self.x_m)


def generate_goals(
    seed: int = DEFAULT_SEED,
    count: int = DEFAULT_COUNT,
    *,
    near: int = 3,
    behind: int = 3,
    beside: int = 3,
    radius_m: float = RADIUS_M,
) -> list[SetGoal]:
    """The seeded goal set (module docstring): ``near``, ``behind``, ``beside`` goals, then uniform ones.

    Args:
        seed: Seed of ``numpy.random.default_rng``; the same seed gives the same set.
        count: Goals in all (>= near + behind + beside).
        near: Goals 2–5 cm away with a heading change of 90–180°.
        behind: Goals 0.5 m–``radius_m`` away at |bearing| ≥ 135°.
        beside: Goals 0.5 m–``radius_m`` away at |bearing| in 60–120°.
        radius_m: Largest distance from the start [m] (> 0.5).

    Returns:
        ``count`` goals, ``index`` 0…count−1.

    Raises:
        ValueError: ``count`` smaller than the structured goals, or ``radius_m`` ≤ 0.5.
    """
    if count < near + behind + beside or min(near, behind, beside) < 0:
        raise ValueError(
            f"count {count} must be >= near + behind + beside = {near + behind + beside}"
        )
    if not radius_m > 0.5:
        raise ValueError(f"radius_m must be > 0.5, got {radius_m}")
    rng = np.random.default_rng(seed)

    def sign() -> float:
        return 1.0 if rng.uniform() < 0.5 else -1.0

    raw: list[tuple[str, float, float, float]] = []
    for _ in range(near):
        d, b = rng.uniform(0.02, 0.05), rng.uniform(-math.pi, math.pi)
        raw.append(("near", d, b, sign() * rng.uniform(math.pi / 2, math.pi)))
    for _ in range(behind):
        d, b = rng.uniform(0.5, radius_m), sign() * rng.uniform(3 * math.pi / 4, math.pi)
        raw.append(("behind", d, b, rng.uniform(-math.pi, math.pi)))
    for _ in range(beside):
        d, b = rng.uniform(0.5, radius_m), sign() * rng.uniform(math.pi / 3, 2 * math.pi / 3)
        raw.append(("beside", d, b, rng.uniform(-math.pi, math.pi)))
    for _ in range(count - len(raw)):
        d, b = radius_m * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
        raw.append(("random", d, b, rng.uniform(-math.pi, math.pi)))
    return [
        SetGoal(i, kind, d * math.cos(b), d * math.sin(b), wrap_angle(th))
        for i, (kind, d, b, th) in enumerate(raw)
    ]


def classify(goal: SetGoal) -> set[str]:
    """Every geometric class a goal falls in, whatever kind it was drawn as.

    ``near_large_heading``: 2–5 cm away with |Δθ| ≥ 90°; ``behind``: |bearing| ≥ 135° and farther
    than 0.5 m; ``beside``: |bearing| within 60–120° and farther than 0.5 m; ``far``: ≥ 2 m.
    """
    out = set()
    d, b = goal.distance_m, abs(goal.bearing_rad)
    if 0.02 <= d <= 0.05 and abs(goal.theta_rad) >= math.pi / 2:
        out.add("near_large_heading")
    if d > 0.5 and b >= 3 * math.pi / 4:
        out.add("behind")
    if d > 0.5 and math.pi / 3 <= b <= 2 * math.pi / 3:
        out.add("beside")
    if d >= 2.0:
        out.add("far")
    return out


def time_bound_s(goal: SetGoal) -> float:
    """Longest simulated time for one goal [s]: 30 s (the thesis acceptance's bound) + 10 s/m.

    The defaults take ≤ 18.5 s to the four acceptance goals (≤ 1.4 m); the law's speed near the
    goal is γ1·e (exponential, 1/γ1 ≈ 6.7 s), so a goal 3 m away is granted 60 s.
    """
    return 30.0 + 10.0 * goal.distance_m


def _subset(goals: Sequence[SetGoal], indices: Sequence[int] | None) -> list[SetGoal]:
    if indices is None:
        return list(goals)
    by_index = {g.index: g for g in goals}
    missing = [i for i in indices if i not in by_index]
    if missing:
        raise ValueError(f"no goals {missing} in a set of {len(goals)}")
    return [by_index[i] for i in indices]


def run(
    *,
    seed: int = DEFAULT_SEED,
    count: int = DEFAULT_COUNT,
    indices: Sequence[int] | None = None,
    settle_s: float = 1.0,
    log_dir: Path | None = None,
    parameters: dict[str, Any] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Drive to every goal of the set (or the ``indices`` among them), each in its own stack.

    Args:
        seed: Seed of the set (:func:`generate_goals`).
        count: Number of goals in the set (:func:`generate_goals`).
        indices: Run only these goals of the set (a subset keeps the seeded values).
        settle_s: Simulated time [s] the run continues after the controller's ``goal_reached``.
        log_dir: Where the processes' logs go (one sub-directory per goal).
        parameters: Controller parameters set before each goal (default: controllers.yaml's).

    Returns:
        (summary, data): the summary has one entry per goal and the worst errors; data holds
        each goal's ground-truth path and commands for :func:`plot`.
    """
    from mobman.scenarios import backstepping

    goals = _subset(generate_goals(seed, count), indices)
    results, paths = [], []
    for g in goals:
        wall = time.monotonic()
        sub = None if log_dir is None else Path(log_dir) / f"goal_{g.index:02d}"
        s, data = backstepping.run(
            g.pose,
            duration_s=time_bound_s(g),
            settle_s=settle_s,
            until="settled",
            log_dir=sub,
            parameters=parameters,
        )
        gt = data["ground_truth"]
        results.append(
            {
                **asdict(g),
                "classes": sorted(classify(g)),
                "distance_m": g.distance_m,
                "position_error_m": s["position_error_m"],
                "heading_error_rad": s["heading_error_rad"],
                "odometry_drift_m": s["odometry_drift_m"],
                # how far the law wanders: a near goal with a large turn is approached from afar
                "max_distance_from_goal_m": float(
                    np.hypot(gt[:, 1] - g.x_m, gt[:, 2] - g.y_m).max()
                ),
                "final_pose_ground_truth": s["final_pose_ground_truth"],
                "settled_time_s": s.get("settled_time_s"),
                "time_s": s["time_s"],
                "run_time_s": s["run_time_s"],
                "time_bound_s": time_bound_s(g),
                "max_abs_effort_nm": s["max_abs_effort_nm"],
                "status_ok": s["status_ok"],
                "wall_s": time.monotonic() - wall,
            }
        )
        results[-1]["ok"] = bool(
            results[-1]["position_error_m"] < POSITION_TOLERANCE_M
            and results[-1]["heading_error_rad"] < HEADING_TOLERANCE_RAD
            and s["status_ok"]
        )
        paths.append(
            {
                "goal": g.pose,
                "kind": g.kind,
                "ground_truth": gt[:, :4],
                "commands": data["commands"],
                "ok": results[-1]["ok"],
            }
        )
    return summarize(seed, count, results), {"goals": paths, "results": results}


def summarize(seed: int, count: int, results: list[dict[str, Any]]) -> dict[str, Any]:
    """The summary of a set: per goal, the worst errors, the failures."""
    pos = [r["position_error_m"] for r in results]
    head = [r["heading_error_rad"] for r in results]
    return {
        "scenario": "backstepping_set",
        "seed": seed,
        "count": count,
        "goals_run": len(results),
        "position_tolerance_m": POSITION_TOLERANCE_M,
        "heading_tolerance_rad": HEADING_TOLERANCE_RAD,
        "max_position_error_m": max(pos) if pos else None,
        "max_heading_error_rad": max(head) if head else None,
        "passed": sum(1 for r in results if r["ok"]),
        "failed_indices": [r["index"] for r in results if not r["ok"]],
        "all_ok": all(r["ok"] for r in results),
        "max_settled_time_s": max(
            (r["settled_time_s"] for r in results if r["settled_time_s"] is not None), default=None
        ),
        "unsettled_indices": [r["index"] for r in results if r["settled_time_s"] is None],
        "goals": results,
    }


def plot(data: dict[str, Any], directory: Path) -> list[Path]:
    """The paths of all goals on one x–y plot (start, goal arrows), and the final errors of each goal."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    colors = {
        "near": "tab:red",
        "behind": "tab:purple",
        "beside": "tab:green",
        "random": "tab:blue",
    }
    fig, (ax, zoom) = plt.subplots(
        1, 2, figsize=(13.0, 6.5), dpi=100, gridspec_kw={"width_ratios": [3, 2]}
    )
    near = [i for i, g in enumerate(data["goals"]) if g["kind"] == "near"]
    for panel, which, arrow_m in ((ax, range(len(data["goals"])), 0.18), (zoom, near, 0.05)):
        for i in which:
            g = data["goals"][i]
            gt, (gx, gy, gth) = g["ground_truth"], g["goal"]
            c = colors.get(g["kind"], "tab:gray")
            panel.plot(gt[:, 1], gt[:, 2], color=c, linewidth=1.0, alpha=0.85)
            panel.annotate(
                "",
                xy=(gx + arrow_m * math.cos(gth), gy + arrow_m * math.sin(gth)),
                xytext=(gx, gy),
                arrowprops={"arrowstyle": "->", "color": "black" if g["ok"] else "red", "lw": 1.2},
            )
            panel.text(
                gx,
                gy,
                f" {data['results'][i]['index']}",
                fontsize=7,
                color="black" if g["ok"] else "red",
            )
        panel.annotate(
            "",
            xy=(2 * arrow_m, 0.0),
            xytext=(0.0, 0.0),
            arrowprops={"arrowstyle": "->", "color": "gray", "lw": 2.0},
        )
        panel.set_aspect("equal", adjustable="datalim")
        panel.grid(True, alpha=0.3)
        panel.set_xlabel("x [m]")
        panel.set_ylabel("y [m]")
    for kind, c in colors.items():
        ax.plot([], [], color=c, label=kind)
    ax.set_title(
        "backstepping set: ground-truth paths from (0, 0, 0) (gray arrow);\nblack arrows: goal poses (red: missed)",
        fontsize=10,
    )
    ax.legend(loc="best", fontsize=8)
    zoom.set_title("the near goals (2–5 cm, 90–180° turn)", fontsize=10)
    fig.tight_layout()
    paths_png = directory / "backstepping_set_paths.png"
    fig.savefig(paths_png)
    plt.close(fig)

    res = data["results"]
    idx = np.arange(len(res))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 5.5), dpi=100, sharex=True)
    pos_cm = [100.0 * r["position_error_m"] for r in res]
    head_deg = [math.degrees(r["heading_error_rad"]) for r in res]
    bar_colors = [colors.get(r["kind"], "tab:gray") for r in res]
    a1.bar(idx, pos_cm, color=bar_colors)
    a1.axhline(100.0 * POSITION_TOLERANCE_M, color="red", linestyle="--", label="2 cm")
    a1.set_ylabel("position error [cm]")
    a1.legend(loc="upper right", fontsize=8)
    a2.bar(idx, head_deg, color=bar_colors)
    a2.axhline(math.degrees(HEADING_TOLERANCE_RAD), color="red", linestyle="--", label="2°")
    a2.set_ylabel("heading error [°]")
    a2.set_xlabel("goal")
    a2.set_xticks(idx, [str(r["index"]) for r in res])
    a2.legend(loc="upper right", fontsize=8)
    a1.set_title("final ground-truth errors per goal")
    for a in (a1, a2):
        a.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    errors_png = directory / "backstepping_set_errors.png"
    fig.savefig(errors_png)
    plt.close(fig)
    return [paths_png, errors_png]


__all__ = [
    "DEFAULT_SEED",
    "DEFAULT_COUNT",
    "RADIUS_M",
    "KINDS",
    "SetGoal",
    "generate_goals",
    "classify",
    "time_bound_s",
    "run",
    "summarize",
    "plot",
]
