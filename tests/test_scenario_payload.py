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


MOBILE_CASES = {"1kg": (1.0, (0.05, 0.0, 0.03)), "4kg": (4.0, (0.05, 0.0, 0.03))}


@pytest.fixture(scope="module", params=list(MOBILE_CASES))
def mobile_summary(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> dict:
    """One twil_wam run per payload of 1-4 kg (COM (0.05, 0, 0.03) m), hidden and known."""
    mass, com = MOBILE_CASES[request.param]
    out, _ = payload.run(
        mass, com, world="twil_wam", log_dir=tmp_path_factory.mktemp("payload_twil")
    )
    return out


def test_twil_wam_base_goal_within_2_cm_and_2_degrees(mobile_summary: dict) -> None:
    """On twil_wam the base ends within 2 cm and 2 deg of its goal in ground truth, the payload identified."""
    assert mobile_summary["position_error_m"] < 0.02
    assert mobile_summary["heading_error_rad"] < np.radians(2.0)


def test_twil_wam_base_goal_with_known_payload_within_2_cm_and_2_degrees(
    mobile_summary: dict,
) -> None:
    """On twil_wam the base ends within 2 cm and 2 deg of its goal when the payload is known."""
    assert mobile_summary["position_error_known_m"] < 0.02
    assert mobile_summary["heading_error_known_rad"] < np.radians(2.0)


def test_twil_wam_identified_payload_within_5_percent_and_1_cm(mobile_summary: dict) -> None:
    """On twil_wam the payload is identified within 5 % (mass) and 1 cm (COM) and pushed."""
    mass = mobile_summary["payload_mass_true_kg"]
    assert mobile_summary["pushed"]
    assert abs(mobile_summary["payload_mass_estimate_kg"] - mass) < 0.05 * mass
    assert mobile_summary["payload_com_error_m"] < 0.01


def test_twil_wam_tracking_with_the_identified_payload_under_0_01_rad(mobile_summary: dict) -> None:
    """On twil_wam the arm tracks the measured pass within 0.01 rad with the identified payload."""
    assert mobile_summary["arm_tracking_error_rad"] < 0.01


def test_twil_wam_tracking_with_the_identified_payload_within_1_5x_known(
    mobile_summary: dict,
) -> None:
    """On twil_wam the tracking error with the identified payload is within 1.5x that of the run that knows it."""
    assert mobile_summary["arm_tracking_error_ratio_identified_over_known"] <= 1.5


def test_carry_pose_keeps_the_centre_of_mass_behind_the_axle() -> None:
    """In CARRY the robot's COM is >= 10 cm behind the wheel axle for 0-4 kg; at START 4 kg brings it under 2 cm."""
    from mobman.models.whole_body_dynamics import WholeBodyModel
    from mobman.resources import robot_file

    model = WholeBodyModel(str(robot_file("twil_wam.urdf")))

    def behind_axle_m(mass_kg: float, q: tuple[float, ...]) -> float:
        m = model.with_payload(mass_kg, (0.05, 0.0, 0.03)) if mass_kg > 0 else model
        k = m.base_constants(np.array(q))
        return -k.mass_com_x_kgm / k.effective_mass_kg

    assert all(behind_axle_m(m, payload.CARRY) >= 0.10 for m in (0.0, 1.0, 2.0, 4.0))
    assert behind_axle_m(4.0, payload.START) < 0.02
