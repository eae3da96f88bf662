"""``mobman scenario NAME [--json FILE] [--plot DIR]``.

The thesis's chapter-5 experiments, with the simulator and the controller hosts as separate
processes in lockstep over Zenoh.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

scenario_app = typer.Typer(
    help="Run a thesis experiment (sim + controller hosts over Zenoh): JSON summary, PNG plots.",
    no_args_is_help=True,
)

JsonOpt = typer.Option(None, "--json", help="Write the summary to this JSON file.")
PlotOpt = typer.Option(None, "--plot", help="Write PNG plots to this directory.")
LogOpt = typer.Option(
    None, "--log-dir", help="Where the processes' logs go (default: a temporary directory)."
)
PlacementOpt = typer.Option(
    None,
    "--placement",
    help="isolated (each controller host its own process) or colocated (hosts inside the simulator's process; the default).",
)


def _place(placement: str | None) -> None:
    """Apply ``--placement`` to the stacks this command starts (a clear error if unknown)."""
    from mobman.scenarios.harness import set_default_placement

    try:
        set_default_placement(placement)
    except ValueError as exc:
        typer.secho(f"error: {exc}", fg="red", err=True)
        raise typer.Exit(2) from None


def _finish(
    summary: dict[str, Any],
    data: Any,
    plot: Callable[..., list[Path]],
    json_file: Path | None,
    plot_dir: Path | None,
    **plot_kwargs: Any,
) -> None:
    from mobman.scenarios.harness import write_json

    if json_file is not None:
        write_json(json_file, summary)
    if plot_dir is not None:
        files = plot(data, plot_dir, **plot_kwargs)
        summary = {**summary, "plots": [str(p) for p in files]}
    typer.echo(json.dumps(summary, indent=2))


@scenario_app.command("open_loop")
def open_loop(
    torque: float = typer.Option(0.2, "--torque", help="Torque step [N·m]."),
    delay: float = typer.Option(
        0.5, "--delay", help="Delay of the left step in the 'both' case [s]."
    ),
    duration: float = typer.Option(3.0, "--duration", help="Simulated time per case [s]."),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Thesis 5.2: torque steps left, right, both with a delay."""
    _place(placement)
    from mobman.scenarios import open_loop as m

    summary, data = m.run(torque_nm=torque, delay_s=delay, duration_s=duration, log_dir=log_dir)
    _finish(summary, data, m.plot, json_file, plot_dir)


@scenario_app.command("linearization")
def linearization(
    case: str = typer.Option("linear", "--case", help="linear, angular or both."),
    acceleration: float = typer.Option(
        0.075, "--acceleration", help="Commanded acceleration [m/s², rad/s²]."
    ),
    duration: float = typer.Option(5.0, "--duration", help="Simulated time [s]."),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Thesis 5.4: constant accelerations into the linearized base."""
    _place(placement)
    from mobman.scenarios import linearization as m

    summary, data = m.run(case, acceleration=acceleration, duration_s=duration, log_dir=log_dir)
    _finish(summary, data, m.plot, json_file, plot_dir, case=case)


@scenario_app.command("backstepping")
def backstepping(
    goal: tuple[float, float, float] = typer.Option(
        ..., "--goal", help="Goal X Y THETA [m, m, rad] (negative values work)."
    ),
    duration: float = typer.Option(30.0, "--duration", help="Longest simulated time [s]."),
    mode: str = typer.Option(
        "lockstep",
        "--mode",
        help="lockstep (sim + host, deterministic) or realtime (the whole compose stack at 1 kHz wall clock: "
        "recorder, ident and supervisor too; the switch goes through the supervisor).",
    ),
    robot: str | None = typer.Option(
        None,
        "--robot",
        help="Robot file to drive (its diff_drive group; arms hold their pose); default the thesis's Twil.",
    ),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Thesis 5.5: drive the base to a goal pose with the non-smooth backstepping controller."""
    _place(placement)
    from mobman.scenarios import backstepping as m

    if mode not in ("lockstep", "realtime"):
        typer.secho(f"error: --mode {mode!r}: use lockstep or realtime", fg="red", err=True)
        raise typer.Exit(2)
    xyz = (goal[0], goal[1], goal[2])
    if robot is not None:
        if mode != "lockstep":
            typer.secho("error: --robot runs in lockstep only", fg="red", err=True)
            raise typer.Exit(2)
        summary, data = _any_robot(
            lambda: m.run(xyz, duration_s=duration, log_dir=log_dir, robot=robot)
        )
    else:
        runner = m.run_realtime if mode == "realtime" else m.run
        summary, data = runner(xyz, duration_s=duration, log_dir=log_dir)
    _finish(summary, data, m.plot, json_file, plot_dir)


@scenario_app.command("wam_step")
def wam_step(
    step: float = typer.Option(0.05, "--step", help="Step on every joint [rad]."),
    duration: float = typer.Option(2.0, "--duration", help="Simulated time [s]."),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Thesis 5.6: computed torque, a step on every joint from zero."""
    _place(placement)
    from mobman.scenarios import wam_step as m

    summary, data = m.run(step_rad=step, duration_s=duration, log_dir=log_dir)
    _finish(summary, data, m.plot, json_file, plot_dir)


@scenario_app.command("wam_trajectory")
def wam_trajectory(
    start: str = typer.Option("home", "--from", help="Start pose: zero, home or initial."),
    goal: str = typer.Option("initial", "--to", help="Goal pose: zero, home or initial."),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """A large WAM move along a jerk-limited trajectory with computed torque."""
    _place(placement)
    from mobman.scenarios import wam_trajectory as m

    summary, data = m.run(start, goal, log_dir=log_dir)
    _finish(summary, data, m.plot, json_file, plot_dir)


@scenario_app.command("wam_cartesian")
def wam_cartesian(
    count: int = typer.Option(5, "--count", help="Number of reachable tool goals."),
    seed: int = typer.Option(1234, "--seed", help="Seed of the goals."),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Tool pose goals through the analytic IK, one after the other."""
    _place(placement)
    from mobman.scenarios import wam_cartesian as m

    summary, data = m.run(count=count, seed=seed, log_dir=log_dir)
    _finish(summary, data, m.plot, json_file, plot_dir)


@scenario_app.command("adaptive")
def adaptive(
    world: str = typer.Option(
        "twil", "--world", help="twil or twil_wam (arm moving between poses during the approach)."
    ),
    goal: tuple[float, float, float] = typer.Option(
        (1.0, 0.5, 1.5707963267948966),
        "--goal",
        help="Goal DX DY DTHETA relative to the start of the approach.",
    ),
    excite: float = typer.Option(4.0, "--excite", help="Identification phase [s]."),
    horizon: float = typer.Option(
        10.0, "--horizon", help="Goal approach, the horizon of the integrated error [s]."
    ),
    k_scale: float = typer.Option(
        0.7, "--k-scale", help="Factor on K5..K8 of the 'off' and 'adaptive' starts."
    ),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Thesis Fig. 75: backstepping with true, 30 %-off and adapted K's (ident + services.adapt)."""
    _place(placement)
    from mobman.scenarios import adaptive as m

    summary, data = m.run(
        world=world, goal=goal, excite_s=excite, horizon_s=horizon, k_scale=k_scale, log_dir=log_dir
    )
    _finish(summary, data, m.plot, json_file, plot_dir)


@scenario_app.command("payload")
def payload(
    mass: float = typer.Option(
        2.0, "--mass", help="The simulator's payload mass in kg (the controllers do not know it)."
    ),
    com: tuple[float, float, float] = typer.Option(
        (0.05, 0.0, 0.0),
        "--com",
        help="Its centre of mass X Y Z in metres in the tool frame wam_tool (DH frame 7).",
    ),
    time_scale: float | None = typer.Option(
        None,
        "--time-scale",
        help="The WAM's speed limits x s for the moves (default 0.5 on wam, 0.25 on twil_wam).",
    ),
    world: str = typer.Option(
        "wam", "--world", help="wam (fixed base) or twil_wam (then the base drives to its goal)."
    ),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """#18: an unknown tool payload identified on line (RLS, Pinocchio's regressor) and pushed into computed torque."""
    _place(placement)
    from mobman.scenarios import payload as m

    summary, data = m.run(mass, com, time_scale=time_scale, log_dir=log_dir, world=world)
    _finish(summary, data, m.plot, json_file, plot_dir)


@scenario_app.command("reach")
def reach(
    point: tuple[float, float, float] = typer.Option(
        (2.0, 1.0, 0.9), "--point", help="The tool's goal X Y Z in metres, world frame."
    ),
    duration: float = typer.Option(
        30.0, "--duration", help="Longest simulated time [s] (it stops 1 s after the goal)."
    ),
    robot: str | None = typer.Option(
        None,
        "--robot",
        help="Robot file with one diff_drive and one arm group (its generated <group>_reach "
        "controllers); default the thesis's Twil + WAM.",
    ),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """An arm's tool to a world point, base and arm on the whole-body Jacobian (ground-truth error)."""
    _place(placement)
    from mobman.scenarios import reach as m

    if robot is not None:
        summary, data = _any_robot(
            lambda: m.run(point, duration_s=duration, log_dir=log_dir, robot=robot)
        )
    else:
        summary, data = m.run(point, duration_s=duration, log_dir=log_dir)
    _finish(summary, data, m.plot, json_file, plot_dir)


RobotOpt = typer.Option(
    ..., "--robot", help="Robot file: a packaged robot's name or a YAML path (mobman robot init)."
)
GroupOpt = typer.Option(None, "--group", help="The arm group (default: the robot's only arm).")


@scenario_app.command("hold")
def hold(
    robot: str = RobotOpt,
    group: str | None = GroupOpt,
    seconds: float = typer.Option(10.0, "--seconds", help="Simulated time to hold [s]."),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Any robot: hold an arm at its initial pose with gravity_hold; max_drift_rad in the summary."""
    _place(placement)
    from mobman.scenarios import any_robot as m

    summary, data = _any_robot(lambda: m.run_hold(robot, group, seconds=seconds, log_dir=log_dir))
    _finish(summary, data, m.plot, json_file, plot_dir, tag=f"{summary['robot']}_hold")


@scenario_app.command(
    "trajectory", context_settings={"allow_extra_args": True, "ignore_unknown_options": True}
)
def trajectory(
    ctx: typer.Context,
    robot: str = RobotOpt,
    group: str | None = GroupOpt,
    to: str = typer.Option(
        ...,
        "--to",
        help="Target joint positions [rad], one per joint of the group: --to Q1 Q2 … (spaces or commas).",
    ),
    settle: float = typer.Option(2.0, "--settle", help="Simulated time after the trajectory [s]."),
    json_file: Path | None = JsonOpt,
    plot_dir: Path | None = PlotOpt,
    log_dir: Path | None = LogOpt,
    placement: str | None = PlacementOpt,
) -> None:
    """Any robot: an arm along a joint trajectory (joint_trajectory, URDF limits) to --to."""
    _place(placement)
    from mobman.scenarios import any_robot as m

    words = [w for part in [to, *ctx.args] for w in part.replace(",", " ").split()]
    try:
        target = tuple(float(w) for w in words)
    except ValueError:
        typer.secho(f"error: --to takes numbers, got {' '.join(words)}", fg="red", err=True)
        raise typer.Exit(2) from None
    summary, data = _any_robot(
        lambda: m.run_trajectory(robot, target, group, settle_s=settle, log_dir=log_dir)
    )
    _finish(summary, data, m.plot, json_file, plot_dir, tag=f"{summary['robot']}_trajectory")


def _any_robot(run: Callable[[], tuple[dict[str, Any], Any]]) -> tuple[dict[str, Any], Any]:
    """Run a scenario on a robot file; a bad robot file or group is a clear error (exit 2)."""
    from mobman.errors import MobmanError

    try:
        return run()
    except (ValueError, MobmanError) as exc:
        typer.secho(f"error: {exc}", fg="red", err=True)
        raise typer.Exit(2) from None


def register(app: typer.Typer) -> None:
    """Add the ``scenario`` command group (identification comes from mobman.cli.ident_cmd)."""
    from mobman.cli.backstepping_set_cmd import register_scenario as register_backstepping_set
    from mobman.cli.ident_cmd import register_scenario

    register_scenario(scenario_app)
    register_backstepping_set(scenario_app)
    app.add_typer(scenario_app, name="scenario")


__all__ = ["register", "scenario_app"]
