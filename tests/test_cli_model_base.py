"""``mobman model twil|wmr`` (mobman.cli.model_base) on a local Typer app."""

from __future__ import annotations

import json

import typer
from typer.testing import CliRunner

from mobman import ROBOTS_DIR
from mobman.cli.model_base import register
from mobman.models.twil import ARM_INITIAL_Q, twil_parameters_from_urdf

ROBOTS = ROBOTS_DIR


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)
    return app


def test_twil_json_prints_the_library_constants() -> None:
    """`twil --json --arm ...` prints the K's of twil_parameters_from_urdf for that arm pose."""
    urdf = ROBOTS / "twil_wam.urdf"
    args = ["twil", "--urdf", str(urdf), "--json", "--arm", *map(str, ARM_INITIAL_Q)]
    result = CliRunner().invoke(_app(), args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    p = twil_parameters_from_urdf(urdf, ARM_INITIAL_Q)
    assert all(data[f"K{i}"] == getattr(p, f"K{i}") for i in range(1, 9))


def test_wmr_json_reports_class() -> None:
    """`wmr --wheels car.yaml --json` reports class (1,1) and a 3 x 1 Sigma."""
    result = CliRunner().invoke(
        _app(), ["wmr", "--wheels", str(ROBOTS / "wheels" / "car.yaml"), "--json"]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["class"] == "(1,1)" and len(data["sigma"]) == 3 and len(data["sigma"][0]) == 1


def test_twil_human_readable_lists_k8() -> None:
    """The default (rich) output of `twil` names K8."""
    result = CliRunner().invoke(_app(), ["twil"])
    assert result.exit_code == 0, result.output
    assert "K8" in result.output


def test_bad_wheel_file_fails_with_hint() -> None:
    """A missing wheel file exits 1 with a JSON error carrying a hint."""
    result = CliRunner().invoke(_app(), ["wmr", "--wheels", "/nonexistent.yaml", "--json"])
    assert result.exit_code == 1
    assert json.loads(result.output)["hint"]
