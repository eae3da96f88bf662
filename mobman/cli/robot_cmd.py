"""``mobman robot inspect|init``: read a URDF and write the robot file that names its groups.

``inspect`` prints a URDF's joints (limits, efforts), links (masses), the groups
:mod:`mobman.description.inspect` proposes and the warnings (``--json``: one object with keys
``robot``, ``root_link``, ``total_mass_kg``, ``joints``, ``links``, ``proposal``, ``warnings``).
``init`` writes that proposal as a robot file (:mod:`mobman.description.robot_file`) to run with
``mobman up --robot FILE``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from mobman.cli.output import fail_with
from mobman.errors import MobmanError

if TYPE_CHECKING:  # imported where used: the command group loads without numpy
    from mobman.description.inspect import UrdfReport


def _limit(value: float) -> str:
    return f"{value:+.4g}" if math.isfinite(value) else "-"


def _print_report(report: UrdfReport) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from mobman.description.inspect import ArmProposal

    console = Console()
    joints = Table(title=f"{escape(report.robot)}: joints (root link {escape(report.root_link)})")
    for col, justify in (
        ("joint", "left"),
        ("type", "left"),
        ("parent → child", "left"),
        ("lower", "right"),
        ("upper", "right"),
        ("effort", "right"),
        ("velocity", "right"),
        ("group", "left"),
    ):
        joints.add_column(col, justify=justify)  # type: ignore[arg-type]
    for j in report.joints:
        movable = j.type != "fixed"
        joints.add_row(
            escape(j.name),
            j.type,
            escape(f"{j.parent} → {j.child}"),
            _limit(j.lower) if movable else "",
            _limit(j.upper) if movable else "",
            f"{j.effort:.4g}" if movable else "",
            f"{j.velocity:.4g}" if movable else "",
            escape(j.group),
            style=None if movable else "dim",
        )
    console.print(joints)
    links = Table(title=f"links: total mass {report.total_mass_kg:.4g} kg")
    links.add_column("link")
    links.add_column(escape("mass [kg]"), justify="right")
    links.add_column(escape("ixx, iyy, izz [kg·m²]"), justify="right")
    links.add_column("collision")
    for link in report.links:
        links.add_row(
            escape(link.name),
            f"{link.mass_kg:.4g}",
            ", ".join(f"{v:.3g}" for v in link.inertia_kgm2),
            "yes" if link.has_collision else "",
        )
    console.print(links)
    proposal = report.proposal
    console.print("[bold]proposed groups[/]" if proposal.groups else "[bold]no group found[/]")
    for g in proposal.groups:
        if isinstance(g, ArmProposal):
            console.print(
                f"  [cyan]{escape(g.name)}[/] (arm, {len(g.joints)} joints): "
                f"{escape(', '.join(g.joints))}; tool frame {escape(g.tool_frame)}"
            )
        else:
            console.print(
                f"  [cyan]{escape(g.name)}[/] (diff_drive): wheels right {escape(g.wheels[0])}, "
                f"left {escape(g.wheels[1])} ({g.track_m:.4g} m apart); casters "
                f"{escape(', '.join(g.casters)) or '-'}; passive {escape(', '.join(g.passive)) or '-'}"
            )
    if proposal.hold:
        console.print(
            "  held: " + escape(", ".join(f"{name} = {value:g}" for name, value in proposal.hold))
        )
    if report.warnings:
        console.print(f"[bold yellow]{len(report.warnings)} warning(s)[/]")
        for w in report.warnings:
            console.print(f"  [yellow]•[/] {escape(w)}")
    else:
        console.print("[green]no warnings[/]")


def register(app: typer.Typer) -> None:
    """Add the ``robot`` command group (``inspect``, ``init``)."""
    robot_app = typer.Typer(
        help="Robot descriptions: inspect a URDF, write a robot file for it.", no_args_is_help=True
    )
    app.add_typer(robot_app, name="robot")

    @robot_app.command("inspect")
    def inspect(
        urdf: Path = typer.Argument(..., help="The URDF file."),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Joints, limits, masses of a URDF, the joint groups it suggests and what to fix."""
        from mobman.description.inspect import inspect_urdf

        try:
            report = inspect_urdf(urdf)
        except MobmanError as exc:
            fail_with(exc, as_json)
        if as_json:
            typer.echo(json.dumps(report.as_dict()))
            return
        _print_report(report)

    @robot_app.command("init")
    def init(
        urdf: Path = typer.Argument(..., help="The URDF file."),
        output: Path = typer.Option(..., "--output", "-o", help="The robot file to write (.yaml)."),
        force: bool = typer.Option(False, "--force", help="Overwrite OUTPUT if it exists."),
    ) -> None:
        """Write the proposed robot file for a URDF (check it, then: mobman up --robot OUTPUT)."""
        import yaml

        from mobman.description.inspect import inspect_urdf, proposal_yaml
        from mobman.description.robot_file import ROBOT_FILE_SUFFIXES, robot_file_from_mapping

        if output.suffix not in ROBOT_FILE_SUFFIXES:
            typer.secho(
                f"error: {output} is not a .yaml file (fix: name the robot file robot.yaml)",
                fg="red",
                err=True,
            )
            raise typer.Exit(2)
        if output.exists() and not force:
            typer.secho(
                f"error: {output} exists (fix: pass --force to overwrite it, or choose another -o)",
                fg="red",
                err=True,
            )
            raise typer.Exit(2)
        try:
            report = inspect_urdf(urdf)
            text = proposal_yaml(report, urdf, output)
            # what mobman up will do with it: a proposal that does not load is a bug here
            robot = robot_file_from_mapping(yaml.safe_load(text), output.resolve())
        except MobmanError as exc:
            fail_with(exc, False)
        try:
            output.parent.mkdir(parents=True, exist_ok=True)
            output.write_text(text)
        except OSError as exc:
            typer.secho(f"error: cannot write {output}: {exc}", fg="red", err=True)
            raise typer.Exit(1) from None
        groups = ", ".join(
            f"{g.name} ({g.kind}, {len(g.state_joints)} joints)" for g in robot.groups.values()
        )
        typer.echo(
            f"wrote {output}: robot {robot.name}, groups {groups}, {len(robot.hold)} held joints"
        )
        for w in report.warnings:
            typer.secho(f"warning: {w}", fg="yellow", err=True)
        typer.echo(f"next: check the groups, then run: mobman up --robot {output}")
