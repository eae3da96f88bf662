"""``mobman model wam fk|ik``: WAM forward and inverse kinematics from the command line.

Poses are those of the tool (DH frame 7) in the shoulder frame 0 (``--mount`` for fk: in the
mount frame, eq. 131). Negative numbers may be given directly (``fk 0 -2 0 3.1 0 0 0``).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import typer
from numpy.typing import NDArray

from mobman.cli.output import fail_with
from mobman.errors import MobmanError

_NUMBERS_OK = {"ignore_unknown_options": True}  # lets "-2.0" through as an argument


def _pose_dict(pose: NDArray[np.float64]) -> dict[str, Any]:
    from scipy.spatial.transform import Rotation

    quaternion_xyzw = Rotation.from_matrix(pose[:3, :3]).as_quat()
    if quaternion_xyzw[3] < 0.0:
        quaternion_xyzw = -quaternion_xyzw
    return {
        "position_m": [float(v) for v in pose[:3, 3]],
        "quaternion_xyzw": [float(v) for v in quaternion_xyzw],
        "rotation": [[float(v) for v in row] for row in pose[:3, :3]],
    }


def _floats(values: list[str], count: int, what: str) -> NDArray[np.float64]:
    if len(values) != count:
        raise typer.BadParameter(f"expected {count} numbers ({what}), got {len(values)}")
    try:
        return np.array([float(v) for v in values])
    except ValueError as exc:
        raise typer.BadParameter(f"{what}: {exc}") from exc


def register(model_app: typer.Typer) -> None:
    """Add the ``wam`` sub-app (``fk``, ``ik``) to the ``mobman model`` group."""
    wam_app = typer.Typer(help="Barrett WAM kinematics (DH, thesis §2.3).", no_args_is_help=True)
    model_app.add_typer(wam_app, name="wam")

    @wam_app.command("fk", context_settings=_NUMBERS_OK)
    def fk(
        q: list[str] = typer.Argument(..., metavar="Q1 .. Q7", help="Joint angles [rad]."),
        d7: float = typer.Option(
            0.06, "--d7", help="Tool offset d7 [m] (0.06 thesis, 0.0609 libbarrett)."
        ),
        mount: bool = typer.Option(
            False, "--mount", help="Pose in the mount frame instead of the shoulder frame 0."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Tool pose for joint angles Q1..Q7: position, quaternion (x y z w) and rotation matrix."""
        from mobman.models import wam

        joints = _floats(q, 7, "joint angles Q1..Q7")
        pose = (
            wam.forward_kinematics_in_mount(joints, d7)
            if mount
            else wam.forward_kinematics(joints, d7)
        )
        frame = "mount" if mount else "shoulder"
        result = {"frame": frame, "d7_m": d7, "q_rad": joints.tolist(), **_pose_dict(pose)}
        beyond = (joints < wam.POSITION_LOWER_RAD) | (joints > wam.POSITION_UPPER_RAD)
        outside = [wam.JOINT_NAMES[i] for i in np.flatnonzero(beyond)]
        result["outside_limits"] = outside
        if as_json:
            typer.echo(json.dumps(result))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(
            title=f"WAM tool pose in the {frame} frame (d7 = {d7:g} m)", show_header=False
        )
        table.add_row("position [m]", "  ".join(f"{v:+.6f}" for v in result["position_m"]))
        table.add_row("quaternion xyzw", "  ".join(f"{v:+.6f}" for v in result["quaternion_xyzw"]))
        for i, row in enumerate(result["rotation"]):
            table.add_row("rotation" if i == 0 else "", "  ".join(f"{v:+.6f}" for v in row))
        console = Console()
        console.print(table)
        if outside:
            console.print(f"[yellow]outside the joint limits: {', '.join(outside)}[/yellow]")

    @wam_app.command("ik", context_settings=_NUMBERS_OK)
    def ik(
        pose: list[str] = typer.Argument(
            ..., metavar="X Y Z QX QY QZ QW", help="Tool pose in the shoulder frame 0 [m]."
        ),
        phi: float | None = typer.Option(
            None, "--phi", help="Arm angle [rad] (default: the IK's reference)."
        ),
        d7: float = typer.Option(0.06, "--d7", help="Tool offset d7 [m]."),
        all_solutions: bool = typer.Option(
            False, "--all", help="Also list solutions outside the joint limits."
        ),
        as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
    ) -> None:
        """Joint solutions placing the tool at X Y Z with orientation QX QY QZ QW (thesis §2.3.3)."""
        from scipy.spatial.transform import Rotation

        from mobman.errors import ModelError
        from mobman.models import wam
        from mobman.models.wam_ik import inverse_kinematics

        values = _floats(pose, 7, "X Y Z QX QY QZ QW")
        quaternion = values[3:]
        norm = float(np.linalg.norm(quaternion))
        if not np.isfinite(norm) or norm < 1e-9:
            fail_with(
                ModelError("quaternion has zero length", hint="give a unit quaternion QX QY QZ QW"),
                as_json,
            )
        target = np.eye(4)
        target[:3, :3] = Rotation.from_quat(quaternion / norm).as_matrix()
        target[:3, 3] = values[:3]
        try:
            solutions = inverse_kinematics(target, phi=phi, d7=d7, within_limits=not all_solutions)
        except MobmanError as error:
            fail_with(error, as_json)
            return
        errors = [float(np.abs(wam.forward_kinematics(s, d7) - target).max()) for s in solutions]
        result = {
            "d7_m": d7,
            "phi_rad": phi,
            "solutions_rad": [[float(v) for v in s] for s in solutions],
            "fk_max_error": errors,
        }
        if as_json:
            typer.echo(json.dumps(result))
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(
            title=f"WAM IK: {len(solutions)} solution(s)"
            + (f", phi = {phi:g} rad" if phi is not None else "")
        )
        table.add_column("#")
        for name in wam.JOINT_NAMES:
            table.add_column(name.removeprefix("wam_"), justify="right")
        table.add_column("FK error", justify="right")
        for i, (solution, fk_error) in enumerate(zip(solutions, errors)):
            table.add_row(str(i), *(f"{v:+.4f}" for v in solution), f"{fk_error:.1e}")
        Console().print(table)
