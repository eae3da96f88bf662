"""Scenario ``identification`` (thesis 5.3, Fig. 49, Table 4, Figs. 50-57) over Zenoh.

Processes, all on one loopback Zenoh network with a prefix of their own:

* ``services.sim`` (lockstep, ``--world twil|twil_wam``), wheels claimed by ``excite``, on
  ``twil_wam`` the arm joints by ``arm_hold`` and the arm started at ``arm_q`` (default the
  thesis's "initial" pose (0, 0.75, 0, 1.5, 0, 0.9, 0), reaching forward);
* ``services.ident.excitation``: the persistently exciting wheel torques of
  :mod:`mobman.ident.excitation` and, on ``twil_wam``, ``gravity_hold`` for the arm;
* ``services.ident``: the RLS identification service, publishing ParameterEstimate.

The scenario records the ``twil`` joint states it sees, the published estimates and the ground
truth; afterwards it runs the same identifier offline over the recorded states (history for the
plots, and a check that it reproduces the service's final estimate), and compares with the
model values of ``mobman model twil [--urdf twil_wam.urdf --arm Q1..Q7]``
(:func:`mobman.models.twil.twil_parameters_from_urdf`).

Summary keys: ``estimates``, ``model``, ``covariance`` (diag sigma^2 P), ``p_diagonal`` (diag P,
the thesis's Table 4 column), ``std``, ``relative_error``, ``sigma_error`` (|error| / std),
``online_offline_max_abs_diff``, ``states_log`` (the recorded states as JSON lines, input of
``mobman ident run``), ``samples``, ``rejected``, ``stats``, ``path`` (extent of the
ground-truth path), ``arm_max_deviation_rad``, ``world``, ``arm_q``, ``duration_s``, ``model_command``.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mobman.ident.estimator import TwilIdentifier, run_offline
from mobman.ident.regressors import PARAM_NAMES
from mobman.models.twil import (
    ARM_INITIAL_Q,
    ARM_JOINTS,
    WHEEL_JOINTS,
    twil_parameters_from_urdf,
    twil_urdf_name,
)
from mobman.resources import robots_dir

ROBOTS = robots_dir()

__all__ = [
    "run_identification",
    "run",
    "plot",
    "table_rows",
    "print_table",
    "plot_history",
    "write_summary",
]


def run_identification(
    world: str = "twil",
    duration_s: float = 30.0,
    *,
    arm_q: Sequence[float] = ARM_INITIAL_Q,
    decimation: int = 100,
    log_dir: Path | None = None,
    plot_dir: Path | None = None,
    history_every: int = 10,
) -> dict[str, Any]:
    """Run the scenario; returns the summary (see the module docstring).

    Raises:
        RuntimeError: A process did not come up or the run did not complete.
    """
    from mobman.bus import Bus
    from mobman.msgs import (
        BasePose,
        ControllerStatus,
        Empty,
        JointState,
        ParameterEstimate,
        SimControlReply,
    )
    from mobman.runtime.launch import bus_args
    from services.sim.harness import SimHarness

    if world not in ("twil", "twil_wam"):
        raise ValueError(f"world {world!r}: use twil or twil_wam")
    ticks = int(round(duration_s * 1000))
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="mobman-ident-"))
    sim_args = ["--max-ticks", str(ticks), "--start-paused", "--set", "lockstep_deadline_s=2.0"]
    for w in WHEEL_JOINTS:
        sim_args += ["--claim", f"{w}/effort=excite"]
    arm = list(arm_q) if world == "twil_wam" else None
    if arm is not None:
        for j, q in zip(ARM_JOINTS, arm):
            sim_args += [
                "--claim",
                f"{j}/effort=arm_hold",
                "--set",
                f"initial_joint_positions.{j}={q}",
            ]
    h = SimHarness(log_dir, world, sim_args)
    try:
        h.start()
        assert h.bus is not None
        bus: Bus = h.bus
        keys = h.keys
        states = bus.subscriber(
            keys.joint_states("twil"), JointState, mode="queue", depth=10 * ticks + 1000
        )
        estimates = bus.subscriber(
            keys.estimate("twil"), ParameterEstimate, mode="queue", depth=ticks + 100
        )
        truth = bus.subscriber(
            keys.ground_truth("twil"), BasePose, mode="queue", depth=2 * ticks + 100
        )
        arm_states = (
            bus.subscriber(
                keys.joint_states("wam"), JointState, mode="queue", depth=10 * ticks + 1000
            )
            if world == "twil_wam"
            else None
        )
        watcher = bus.liveliness_watcher(keys.alive("**"))
        ident = h.group.start_module(
            "ident",
            "services.ident",
            [
                "--robot",
                "twil",
                "--urdf",
                str(ROBOTS / twil_urdf_name(world)),
                "--decimation",
                str(decimation),
                *bus_args(h.peer_config()),
            ],
        )
        if not watcher.wait_for(keys.alive("ident"), True, 30.0):
            raise RuntimeError("ident service did not come up:\n" + ident.log_tail())
        exc_args = ["--world", world]
        if arm is not None:
            exc_args += ["--arm", *map(str, arm)]
        source = h.group.start_module(
            "excitation", "services.ident.excitation", [*exc_args, *bus_args(h.peer_config())]
        )
        if not watcher.wait_for(keys.alive("effort_player/excite"), True, 30.0):
            raise RuntimeError("excitation source did not come up:\n" + source.log_tail())
        time.sleep(0.5)  # subscriptions propagate to every peer
        t0 = time.monotonic()
        if not h.call("resume", Empty(), SimControlReply).ok:
            raise RuntimeError("the simulator did not resume")
        code = h.wait_sim_exit(timeout_s=max(120.0, 20.0 * duration_s))
        wall_s = time.monotonic() - t0
        if code != 0:
            raise RuntimeError(
                f"simulator exited with {code}:\n" + (h.sim.log_tail() if h.sim else "")
            )
        # wait until the service has taken every tick
        final: ParameterEstimate | None = None
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            est = bus.call(bus.key("ident", "estimate"), Empty(), ParameterEstimate, timeout_s=5.0)
            if est.tick >= ticks - 1:
                final = est
                break
            time.sleep(0.1)
        if final is None:
            raise RuntimeError(
                "the ident service did not reach the last tick:\n" + ident.log_tail()
            )
        stats_msg = bus.call(bus.key("ident", "stats"), Empty(), ControllerStatus, timeout_s=5.0)
        time.sleep(0.2)
        recorded = [r.message for r in states.drain()]
        published = [r.message for r in estimates.drain()]
        arm_dev = 0.0
        if arm_states is not None and arm is not None:
            for r in arm_states.drain():
                m = r.message
                q = dict(zip(m.names, m.position))
                arm_dev = max(arm_dev, max(abs(q[j] - a) for j, a in zip(ARM_JOINTS, arm)))
        path = np.array(
            [
                (r.message.stamp_ns * 1e-9, r.message.x_m, r.message.y_m, r.message.theta_rad)
                for r in truth.drain()
            ]
        )
    finally:
        h.close()

    from mobman.cli.ident_cmd import write_jsonl

    states_log = log_dir / "twil_joint_states.jsonl"
    write_jsonl(recorded, states_log, key=keys.joint_states("twil"))
    # offline: same identifier over the same samples
    offline = TwilIdentifier.from_parameters(
        twil_parameters_from_urdf(ROBOTS / twil_urdf_name(world))
    )
    history = run_offline(offline, recorded, history_every=history_every)
    params = twil_parameters_from_urdf(ROBOTS / twil_urdf_name(world), arm)
    model = np.array([params.K5, params.K6, params.K7, params.K8])
    values = np.array(final.values)
    std = np.sqrt(np.array(final.covariance))
    stats = dict(zip(stats_msg.names, (int(v) for v in stats_msg.values)))
    summary: dict[str, Any] = {
        "world": world,
        "arm_q": arm,
        "duration_s": duration_s,
        "wall_s": wall_s,
        "model_command": "mobman model twil --json"
        if arm is None
        else "mobman model twil --urdf twil_wam.urdf --arm "
        + " ".join(f"{q:g}" for q in arm)
        + " --json",
        "names": list(PARAM_NAMES),
        "estimates": dict(zip(PARAM_NAMES, values.tolist())),
        "model": dict(zip(PARAM_NAMES, model.tolist())),
        "covariance": dict(zip(PARAM_NAMES, final.covariance)),
        "p_diagonal": dict(zip(PARAM_NAMES, offline.p_diagonal.tolist())),
        "std": dict(zip(PARAM_NAMES, std.tolist())),
        "relative_error": dict(zip(PARAM_NAMES, ((values - model) / np.abs(model)).tolist())),
        "sigma_error": dict(
            zip(PARAM_NAMES, (np.abs(values - model) / np.maximum(std, 1e-300)).tolist())
        ),
        "noise_variance": list(offline.noise_variance),
        "online_offline_max_abs_diff": float(np.max(np.abs(offline.values - values))),
        "offline_states": len(recorded),
        "states_log": str(states_log),
        "samples": final.samples,
        "rejected": final.rejected,
        "converged": final.converged,
        "stats": stats,
        "published_estimates": len(published),
        "arm_max_deviation_rad": arm_dev if arm is not None else None,
        "path": {
            "x_range_m": [float(path[:, 1].min()), float(path[:, 1].max())] if len(path) else [],
            "y_range_m": [float(path[:, 2].min()), float(path[:, 2].max())] if len(path) else [],
        },
        "history": history,
    }
    if plot_dir is not None:
        summary["plots"] = plot_history(summary, Path(plot_dir), path)
    return summary


def table_rows(
    summary: dict[str, Any],
) -> list[tuple[str, float, float, float, float, float, float]]:
    """(parameter, estimate, diag P, sigma^2 P, model, relative error, |error|/sigma) per K (Table 4 + model)."""
    return [
        (
            k,
            summary["estimates"][k],
            summary["p_diagonal"][k],
            summary["covariance"][k],
            summary["model"][k],
            summary["relative_error"][k],
            summary["sigma_error"][k],
        )
        for k in summary["names"]
    ]


def print_table(summary: dict[str, Any], title: str = "") -> None:
    """Print the Table-4-like comparison with rich."""
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=title or f"Identified parameters ({summary.get('world', '')}) — cf. thesis Table 4"
    )
    for col in ("parameter", "estimate", "diag P", "cov (σ²P)", "model", "rel. error", "|err|/σ"):
        table.add_column(col, justify="right")
    for k, est, p, cov, mod, rel, sig in table_rows(summary):
        table.add_row(
            k,
            f"{est:.10g}",
            f"{p:.6e}",
            f"{cov:.6e}",
            f"{mod:.10g}",
            f"{100 * rel:+.2f} %",
            f"{sig:.1f}",
        )
    Console(width=max(Console().width, 120)).print(table)


def plot_history(
    summary: dict[str, Any], plot_dir: Path, path: np.ndarray | None = None
) -> list[str]:
    """PNG plots like the thesis's Figs. 50-57 and the x-y path; returns the file paths.

    Per K (in the thesis's order K5, K6, K7, K8): ``<world>_estimate_<K>.png`` (the estimate and
    the model value: Figs. 50-53) and ``<world>_covariance_<K>.png`` (diag P of the RLS, eq. 256,
    as the thesis's Figs. 54-57 and Table 4 show it, with σ̂²P, the variance of the estimate,
    dashed for comparison).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mobman.viz.plots import K_UNITS

    plot_dir.mkdir(parents=True, exist_ok=True)
    hist = summary["history"]
    if not hist:
        return []
    t = np.array([h["t_s"] for h in hist])
    vals = np.array([h["values"] for h in hist])
    pd = np.array([h["p_diagonal"] for h in hist])
    out = []
    world = summary.get("world", "")
    for i, k in enumerate(summary["names"]):
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(t, vals[:, i], label=f"{k} estimate")
        ax.axhline(summary["model"][k], color="k", ls="--", lw=1, label=f"{k} model")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{k} [{K_UNITS[k]}]")
        ax.set_title(f"{world}: estimated {k} (cf. thesis Fig. {50 + i})")
        ax.grid(True, alpha=0.3)
        lo, hi = sorted((summary["model"][k] * 0.5, summary["model"][k] * 1.5))
        ax.set_ylim(min(lo, vals[-1, i]), max(hi, vals[-1, i]))
        ax.legend()
        fig.tight_layout()
        f = plot_dir / f"{world}_estimate_{k}.png"
        fig.savefig(f, dpi=100)
        plt.close(fig)
        out.append(str(f))
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.semilogy(t, pd[:, i], label=f"diag P [{k}]")
        if "covariance" in hist[0]:
            ax.semilogy(
                t,
                np.maximum(np.array([h["covariance"][i] for h in hist]), 1e-300),
                "--",
                label=f"σ̂²P [{k}] (variance of the estimate)",
            )
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"P[{k}, {k}]")
        ax.set_title(
            f"{world}: diagonal of the RLS matrix P (eq. 256) for {k}\n(thesis Fig. {54 + i}: diag P, not σ̂²P)",
            fontsize=10,
        )
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
        fig.tight_layout()
        f = plot_dir / f"{world}_covariance_{k}.png"
        fig.savefig(f, dpi=100)
        plt.close(fig)
        out.append(str(f))
    if path is not None and len(path):
        fig, ax = plt.subplots(figsize=(4.5, 4.5))
        ax.plot(path[:, 1], path[:, 2])
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{world}: path during identification")
        fig.tight_layout()
        f = plot_dir / f"{world}_path_xy.png"
        fig.savefig(f, dpi=100)
        plt.close(fig)
        out.append(str(f))
    return out


def write_summary(summary: dict[str, Any], path: Path, with_history: bool = False) -> None:
    """Write the summary as JSON (history left out unless asked)."""
    data = dict(summary) if with_history else {k: v for k, v in summary.items() if k != "history"}
    Path(path).write_text(json.dumps(data, indent=2))


#: The scenario conventions of :mod:`mobman.scenarios`: ``run(...) -> dict`` and ``plot(data, directory)``.
run = run_identification


def plot(data: dict[str, Any], directory: Path) -> list[str]:
    """Plots of a summary (history of estimates and diag P)."""
    return plot_history(data, Path(directory))
