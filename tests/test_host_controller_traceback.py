"""A controller that raises in update.

The host logs the traceback once per failure streak and sends the safe command (in-process: one bus,
the host stepped directly).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path

import pytest

from mobman.bus import Bus, BusConfig
from mobman.models.twil import WHEEL_JOINTS
from mobman.msgs import JointEffortCommand, JointState
from mobman.runtime.host import ControllerHost, HostConfig
from mobman.runtime.launch import free_port

WHEELS = WHEEL_JOINTS
CONFIG = """
controller_manager:
  update_rate: 1000
base:
  type: effort_forward
  robot: twil
  host: twil_ctrl
  joints: [twil_wheel_right_joint, twil_wheel_left_joint]
  active: true
"""


@pytest.fixture
def host(tmp_path: Path) -> Iterator[tuple[ControllerHost, list[JointEffortCommand]]]:
    (tmp_path / "controllers.yaml").write_text(CONFIG)
    bus = Bus(
        BusConfig(
            mode="peer",
            listen=(f"tcp/127.0.0.1:{free_port()}",),
            multicast=False,
            prefix=f"tb{free_port()}",
        )
    )
    sent: list[JointEffortCommand] = []
    config = HostConfig(
        host_name="twil_ctrl",
        robot="twil",
        controllers_file=tmp_path / "controllers.yaml",
        odometry=False,
        activate=("base",),
    )
    h = ControllerHost(config, bus, command_sink=sent.append)
    try:
        yield h, sent
    finally:
        h.close()
        bus.close()


def state(tick: int) -> JointState:
    z = (0.0, 0.0)
    return JointState(
        robot="twil",
        tick=tick,
        stamp_ns=tick * 1_000_000,
        names=WHEELS,
        position=z,
        velocity=z,
        effort=z,
    )


def test_a_raising_update_logs_its_traceback_once_and_sends_zero(
    host, caplog: pytest.LogCaptureFixture
) -> None:  # type: ignore[no-untyped-def]
    """The first of three raising updates logs an ERROR with the exception's traceback; all three send zero effort."""
    h, sent = host
    h.step(state(1))
    controller = h.slots["base"].controller

    def update(*args, **kwargs):  # type: ignore[no-untyped-def]
        raise ZeroDivisionError("a bug in the controller")

    controller.update = update  # type: ignore[method-assign]
    with caplog.at_level(logging.ERROR):
        for tick in (2, 3, 4):
            h.step(state(tick))
    records = [r for r in caplog.records if "raised in update" in r.getMessage()]
    assert len(records) == 1 and records[0].exc_info is not None
    assert records[0].exc_info[0] is ZeroDivisionError and "a bug in the controller" in caplog.text
    assert "Traceback" in caplog.text
    assert [c.effort for c in sent if c.tick >= 2] == [(0.0, 0.0)] * 3
