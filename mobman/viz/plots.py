"""PNG figures in the style of the thesis's chapter 5 (matplotlib, Agg backend).

Every ``plot_*`` function takes plain numpy arrays and an output directory and returns the
files written, so scenarios can call them on any data; :func:`figures_from_recording` feeds
them from an MCAP recording (``mobman plot``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mobman.errors import MobmanError  # noqa: E402

FIGURES = ("open_loop", "linearization", "backstepping", "identification", "wam_step")


def _save(fig: plt.Figure, out_dir: Path, name: str) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _lines(ax: plt.Axes, t: np.ndarray, values: np.ndarray, labels: Sequence[str]) -> None:
    values = np.asarray(values).reshape(len(t), -1)
    for i, label in enumerate(labels):
        ax.plot(t, values[:, i], label=label)
    if len(labels) > 1 or labels[0]:
        ax.legend(loc="best", fontsize="small")
    ax.grid(True, alpha=0.3)


def plot_xy(out_dir: Path, name: str, paths: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str = "x(t) × y(t)",
            goal: tuple[float, float] | None = None) -> Path:
    """x–y paths [m] (label → (x, y)), equal axes, optional goal marker."""
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for label, (x, y) in paths.items():
        ax.plot(x, y, label=label)
        if len(x):
            ax.plot(x[0], y[0], "o", color=ax.lines[-1].get_color(), ms=4)
    if goal is not None:
        ax.plot(*goal, "r*", ms=12, label="goal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, out_dir, name)


def plot_open_loop(out_dir: Path, t: np.ndarray, torques: np.ndarray, torque_names: Sequence[str], x: np.ndarray,
                   y: np.ndarray, wheel_speeds: np.ndarray, wheel_names: Sequence[str], t_pose: np.ndarray | None = None,
                   t_speeds: np.ndarray | None = None, prefix: str = "open_loop") -> list[Path]:
    """Thesis 5.2 (Figs. 37–48): torque steps [N·m], x × y [m], x(t) and y(t), wheel speeds [rad/s].

    Args:
        t: Time of the torques and wheel speeds [s].
        torques: (n, k) applied torques.
        x, y: Base position [m] at ``t_pose`` (default ``t``).
        wheel_speeds: (n, m) wheel angular velocities at ``t_speeds`` (default ``t``).
    """
    t_pose = t if t_pose is None else t_pose
    t_speeds = t if t_speeds is None else t_speeds
    files = []
    fig, ax = plt.subplots(figsize=(6, 3.5))
    _lines(ax, t, torques, list(torque_names))
    ax.set_xlabel("t [s]"); ax.set_ylabel("τ [N·m]"); ax.set_title("torque steps")
    files.append(_save(fig, out_dir, f"{prefix}_torque"))
    files.append(plot_xy(out_dir, f"{prefix}_xy", {"base": (x, y)}))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    _lines(ax, t_pose, np.column_stack([x, y]), ["x(t)", "y(t)"])
    ax.set_xlabel("t [s]"); ax.set_ylabel("[m]"); ax.set_title("x(t) and y(t)")
    files.append(_save(fig, out_dir, f"{prefix}_x_y_t"))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    _lines(ax, t_speeds, wheel_speeds, list(wheel_names))
    ax.set_xlabel("t [s]"); ax.set_ylabel("φ̇ [rad/s]"); ax.set_title("wheel speeds")
    files.append(_save(fig, out_dir, f"{prefix}_wheel_speeds"))
    return files


def plot_linearization(out_dir: Path, t: np.ndarray, v: np.ndarray, omega: np.ndarray, torques: np.ndarray,
                       torque_names: Sequence[str], v_ref: np.ndarray | None = None, omega_ref: np.ndarray | None = None,
                       prefix: str = "linearization") -> list[Path]:
    """Thesis 5.4 (linearized base, u̇ = v): v(t) [m/s], ω(t) [rad/s] (with references) and torques."""
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 7), sharex=True)
    axes[0].plot(t, v, label="v")
    if v_ref is not None:
        axes[0].plot(t, v_ref, "--", label="v ref")
    axes[0].set_ylabel("v [m/s]")
    axes[1].plot(t, omega, label="ω")
    if omega_ref is not None:
        axes[1].plot(t, omega_ref, "--", label="ω ref")
    axes[1].set_ylabel("ω [rad/s]")
    _lines(axes[2], t, torques, list(torque_names))
    axes[2].set_ylabel("τ [N·m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes[:2]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    return [_save(fig, out_dir, f"{prefix}_velocities")]


def plot_backstepping(out_dir: Path, t_pose: np.ndarray, x: np.ndarray, y: np.ndarray, theta: np.ndarray,
                      t_status: np.ndarray, status: np.ndarray, status_names: Sequence[str],
                      goal: tuple[float, float, float] | None = None, odometry: tuple[np.ndarray, np.ndarray] | None = None,
                      prefix: str = "backstepping") -> list[Path]:
    """Thesis 5.5 (non-smooth backstepping): x × y path, x, y, θ over time, and the controller
    internals (e, ψ, α, η, u …) from ControllerStatus."""
    paths = {"ground truth": (x, y)}
    if odometry is not None:
        paths["odometry"] = odometry
    files = [plot_xy(out_dir, f"{prefix}_xy", paths, goal=None if goal is None else goal[:2])]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    _lines(ax, t_pose, np.column_stack([x, y, theta]), ["x [m]", "y [m]", "θ [rad]"])
    ax.set_xlabel("t [s]"); ax.set_title("pose")
    files.append(_save(fig, out_dir, f"{prefix}_pose"))
    if len(status_names):
        groups = [("e", "psi", "alpha", "ψ", "α"), ("eta",), ("u", "v", "tau")]
        fig, axes = plt.subplots(3, 1, figsize=(6.5, 7), sharex=True)
        placed = set()
        for ax, keys in zip(axes, groups):
            idx = [i for i, n in enumerate(status_names) if any(n == k or n.startswith(k + "_") or n.startswith(k) for k in keys)]
            idx = [i for i in idx if i not in placed]
            placed.update(idx)
            if idx:
                _lines(ax, t_status, status[:, idx], [status_names[i] for i in idx])
        rest = [i for i in range(len(status_names)) if i not in placed]
        if rest:
            _lines(axes[2], t_status, status[:, rest], [status_names[i] for i in rest])
        axes[2].set_xlabel("t [s]")
        axes[0].set_title("controller status")
        files.append(_save(fig, out_dir, f"{prefix}_status"))
    return files


def plot_identification(out_dir: Path, t: np.ndarray, values: np.ndarray, names: Sequence[str],
                        covariance: np.ndarray | None = None, reference: Mapping[str, float] | None = None,
                        prefix: str = "identification") -> list[Path]:
    """Thesis 5.3: RLS estimates of K5…K8 over time (with reference values), and their covariance."""
    k = len(names)
    fig, axes = plt.subplots(k, 1, figsize=(6.5, 1.8 * k + 1), sharex=True, squeeze=False)
    for i, name in enumerate(names):
        ax = axes[i, 0]
        ax.plot(t, values[:, i], label=f"{name} estimate")
        if reference and name in reference:
            ax.axhline(reference[name], color="k", ls="--", lw=1, label=f"{name} reference")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[-1, 0].set_xlabel("t [s]")
    files = [_save(fig, out_dir, f"{prefix}_estimates")]
    if covariance is not None:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for i, name in enumerate(names):
            ax.semilogy(t, np.maximum(covariance[:, i], 1e-300), label=f"P[{name}]")
        ax.set_xlabel("t [s]"); ax.set_title("estimate covariance (diagonal)")
        ax.grid(True, alpha=0.3); ax.legend(loc="best", fontsize="small")
        files.append(_save(fig, out_dir, f"{prefix}_covariance"))
    return files


def plot_wam_step(out_dir: Path, t: np.ndarray, q: np.ndarray, names: Sequence[str], q_ref: np.ndarray | None = None,
                  efforts: np.ndarray | None = None, prefix: str = "wam_step") -> list[Path]:
    """Thesis 5.6 (computed torque): joint positions with references, tracking errors, efforts."""
    files = []
    fig, ax = plt.subplots(figsize=(6.5, 4))
    _lines(ax, t, q, list(names))
    if q_ref is not None:
        ax.set_prop_cycle(None)
        for i in range(q_ref.shape[1]):
            ax.plot(t, q_ref[:, i], "--", lw=1)
    ax.set_xlabel("t [s]"); ax.set_ylabel("q [rad]"); ax.set_title("joint positions (dashed: reference)")
    files.append(_save(fig, out_dir, f"{prefix}_positions"))
    if q_ref is not None:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        _lines(ax, t, q_ref - q, [f"e {n}" for n in names])
        ax.set_xlabel("t [s]"); ax.set_ylabel("e [rad]"); ax.set_title("tracking errors")
        files.append(_save(fig, out_dir, f"{prefix}_errors"))
    if efforts is not None:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        _lines(ax, t, efforts, list(names))
        ax.set_xlabel("t [s]"); ax.set_ylabel("τ [N·m]"); ax.set_title("joint efforts")
        files.append(_save(fig, out_dir, f"{prefix}_efforts"))
    return files


def figures_from_recording(path: str | Path, figure: str, out_dir: str | Path) -> list[Path]:
    """Make ``figure`` (one of :data:`FIGURES`) from a recording; returns the PNGs written.

    Raises:
        MobmanError: Unknown figure, or the recording lacks the data the figure needs.
    """
    from mobman.viz.series import recording_series

    if figure not in FIGURES:
        raise MobmanError(f"unknown figure {figure!r}", hint="one of " + ", ".join(FIGURES))
    out = Path(out_dir)
    s = recording_series(path)

    def need(ok: bool, what: str) -> None:
        if not ok:
            raise MobmanError(f"figure {figure}: the recording has no {what}", hint="record the keys it needs (-a)")

    if figure in ("open_loop", "linearization", "backstepping"):
        need("twil" in s.velocities, "twil joint_states")
        js = s.velocities["twil"]
        wheels = [n for n in js.names if "wheel" in n and "castor" not in n]
        need("world" in s.poses, "ground_truth poses")
        pose = s.poses["world"]
        if s.commands:
            ctrl = next(iter(s.commands.values()))
            t_tau, tau, tau_names = ctrl.t, ctrl.values, ctrl.names
        else:
            eff = s.efforts["twil"]
            t_tau, tau, tau_names = eff.t, np.column_stack([eff.column(w) for w in wheels]), tuple(wheels)
        if figure == "open_loop":
            speeds = np.column_stack([js.column(w) for w in wheels])
            return plot_open_loop(out, t_tau, tau, tau_names, pose.column("x"), pose.column("y"), speeds, wheels,
                                  t_pose=pose.t, t_speeds=js.t)
        if figure == "linearization":
            return plot_linearization(out, pose.t, pose.column("v"), pose.column("omega"),
                                      np.interp(pose.t, t_tau, tau[:, 0])[:, None] if tau.shape[1] == 1 else
                                      np.column_stack([np.interp(pose.t, t_tau, tau[:, i]) for i in range(tau.shape[1])]),
                                      tau_names)
        status = next(iter(s.status.values()), None)
        odom = s.poses.get("odom")
        return plot_backstepping(
            out, pose.t, pose.column("x"), pose.column("y"), pose.column("theta"),
            status.t if status is not None else np.zeros(0),
            status.values if status is not None else np.zeros((0, 0)),
            status.names if status is not None else (),
            odometry=(odom.column("x"), odom.column("y")) if odom is not None else None,
        )
    if figure == "identification":
        need(bool(s.estimates), "ParameterEstimate messages")
        robot = next(iter(s.estimates))
        est = s.estimates[robot]
        return plot_identification(out, est.t, est.values, est.names, s.covariances[robot].values)
    need("wam" in s.positions, "wam joint_states")
    q = s.positions["wam"]
    eff = s.efforts["wam"]
    return plot_wam_step(out, q.t, q.values, q.names, efforts=eff.values)


__all__ = [
    "FIGURES",
    "plot_xy",
    "plot_open_loop",
    "plot_linearization",
    "plot_backstepping",
    "plot_identification",
    "plot_wam_step",
    "figures_from_recording",
]
