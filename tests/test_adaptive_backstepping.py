"""Acceptance of the adaptive loop (issue 6/9, thesis Fig. 75) in the simulator over Zenoh.

Three modes of :mod:`mobman.scenarios.adaptive` on one stack, with the same start (an identical
4 s identification phase from the same reset state), the same goal (1 m ahead, 0.5 m left, +90°
relative to the pose at the switch) and the same 10 s horizon: ``true`` (model K's), ``off``
(K5...K8 x 0.7, the direction that degrades the tracking) and ``adaptive`` (starts x 0.7;
services.ident + services.adapt push the identified K's). Tracking = ∫|e| dt of the ground-truth distance to the goal over the horizon.

"Measurably worse": the runs are deterministic (lockstep, same start state, asserted below), so
any difference is a property of the K's and not noise; the bar is set at 3 %, over a hundred
times what shifting the approach by one tick changes (1 ms × 1.1 m of about 6.3 m·s: 0.02 %). Measured: 5.5 %
(6.644 vs 6.299 m·s). The effect is small because a 30 % error on K7, K8 is an input-gain error
of the linearized plant, which backstepping's velocity loop (γ4 = γ5 = 1.2 /s) absorbs; K5, K6
are near zero on ``twil``. So that "within 10 % of the true run" cannot hold vacuously, the
adaptive run must also close at least three quarters of the off run's gap to the true run.
"""

from __future__ import annotations

import json

import pytest

from mobman.scenarios import adaptive

pytestmark = pytest.mark.slow

#: off / true ratio of ∫|e| dt that counts as measurably worse (deterministic runs).
WORSE = 1.03
#: |adaptive / true - 1| allowed (the issue's 10 %).
WITHIN = 0.10
#: Share of the off run's excess ∫|e| dt the adaptive run must remove.
RECOVERED = 0.75


@pytest.fixture(scope="module")
def result(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("adaptive")
    summary, _ = adaptive.run(world="twil", log_dir=d)
    brief = {
        m: {
            k: r[k]
            for k in (
                "iae_m_s",
                "final_position_error_m",
                "final_heading_error_rad",
                "pushes",
                "switch_pose_ground_truth",
                "lost_step_replies",
                "wall_s",
            )
        }
        for m, r in summary["runs"].items()
    }
    print(
        json.dumps(
            {
                "runs": brief,
                "off_over_true": summary["off_over_true"],
                "adaptive_over_true": summary["adaptive_over_true"],
            },
            indent=1,
        )
    )
    return summary


def test_every_mode_starts_the_approach_from_the_same_state(result: dict) -> None:
    """The identification phase is identical: the ground-truth pose at the switch is the same in all modes."""
    poses = [r["switch_pose_ground_truth"] for r in result["runs"].values()]
    assert all(max(abs(a - b) for a, b in zip(p, poses[0])) < 1e-6 for p in poses), poses
    assert len({r["approach_ticks"] for r in result["runs"].values()}) == 1


def test_k_30_percent_off_tracks_measurably_worse(result: dict) -> None:
    """With K5...K8 30 % off, ∫|e| dt over the horizon is more than 3 % above the true-K run."""
    assert result["off_over_true"] > WORSE, result["iae_m_s"]


def test_adaptive_loop_brings_tracking_back_within_10_percent(result: dict) -> None:
    """Starting 30 % off, the adaptive loop pushes K's and ∫|e| dt ends within 10 % of the true-K run."""
    run = result["runs"]["adaptive"]
    assert run["pushes"] and run["failed_pushes"] == 0, run["adapt_stats"]
    assert abs(result["adaptive_over_true"] - 1.0) <= WITHIN, result["iae_m_s"]


def test_adaptive_loop_removes_most_of_the_degradation(result: dict) -> None:
    """The adaptive run removes at least 75 % of the off run's excess ∫|e| dt over the true-K run."""
    excess_off = result["off_over_true"] - 1.0
    excess_adaptive = result["adaptive_over_true"] - 1.0
    assert excess_off > 0.0, result["iae_m_s"]
    assert excess_adaptive <= (1.0 - RECOVERED) * excess_off, result["iae_m_s"]


@pytest.fixture(scope="module")
def whole_robot(tmp_path_factory: pytest.TempPathFactory) -> dict:
    summary, _ = adaptive.run(world="twil_wam", log_dir=tmp_path_factory.mktemp("adaptive_wr"))
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=1, default=str))
    print(json.dumps(summary["runs"], indent=1, default=str))
    return summary


def test_whole_robot_pushes_the_payload_into_base_and_arm(whole_robot: dict) -> None:
    """On twil_wam the gate pushes the identified payload to twil_backstepping and wam_trajectory, none failing."""
    run = whole_robot["runs"]["adaptive"]
    assert {"twil_backstepping", "wam_trajectory"} <= set(run["pushed_to"]), run
    assert run["failed_pushes"] == 0
    assert run["payload_mass_pushed_kg"] == pytest.approx(
        whole_robot["payload_mass_true_kg"], rel=0.05
    )


def test_whole_robot_adaptive_within_10_percent_of_the_true_payload_run(whole_robot: dict) -> None:
    """With the arm moving, the adaptive run's ∫|e|dt is within 10 % of the run with the true payload."""
    ratio = whole_robot["integral_error_ratio_adaptive_over_true"]
    assert abs(ratio - 1.0) <= WITHIN, whole_robot["iae_m_s"]


def test_whole_robot_wrong_chassis_and_payload_is_worse(whole_robot: dict) -> None:
    """The chassis's mass and yaw inertia and the payload × 0.7 make ∫|e|dt measurably worse (deterministic runs)."""
    assert whole_robot["integral_error_ratio_off_over_true"] > WORSE, whole_robot["iae_m_s"]


def test_whole_robot_pushes_the_identified_chassis_into_the_base(whole_robot: dict) -> None:
    """The gate pushes a chassis mass within 5 % and a yaw inertia within 10 % of the URDF's to twil_backstepping.

    The inertia's bound is 10 %, not 5 %: the gate pushes once the relative standard deviation is
    under 3 % (adapt_base.yaml), and the pushed inertia was measured 3.6 %, 4.1 % and 6.3 % off
    depending on the tick the push lands on (the mass 0.3 %).
    """
    run = whole_robot["runs"]["adaptive"]
    assert run["chassis_pushes"], run["chassis_estimates"]
    last, true = run["chassis_pushes"][-1], whole_robot["chassis_true"]
    assert last["chassis_mass_kg"] == pytest.approx(true["chassis_mass_kg"], rel=0.05)
    assert last["chassis_inertia_kgm2"] == pytest.approx(true["chassis_inertia_kgm2"], rel=0.10)


def test_whole_robot_adaptive_removes_most_of_the_degradation(whole_robot: dict) -> None:
    """The adaptive run removes at least three quarters of the off run's excess ∫|e|dt over the true run (measured 93 %: the chassis pushed during the base's excitation drive)."""
    excess_off = whole_robot["integral_error_ratio_off_over_true"] - 1.0
    excess_adaptive = whole_robot["integral_error_ratio_adaptive_over_true"] - 1.0
    assert excess_adaptive <= (1.0 - RECOVERED) * excess_off, whole_robot["iae_m_s"]
