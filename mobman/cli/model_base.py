"""``mobman model twil|wmr``.

The Twil's physical parameters and K1...K8, and the mobility analysis of any wheeled base from a
wheel file (``mobman/data/robots/wheels/*.yaml``).
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from mobman.cli.output import fail_with
from mobman.errors import MobmanError
from mobman.resources import robot_file, robot_path

_DEFAULT_URDF = robot_file("twil.urdf")


def register(model_app: typer.Typer) -> None:
    """Add the ``twil`` and ``wmr`` commands to the ``mobman model`` group."""

    @model_app.command("twil")
    def twil(
        urdf: Path = typer.Option(
            _DEFAULT_URDF,
            "--urdf",
            help="URDF path, or a packaged robot file: twil.urdf, twil_wam.urdf.",
        ),
        arm: tuple[float, float, float, float, float, float, float] | None = typer.Option(
            None, "--arm", help="Arm joint angles Q1..Q7 [rad] (twil_wam.urdf; default zeros)."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Physical parameters read from the URDF and the (v, omega) model constants K1...K8."""
        from mobman.models.twil import twil_parameters_from_urdf

        urdf = robot_path(urdf)
        try:
            p = twil_parameters_from_urdf(urdf, list(arm) if arm else None)
        except MobmanError as exc:
            fail_with(exc, as_json)
            return
        data = {
            "urdf": str(urdf),
            "arm_q": list(arm) if arm else None,
            **p.as_dict(),
            "effective_mass_kg": p.effective_mass_kg,
            "effective_inertia_kgm2": p.effective_inertia_kgm2,
        }
        if as_json:
            typer.echo(json.dumps(data))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"Twil model from {urdf.name}")
        table.add_column("quantity")
        table.add_column("value", justify="right")
        for key, value in data.items():
            if key not in ("urdf", "arm_q"):
                table.add_row(key, f"{value:.10g}")
        Console().print(table)

    @model_app.command("wmr")
    def wmr(
        wheels: Path = typer.Option(
            ...,
            "--wheels",
            help="Wheel file (YAML/JSON): a path, or a packaged one, e.g. wheels/twil.yaml.",
        ),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Degree of mobility and steerability, class (Table 1) and Sigma of a wheeled base."""
        from mobman.models.wmr import load_base

        wheels = robot_path(wheels)
        try:
            base = load_base(wheels)
            cls = base.mobility()
            sigma = base.sigma()
        except MobmanError as exc:
            fail_with(exc, as_json)
            return
        data = {
            "wheels": str(wheels),
            "delta_m": cls.delta_m,
            "delta_s": cls.delta_s,
            "class": cls.label,
            "rank_c1_star": cls.rank_c1_star,
            "sigma": [[float(v) for v in row] for row in sigma],
        }
        if as_json:
            typer.echo(json.dumps(data))
            return
        from rich.console import Console

        con = Console()
        con.print(
            f"[bold]{wheels.name}[/]: class {cls.label}  (delta_m = {cls.delta_m}, delta_s = {cls.delta_s})"
        )
        con.print("Sigma =")
        for row in sigma:
            con.print("  [" + "  ".join(f"{v: .6g}" for v in row) + "]")
