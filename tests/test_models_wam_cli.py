"""``mobman model wam fk|ik`` (mobman.cli.model_wam) on a local Typer app."""

from __future__ import annotations

import json
import sys
import types

import numpy as np
import pytest
import typer
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from mobman.cli.model_wam import register
from mobman.errors import UnreachableError
from mobman.models import wam


@pytest.fixture(scope="module")
def app() -> typer.Typer:
    model_app = typer.Typer()
    register(model_app)
    return model_app


def _args(values: np.ndarray) -> list[str]:
    return [repr(float(v)) for v in values]


def _pose_args(pose: np.ndarray) -> list[str]:
    return _args(np.concatenate([pose[:3, 3], Rotation.from_matrix(pose[:3, :3]).as_quat()]))


def test_fk_json_matches_forward_kinematics(app: typer.Typer) -> None:
    """Fk --json prints the DH tool position, rotation and an equivalent xyzw quaternion."""
    q = np.random.default_rng(1234).uniform(wam.POSITION_LOWER_RAD, wam.POSITION_UPPER_RAD)
    result = CliRunner().invoke(app, ["wam", "fk", *_args(q), "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    pose = wam.forward_kinematics(q)
    np.testing.assert_allclose(payload["position_m"], pose[:3, 3], atol=1e-12)
    np.testing.assert_allclose(payload["rotation"], pose[:3, :3], atol=1e-12)
    np.testing.assert_allclose(
        Rotation.from_quat(payload["quaternion_xyzw"]).as_matrix(), pose[:3, :3], atol=1e-12
    )
    assert payload["outside_limits"] == []


def test_fk_options_d7_and_mount(app: typer.Typer) -> None:
    """Fk --d7 0.0609 --mount gives the libbarrett tool pose in the mount frame."""
    q = wam.INITIAL
    result = CliRunner().invoke(
        app, ["wam", "fk", *_args(q), "--d7", "0.0609", "--mount", "--json"]
    )
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["frame"] == "mount"
    np.testing.assert_allclose(
        payload["position_m"], wam.forward_kinematics_in_mount(q, 0.0609)[:3, 3], atol=1e-12
    )


def test_fk_human_output_names_the_pose(app: typer.Typer) -> None:
    """Fk without --json prints a table with position, quaternion and rotation rows."""
    result = CliRunner().invoke(app, ["wam", "fk", "0", "-2", "0", "3.1", "0", "0", "0"])
    assert result.exit_code == 0, result.output
    for word in ("position", "quaternion", "rotation"):
        assert word in result.output


def test_fk_rejects_wrong_number_of_angles(app: typer.Typer) -> None:
    """Fk with 6 angles exits with a usage error."""
    result = CliRunner().invoke(app, ["wam", "fk", "0", "0", "0", "0", "0", "0"])
    assert result.exit_code == 2


def test_ik_solutions_reach_the_pose(app: typer.Typer) -> None:
    """Ik --json on the FK pose of a random q returns solutions whose DH FK is that pose."""
    from mobman.models import wam_ik

    q = np.random.default_rng(1234).uniform(
        0.5 * wam.POSITION_LOWER_RAD, 0.5 * wam.POSITION_UPPER_RAD
    )
    pose = wam.forward_kinematics(q)
    phi = wam_ik.arm_angle(q)
    result = CliRunner().invoke(app, ["wam", "ik", *_pose_args(pose), "--phi", repr(phi), "--json"])
    assert result.exit_code == 0, result.output
    solutions = json.loads(result.output)["solutions_rad"]
    assert solutions
    for solution in solutions:
        np.testing.assert_allclose(wam.forward_kinematics(np.array(solution)), pose, atol=1e-8)


def test_ik_passes_arguments_and_reports_unreachable(
    app: typer.Typer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ik forwards the pose, phi and d7 to inverse_kinematics and turns UnreachableError into exit 1 + JSON."""
    calls: list[tuple[np.ndarray, float | None, float, bool]] = []

    def fake_inverse_kinematics(
        T_tool_in_shoulder: np.ndarray,
        phi: float | None = None,
        d7: float = 0.06,
        within_limits: bool = True,
    ) -> list[np.ndarray]:
        calls.append((T_tool_in_shoulder, phi, d7, within_limits))
        raise UnreachableError("too far", hint="come closer")

    fake = types.ModuleType("mobman.models.wam_ik")
    fake.inverse_kinematics = fake_inverse_kinematics  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "mobman.models.wam_ik", fake)
    result = CliRunner().invoke(
        app,
        [
            "wam",
            "ik",
            "0.1",
            "-0.2",
            "0.3",
            "0",
            "0",
            "0",
            "2",
            "--phi",
            "0.5",
            "--d7",
            "0.0609",
            "--all",
            "--json",
        ],
    )
    assert result.exit_code == 1
    assert json.loads(result.output) == {"error": "too far", "hint": "come closer"}
    target, phi, d7, within_limits = calls[0]
    np.testing.assert_allclose(
        target, [[1, 0, 0, 0.1], [0, 1, 0, -0.2], [0, 0, 1, 0.3], [0, 0, 0, 1]], atol=1e-15
    )
    assert (phi, d7, within_limits) == (0.5, 0.0609, False)
