"""The payload scenario over Zenoh: hidden 2 kg and 4 kg tool payloads with COM offsets, identified and pushed through the gated path."""

from __future__ import annotations

import numpy as np
import pytest

from mobman.scenarios import payload

pytestmark = pytest.mark.slow

KEYS = (
    "payload_mass_true_kg",
    "payload_mass_estimate_kg",
    "payload_com_error_m",
    "arm_tracking_error_rad",
    "position_error_m",
    "heading_error_rad",
)


CASES = {"2kg": (2.0, (0.05, 0.0, 0.0)), "4kg": (4.0, (0.05, 0.0, 0.03))}


@pytest.fixture(scope="module", params=list(CASES))
def summary(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> dict:
    mass, com = CASES[request.param]
    out, _ = payload.run(mass, com, log_dir=tmp_path_factory.mktemp("payload"))
    return out


def test_summary_has_the_issue_keys(summary: dict) -> None:
    """The summary carries every key issue 18 lists for payload."""
    assert all(k in summary for k in KEYS)


def test_identified_mass_within_5_percent(summary: dict) -> None:
    """The identified mass is within 5 % of the simulator's, and it was pushed."""
    mass = summary["payload_mass_true_kg"]
    assert summary["pushed"]
    assert abs(summary["payload_mass_estimate_kg"] - mass) < 0.05 * mass


def test_identified_com_within_1_cm(summary: dict) -> None:
    """The identified centre of mass is within 1 cm of the simulator's."""
    assert summary["payload_com_error_m"] < 0.01


def test_tracking_with_identified_payload_within_1_5x_known_and_under_0_01_rad(
    summary: dict,
) -> None:
    """With the identified payload the tracking error is <= 1.5x the known run's and < 0.01 rad."""
    err, known = summary["arm_tracking_error_rad"], summary["arm_tracking_error_known_rad"]
    assert np.isfinite(err) and err <= 1.5 * known and err < 0.01


def test_unknown_payload_tracks_measurably_worse(summary: dict) -> None:
    """Before the push (payload unknown) the tracking error is over 10x the identified run's."""
    assert summary["arm_tracking_error_unknown_rad"] > 10 * summary["arm_tracking_error_rad"]


def test_the_estimate_went_through_the_gated_adaptation_path(summary: dict) -> None:
    """services.adapt pushed the payload to the arm's controller, and no push failed."""
    assert "wam_trajectory" in summary["pushed_to"] and summary["pushes"] >= 1
    assert summary["failed_pushes"] == 0
