"""The main job's payload and whole-robot adaptive rows (#18), on made-up summaries (no stack)."""

from __future__ import annotations

from mobman.scenarios import suite

GOOD_PAYLOAD = {
    "pushed": True,
    "pushes": 2,
    "pushed_to": ["wam_trajectory"],
    "failed_pushes": 0,
    "payload_mass_error_relative": 1e-6,
    "payload_com_error_m": 1e-6,
    "arm_tracking_error_rad": 0.0004,
    "arm_tracking_error_known_rad": 0.0004,
    "arm_tracking_error_ratio_identified_over_known": 1.0,
    "position_error_m": None,
    "heading_error_rad": None,
}


def _job(name: str) -> suite.Job:
    return next(j for j in suite.jobs() if j.name == name)


def test_main_job_runs_the_payload_and_whole_robot_adaptive_scenarios() -> None:
    """jobs() has payload_4kg, payload_twil_wam_4kg and adaptive_twil_wam (not in the quick set)."""
    wanted = {"payload_4kg", "payload_twil_wam_4kg", "adaptive_twil_wam"}
    assert wanted <= {j.name for j in suite.jobs()}
    assert not wanted & {j.name for j in suite.jobs(quick=True)}


def test_payload_rows_pass_on_targets_and_fail_on_a_miss() -> None:
    """Every payload row passes on a good summary; 6 % of mass error or 2x the known tracking fails its row."""
    check = _job("payload_4kg").check
    assert all(r.ok is not False for r in check(GOOD_PAYLOAD))
    bad = dict(GOOD_PAYLOAD, payload_mass_error_relative=0.06)
    assert [r.metric for r in check(bad) if r.ok is False] == ["payload mass error (relative)"]
    bad = dict(GOOD_PAYLOAD, arm_tracking_error_ratio_identified_over_known=2.0)
    assert [r.metric for r in check(bad) if r.ok is False] == [
        "arm tracking, identified / known payload"
    ]
    bad = dict(GOOD_PAYLOAD, pushed=False)
    assert any(r.ok is False for r in check(bad))


def test_whole_robot_adaptive_rows_follow_the_issue_targets() -> None:
    """adaptive/true within 1 ± 0.10, off/true > 1.03 and a chassis push pass; 1.2, 1.02 or no push fail their rows."""
    check = _job("adaptive_twil_wam").check
    runs = {
        "adaptive": {
            "pushed_to": ["twil_backstepping", "wam_trajectory"],
            "chassis_pushes": [{"chassis_mass_kg": 20.6}],
        }
    }
    good = {
        "runs": runs,
        "integral_error_ratio_adaptive_over_true": 1.02,
        "integral_error_ratio_off_over_true": 1.3,
    }
    assert all(r.ok for r in check(good))
    bad = dict(good, integral_error_ratio_adaptive_over_true=1.2)
    assert [r.ok for r in check(bad)] == [True, True, False, True]
    bad = dict(good, integral_error_ratio_off_over_true=1.02)
    assert [r.ok for r in check(bad)] == [True, True, True, False]
    bad = dict(good, runs={"adaptive": {**runs["adaptive"], "chassis_pushes": []}})
    assert [r.ok for r in check(bad)] == [True, False, True, True]
