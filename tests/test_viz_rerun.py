"""Headless .rrd from a recording: `rerun rrd verify` passes and the robot, path and effort entities are there."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from mobman.viz.convert import mcap_to_rrd
from tests.record_helpers import record_open_loop

RERUN = Path(sys.executable).parent / "rerun"


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("viz")
    record_open_loop(tmp, 800, tmp / "run.mcap")
    out = tmp / "run.rrd"
    counts = mcap_to_rrd(tmp / "run.mcap", out)
    assert counts["mobman.JointState"] >= 800
    return out


def _rerun() -> str:
    exe = str(RERUN) if RERUN.exists() else shutil.which("rerun")
    assert exe, "rerun CLI not found"
    return exe


def test_rrd_verifies(rrd: Path) -> None:
    """`rerun rrd verify` reports the file verified."""
    done = subprocess.run(
        [_rerun(), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and "1 file verified" in done.stdout + done.stderr, (
        done.stdout + done.stderr
    )


def test_rrd_has_robot_path_and_efforts(rrd: Path) -> None:
    """The robot's URDF geometry, its joint/base transforms, the x–y path and the effort series are logged."""
    done = subprocess.run(
        [_rerun(), "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120
    )
    text = done.stdout
    for entity in (
        "/twil/visual_geometries/twil_base_link",
        "/transforms/base",
        "/transforms/twil_wheel_left_joint",
        "/path/ground_truth",
        "/efforts/twil/twil_wheel_left_joint",
        "/commands/player/twil_wheel_left_joint",
    ):
        assert f" - {entity}" in text, entity
