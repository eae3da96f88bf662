"""The fault scenario (the WAM host SIGKILLed mid-motion) meets the main job's targets."""

from __future__ import annotations

import pytest

from mobman.scenarios import fault

pytestmark = pytest.mark.slow


def test_killed_host_is_detected_within_the_lease_and_the_fallback_holds_the_arm(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The supervisor reports the host lost within the lease (1 s of wall clock), the arm's interfaces are safe within the watchdog window (10 ticks), the backup's gravity hold takes over, and the arm drifts less than 0.05 rad."""
    summary, _ = fault.run(log_dir=tmp_path)
    assert summary["detection_s"] is not None and summary["detection_s"] <= 1.0, summary
    assert (
        summary["safe_command_latency_ticks"] is not None
        and summary["safe_command_latency_ticks"] <= 10
    ), summary
    assert summary["fallback_active"], summary
    assert summary["final_joint_drift_rad"] < 0.05, summary
