"""A controller that raises in update: the safe command, an error status, and a host that lives on (over Zenoh)."""

from __future__ import annotations

import textwrap
import time
from pathlib import Path

import pytest

from mobman.msgs import (
    ActivityEvent,
    ControllerReport,
    ControllerStatus,
    HostListReply,
    JointEffortCommand,
    NameRequest,
    SimStats,
)
from mobman.scenarios.harness import TWIL_WHEELS, Stack, claims_for, twil_host

pytestmark = pytest.mark.slow

PLUGIN = Path(__file__).resolve().parent / "flaky_plugin.py"

CONFIG = textwrap.dedent(
    """
    controller_manager: {update_rate: 1000}
    flaky:
      type: test_flaky
      robot: twil
      host: twil_ctrl
      joints: [twil_wheel_right_joint, twil_wheel_left_joint]
      params: {fail_after_s: 0.01}
      active: true
    """
)


@pytest.mark.parametrize("placement", ["isolated", "colocated"])
def test_raising_controller_gets_safe_command_and_error_status(
    tmp_path: Path, placement: str
) -> None:
    """Before the fault it commands 1 N·m.

    After, zero efforts every tick, ok=False with the error, last_error set, a controller_error
    event, and the host (and, colocated, the simulator it runs in) still answers queries and ticks.
    """
    plugin = PLUGIN
    config = tmp_path / "controllers.yaml"
    config.write_text(CONFIG)
    host = twil_host("flaky", args=("--plugin", str(plugin), "--status-every", "1"), config=config)
    with Stack(
        "twil",
        [host],
        claims_for("flaky", TWIL_WHEELS),
        log_dir=tmp_path / "logs",
        placement=placement,
    ) as s:
        states = s.joint_states("twil")
        commands = s.collect(s.keys.effort_command("twil", "flaky"), JointEffortCommand)
        status = s.collect(s.keys.status("twil", "flaky"), ControllerStatus)
        events = s.collect(s.keys.activity("twil_ctrl"), ActivityEvent)
        time.sleep(0.2)
        s.step(50)
        time.sleep(0.3)
        cmds = commands.messages()
        assert [c.tick for c in cmds] == list(range(50))
        for c in cmds:
            expected = 1.0 if c.stamp_ns < 10_000_000 else 0.0
            assert c.effort == (expected, expected), c.tick
        failed = [m for m in status.messages() if not m.ok]
        assert failed and all("boom" in m.error for m in failed)
        report = s.call_host("twil_ctrl", "get_state", NameRequest(name="flaky"), ControllerReport)
        assert (
            report.controller.state == "active"
            and "RuntimeError: boom" in report.controller.last_error
        )
        assert report.timing.failed_updates == 40
        assert any(e.kind == "controller_error" for e in events.messages())
        s.step(10)  # the host lives on
        assert s.call_host("twil_ctrl", "list", None, HostListReply).tick == 59
        s.check_alive()
        # what the simulator applied: the controller's 1 N·m, then the safe command
        time.sleep(0.2)
        applied = {
            m.tick: m.effort[m.names.index("twil_wheel_right_joint")] for m in states.messages()
        }
        assert applied[5] == 1.0 and all(applied[k] == 0.0 for k in range(12, 60))
        assert s.call_sim("stats", None, SimStats).tick == 60
