"""PNG figures in the style of the thesis's chapter 5 (matplotlib, Agg backend).

Every ``plot_*`` function takes plain numpy arrays and an output directory and returns the
files written, so scenarios can call them on any data; :func:`figures_from_recording` feeds
them from an MCAP recording (``mobman plot``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mobman.errors import MobmanError
from mobman.resources import robots_dir

ROBOTS = robots_dir()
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


def _time_figure(
    out_dir: Path,
    name: str,
    t: np.ndarray,
    values: np.ndarray,
    labels: Sequence[str],
    ylabel: str | None,
    title: str,
    figsize: tuple[float, float] = (6, 3.5),
) -> Path:
    """One axes of ``values`` (one column per label) over ``t`` [s], saved as ``name``.png."""
    fig, ax = plt.subplots(figsize=figsize)
    _lines(ax, t, values, labels)
    ax.set_xlabel("t [s]")
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    ax.set_title(title)
    return _save(fig, out_dir, name)


def plot_xy(
    out_dir: Path,
    name: str,
    paths: Mapping[str, tuple[np.ndarray, np.ndarray]],
    title: str = "x(t) × y(t)",
    goal: tuple[float, float] | None = None,
    styles: Mapping[str, str] | None = None,
) -> Path:
    """x–y paths [m] (label → (x, y)), equal axes, optional goal marker and line styles (label → fmt)."""
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for label, (x, y) in paths.items():
        ax.plot(x, y, (styles or {}).get(label, "-"), label=label)
        if len(x):
            ax.plot(x[0], y[0], "o", color=ax.lines[-1].get_color(), ms=4)
    if goal is not None:
        ax.plot(*goal, "r*", ms=12, label="goal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=10)
    ax.axis("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, out_dir, name)


def plot_open_loop(
    out_dir: Path,
    t: np.ndarray,
    torques: np.ndarray,
    torque_names: Sequence[str],
    x: np.ndarray,
    y: np.ndarray,
    wheel_speeds: np.ndarray,
    wheel_names: Sequence[str],
    t_pose: np.ndarray | None = None,
    t_speeds: np.ndarray | None = None,
    prefix: str = "open_loop",
) -> list[Path]:
    """Thesis 5.2 (Figs. 37–48): torque steps [N·m], x × y [m], x(t) and y(t), wheel speeds [rad/s].

    Args:
        out_dir: Folder of the PNG files.
        t: Time of the torques and wheel speeds [s].
        torques: (n, k) applied torques.
        torque_names: The k torques' legend names.
        x: Base x in the world [m] at ``t_pose``.
        y: Base y in the world [m] at ``t_pose``.
        wheel_speeds: (n, m) wheel angular velocities at ``t_speeds`` (default ``t``).
        wheel_names: The m wheels' legend names.
        t_pose: Times of ``x`` and ``y`` [s] (default ``t``).
        t_speeds: Times of ``wheel_speeds`` [s] (default ``t``).
        prefix: File name prefix.

    Returns:
        The PNG files written.
    """
    t_pose = t if t_pose is None else t_pose
    t_speeds = t if t_speeds is None else t_speeds
    files = []
    files.append(
        _time_figure(
            out_dir,
            f"{prefix}_torque",
            t,
            torques,
            list(torque_names),
            "τ [N·m]",
            "wheel torque steps (thesis Figs. 37, 41, 45)",
        )
    )
    files.append(
        plot_xy(
            out_dir, f"{prefix}_xy", {"base": (x, y)}, title="x(t) × y(t) (thesis Figs. 38, 42, 46)"
        )
    )
    files.append(
        _time_figure(
            out_dir,
            f"{prefix}_x_y_t",
            t_pose,
            np.column_stack([x, y]),
            ["x(t)", "y(t)"],
            "position [m]",
            "x(t) and y(t) (thesis Figs. 39, 43, 47)",
        )
    )
    files.append(
        _time_figure(
            out_dir,
            f"{prefix}_wheel_speeds",
            t_speeds,
            wheel_speeds,
            list(wheel_names),
            "φ̇ [rad/s]",
            "wheel speeds (thesis Figs. 40, 44, 48)",
        )
    )
    return files


def plot_linearization(
    out_dir: Path,
    t: np.ndarray,
    v: np.ndarray,
    omega: np.ndarray,
    torques: np.ndarray,
    torque_names: Sequence[str],
    v_ref: np.ndarray | None = None,
    omega_ref: np.ndarray | None = None,
    prefix: str = "linearization",
    x: np.ndarray | None = None,
    y: np.ndarray | None = None,
    theta: np.ndarray | None = None,
    accelerations: np.ndarray | None = None,
) -> list[Path]:
    """Thesis 5.4 (linearized base, u̇ = a, eq. 195).

    Writes ``<prefix>_velocities.png`` (v(t) [m/s], ω(t) [rad/s] with references, torques [N·m])
    and, given the pose, ``<prefix>_x_y.png`` (x(t), y(t) [m]: Figs. 59, 61, 63) and
    ``<prefix>_xy.png`` (x–y [m]: Figs. 60, 62, 64). Given the commanded accelerations, the
    analytic path they give from the measured state at the first non-zero command
    (:func:`mobman.models.unicycle.commanded_path`) is drawn dashed on both.

    Args:
        out_dir: Folder of the PNG files.
        t: Times [s] of every series.
        v: Measured linear velocity [m/s].
        omega: Measured angular velocity [rad/s].
        torques: (n, k) wheel torques [N·m].
        torque_names: The k torques' legend names.
        v_ref: Reference linear velocity [m/s], drawn dashed.
        omega_ref: Reference angular velocity [rad/s], drawn dashed.
        prefix: File name prefix.
        x: Measured base x in the world [m].
        y: Measured base y in the world [m].
        theta: Measured heading [rad].
        accelerations: (n, 2) commanded (v̇ [m/s²], ω̇ [rad/s²]) held at ``t``.

    Returns:
        The PNG files written.
    """
    t = np.asarray(t, dtype=float)
    ref = None
    ref_label = "ref" if v_ref is not None or omega_ref is not None else "analytic (u̇ = a)"
    if accelerations is not None and x is not None and y is not None and theta is not None:
        from mobman.models.unicycle import commanded_path

        acc = np.asarray(accelerations, dtype=float).reshape(len(t), 2)
        on = np.flatnonzero(np.any(acc != 0.0, axis=1))
        if on.size:
            i = int(on[0])
            ref = commanded_path(
                t,
                acc[:, 0],
                acc[:, 1],
                t0_s=float(t[i]),
                x0_m=float(x[i]),
                y0_m=float(y[i]),
                theta0_rad=float(theta[i]),
                v0_m_s=float(v[i]),
                omega0_rad_s=float(omega[i]),
            )
            v_ref = ref.v_m_s if v_ref is None else v_ref
            omega_ref = ref.omega_rad_s if omega_ref is None else omega_ref
    fig, axes = plt.subplots(3, 1, figsize=(6.5, 7), sharex=True)
    axes[0].plot(t, v, label="v")
    if v_ref is not None:
        axes[0].plot(t, v_ref, "--", label=f"v {ref_label}")
    axes[0].set_ylabel("v [m/s]")
    axes[0].set_title("linearized base: velocities and wheel torques")
    axes[1].plot(t, omega, label="ω")
    if omega_ref is not None:
        axes[1].plot(t, omega_ref, "--", label=f"ω {ref_label}")
    axes[1].set_ylabel("ω [rad/s]")
    _lines(axes[2], t, torques, list(torque_names))
    axes[2].set_ylabel("τ [N·m]")
    axes[2].set_xlabel("t [s]")
    for ax in axes[:2]:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    files = [_save(fig, out_dir, f"{prefix}_velocities")]
    if x is None or y is None:
        return files
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(t, x, label="x measured")
    ax.plot(t, y, label="y measured")
    if ref is not None:
        ax.plot(t, ref.x_m, "k--", lw=1, label="x analytic (u̇ = a)")
        ax.plot(t, ref.y_m, "k:", lw=1, label="y analytic (u̇ = a)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position [m]")
    ax.set_title("x(t) and y(t) (thesis Figs. 59, 61, 63)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    files.append(_save(fig, out_dir, f"{prefix}_x_y"))
    paths = {"measured": (np.asarray(x), np.asarray(y))}
    title = "x × y (thesis Figs. 60, 62, 64)"
    if ref is not None:
        paths["analytic (u̇ = a)"] = (ref.x_m, ref.y_m)
        title += f"\nlargest distance from the analytic path {1000 * float(np.hypot(x - ref.x_m, y - ref.y_m).max()):.2g} mm"
    files.append(
        plot_xy(out_dir, f"{prefix}_xy", paths, title=title, styles={"analytic (u̇ = a)": "k--"})
    )
    return files


def plot_backstepping(
    out_dir: Path,
    t_pose: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    theta: np.ndarray,
    t_status: np.ndarray,
    status: np.ndarray,
    status_names: Sequence[str],
    goal: tuple[float, float, float] | None = None,
    odometry: tuple[np.ndarray, np.ndarray] | None = None,
    prefix: str = "backstepping",
    torques: tuple[np.ndarray, np.ndarray, Sequence[str]] | None = None,
) -> list[Path]:
    """Thesis 5.5 (non-smooth backstepping).

    X × y path, x, y, θ over time, the wheel torques (Fig. 65: ``torques`` = (t [s], (n, k) τ [N·m],
    names) → ``<prefix>_torques.png``) and the controller internals (e, ψ, α, η, u …) from
    ControllerStatus.
    """
    paths = {"ground truth": (x, y)}
    if odometry is not None:
        paths["odometry"] = odometry
    files = [plot_xy(out_dir, f"{prefix}_xy", paths, goal=None if goal is None else goal[:2])]
    files.append(
        _time_figure(
            out_dir,
            f"{prefix}_pose",
            t_pose,
            np.column_stack([x, y, theta]),
            ["x [m]", "y [m]", "θ [rad]"],
            None,
            "pose",
        )
    )
    if torques is not None and len(torques[0]):
        files.append(
            _time_figure(
                out_dir,
                f"{prefix}_torques",
                torques[0],
                torques[1],
                list(torques[2]),
                "τ [N·m]",
                "wheel torques (thesis Fig. 65)",
            )
        )
    if len(status_names):
        groups = [("e", "psi", "alpha", "ψ", "α"), ("eta",), ("u", "v", "tau")]
        fig, axes = plt.subplots(3, 1, figsize=(6.5, 7), sharex=True)
        placed = set()
        for ax, keys in zip(axes, groups):
            idx = [
                i
                for i, n in enumerate(status_names)
                if any(n == k or n.startswith(k + "_") or n.startswith(k) for k in keys)
            ]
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


#: Units of the Twil's K's (v̇ = K5 ω² + K7(τr+τl), ω̇ = K6 vω + K8(τr−τl); τ [N·m]).
K_UNITS = {"K5": "m", "K6": "1/m", "K7": "1/(kg·m)", "K8": "1/(kg·m²)"}


def plot_identification(
    out_dir: Path,
    t: np.ndarray,
    values: np.ndarray,
    names: Sequence[str],
    covariance: np.ndarray | None = None,
    reference: Mapping[str, float] | None = None,
    prefix: str = "identification",
    p_diagonal: np.ndarray | None = None,
    t_p: np.ndarray | None = None,
) -> list[Path]:
    """Thesis 5.3: RLS estimates of K5…K8 over time (Figs. 50–53) and diag P (Figs. 54–57).

    Also the variance of the estimates σ̂²·diag P.

    The thesis's Figs. 54–57 and Table 4 show the diagonal of the RLS matrix P (eq. 256), which is
    not a covariance by itself: the variance of the estimate is σ̂²P (σ̂² the equation-noise
    variance, :mod:`mobman.ident.rls`), what ParameterEstimate.covariance carries.

    Args:
        out_dir: Folder of the PNG files.
        t: Times [s] of ``values`` and ``covariance``.
        values: (n, k) estimates.
        names: The k parameter names.
        covariance: (n, k) diag σ̂²P [unit²] → ``<prefix>_covariance.png``.
        reference: Model values drawn as horizontal lines.
        prefix: File name prefix.
        p_diagonal: (m, k) diag P at ``t_p`` (default ``t``) → ``<prefix>_p_diagonal.png``.
        t_p: Times of ``p_diagonal`` [s] (default ``t``).

    Returns:
        The PNG files written.
    """
    k = len(names)
    fig, axes = plt.subplots(k, 1, figsize=(6.5, 1.8 * k + 1), sharex=True, squeeze=False)
    for i, name in enumerate(names):
        ax = axes[i, 0]
        ax.plot(t, values[:, i], label=f"{name} estimate")
        if reference and name in reference:
            ax.axhline(reference[name], color="k", ls="--", lw=1, label=f"{name} reference")
        ax.set_ylabel(f"{name} [{K_UNITS[name]}]" if name in K_UNITS else name)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axes[0, 0].set_title("RLS estimates (thesis Figs. 50–53)")
    axes[-1, 0].set_xlabel("t [s]")
    files = [_save(fig, out_dir, f"{prefix}_estimates")]
    if p_diagonal is not None:
        t_p = t if t_p is None else t_p
        fig, axes = plt.subplots(k, 1, figsize=(6.5, 1.8 * k + 1), sharex=True, squeeze=False)
        for i, name in enumerate(names):
            ax = axes[i, 0]
            ax.semilogy(t_p, np.maximum(p_diagonal[:, i], 1e-300), label=f"P[{name}, {name}]")
            ax.set_ylabel(f"P[{name}]")
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best", fontsize="small")
        axes[0, 0].set_title("diagonal of the RLS matrix P, eq. 256 (thesis Figs. 54–57)")
        axes[-1, 0].set_xlabel("t [s]")
        files.append(_save(fig, out_dir, f"{prefix}_p_diagonal"))
    if covariance is not None:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for i, name in enumerate(names):
            unit = f" [{K_UNITS[name]}²]" if name in K_UNITS else ""
            ax.semilogy(t, np.maximum(covariance[:, i], 1e-300), label=f"σ̂²P[{name}]{unit}")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("variance of the estimate")
        ax.set_title("σ̂²·diag P: variance of the estimates (not the thesis's P)", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        files.append(_save(fig, out_dir, f"{prefix}_covariance"))
    return files


def p_diagonal_history(
    t: np.ndarray,
    names: Sequence[str],
    velocity: np.ndarray,
    effort: np.ndarray,
    radius_m: float,
    half_track_m: float,
    points: int = 2000,
) -> tuple[np.ndarray, np.ndarray]:
    """Diag P over time (K5, K6, K7, K8), from the Twil's joint states, as the ident service computes it.

    Runs :class:`mobman.ident.estimator.TwilIdentifier` (its default P0 and guards, those of
    ``services.ident``) over the states: P depends on the regressors only, so the recorded
    wheel velocities and efforts give the service's P exactly.

    Args:
        t: Stamps of the joint states [s] (n,); ticks are numbered from them at their median period.
        names: Joint names of the columns.
        velocity: (n, k) joint velocities [rad/s].
        effort: (n, k) joint efforts [N·m].
        radius_m: Wheel radius r [m].
        half_track_m: Half track b [m].
        points: At most this many rows are returned.

    Returns:
        (t_s (m,), diag P (m, 4)).
    """
    from mobman.ident.estimator import JointStateRecord, TwilIdentifier

    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return np.zeros(0), np.zeros((0, 4))
    period_s = float(np.median(np.diff(t)))
    ident = TwilIdentifier(radius_m, half_track_m)
    every = max(1, len(t) // points)
    t_out, p_out = [], []
    names_t = tuple(names)
    zeros = (0.0,) * len(names_t)
    for i, ti in enumerate(t):
        ident.update(
            JointStateRecord(
                round(ti / period_s),
                round(ti * 1e9),
                names_t,
                zeros,
                tuple(float(x) for x in velocity[i]),
                tuple(float(x) for x in effort[i]),
            )
        )
        if (i + 1) % every == 0 or i == len(t) - 1:
            t_out.append(ti)
            p_out.append(ident.p_diagonal)
    return np.array(t_out), np.array(p_out)


def plot_wam_step(
    out_dir: Path,
    t: np.ndarray,
    q: np.ndarray,
    names: Sequence[str],
    q_ref: np.ndarray | None = None,
    efforts: np.ndarray | None = None,
    prefix: str = "wam_step",
) -> list[Path]:
    """Thesis 5.6 (computed torque): joint positions with references, tracking errors, efforts."""
    files = []
    fig, ax = plt.subplots(figsize=(6.5, 4))
    _lines(ax, t, q, list(names))
    if q_ref is not None:
        ax.set_prop_cycle(None)
        for i in range(q_ref.shape[1]):
            ax.plot(t, q_ref[:, i], "--", lw=1)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("q [rad]")
    ax.set_title("joint positions (dashed: reference)")
    files.append(_save(fig, out_dir, f"{prefix}_positions"))
    if q_ref is not None:
        files.append(
            _time_figure(
                out_dir,
                f"{prefix}_errors",
                t,
                q_ref - q,
                [f"e {n}" for n in names],
                "e [rad]",
                "tracking errors",
                figsize=(6.5, 4),
            )
        )
    if efforts is not None:
        files.append(
            _time_figure(
                out_dir,
                f"{prefix}_efforts",
                t,
                efforts,
                list(names),
                "τ [N·m]",
                "joint efforts",
                figsize=(6.5, 4),
            )
        )
    return files


def figures_from_recording(
    path: str | Path, figure: str, out_dir: str | Path, urdf: str | Path | None = None
) -> list[Path]:
    """Make ``figure`` (one of :data:`FIGURES`) from a recording; returns the PNGs written.

    ``linearization`` draws the analytic path when the recording has the linearizing
    controller's status (its a1, a2); ``identification`` draws diag P (Figs. 54–57) when it has
    the Twil's joint states, with the wheel radius and track of ``urdf`` (default
    ``robots/twil.urdf``; ``twil_wam.urdf`` has the same wheels).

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
            raise MobmanError(
                f"figure {figure}: the recording has no {what}",
                hint="record the keys it needs (-a)",
            )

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
            t_tau, tau, tau_names = (
                eff.t,
                np.column_stack([eff.column(w) for w in wheels]),
                tuple(wheels),
            )
        if figure == "open_loop":
            speeds = np.column_stack([js.column(w) for w in wheels])
            return plot_open_loop(
                out,
                t_tau,
                tau,
                tau_names,
                pose.column("x"),
                pose.column("y"),
                speeds,
                wheels,
                t_pose=pose.t,
                t_speeds=js.t,
            )
        if figure == "linearization":
            accel = None
            status = next((st for st in s.status.values() if {"a1", "a2"} <= set(st.names)), None)
            if status is not None and len(status.t):
                # the command of the latest status at or before each pose (zero before the first)
                j = np.searchsorted(status.t, pose.t, side="right") - 1
                a = np.column_stack([status.column("a1"), status.column("a2")])
                accel = np.where((j >= 0)[:, None], a[np.clip(j, 0, None)], 0.0)
            return plot_linearization(
                out,
                pose.t,
                pose.column("v"),
                pose.column("omega"),
                np.column_stack([np.interp(pose.t, t_tau, tau[:, i]) for i in range(tau.shape[1])]),
                tau_names,
                x=pose.column("x"),
                y=pose.column("y"),
                theta=pose.column("theta"),
                accelerations=accel,
            )
        status = next(iter(s.status.values()), None)
        odom = s.poses.get("odom")
        return plot_backstepping(
            out,
            pose.t,
            pose.column("x"),
            pose.column("y"),
            pose.column("theta"),
            status.t if status is not None else np.zeros(0),
            status.values if status is not None else np.zeros((0, 0)),
            status.names if status is not None else (),
            odometry=(odom.column("x"), odom.column("y")) if odom is not None else None,
            torques=(t_tau, tau, tau_names),
        )
    if figure == "identification":
        need(bool(s.estimates), "ParameterEstimate messages")
        robot = next(iter(s.estimates))
        est = s.estimates[robot]
        t_p = p_diag = None
        js = s.velocities.get(robot)
        if js is not None and robot in s.efforts:
            from mobman.models.twil import twil_parameters_from_urdf

            params = twil_parameters_from_urdf(
                Path(urdf) if urdf is not None else ROBOTS / "twil.urdf"
            )
            t_p, p_diag = p_diagonal_history(
                js.t,
                js.names,
                js.values,
                s.efforts[robot].values,
                params.radius_m,
                params.half_track_m,
            )
        return plot_identification(
            out,
            est.t,
            est.values,
            est.names,
            s.covariances[robot].values,
            p_diagonal=p_diag,
            t_p=t_p,
        )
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
    "p_diagonal_history",
    "K_UNITS",
    "plot_wam_step",
    "figures_from_recording",
]
