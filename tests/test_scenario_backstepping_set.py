"""The hard goals of the seeded backstepping set (2–5 cm away with a 90–180° turn, behind, beside) each end within 2 cm and 2° in ground truth."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from mobman.scenarios.backstepping_set import DEFAULT_SEED, classify, generate_goals

pytestmark = pytest.mark.slow

#: The seeded subset run here (the whole set of 20 runs in ``mobman main``, job backstepping_set):
#: the three near goals with a large turn, a goal behind whose heading drifted 3.1° with Bullet's
#: cone friction, the beside goal that ended farthest (1.7 cm) and the goal with the largest
#: heading drift (3.25°) before the simulator's friction fix.
HARD = (0, 1, 2, 4, 8, 9)


def test_hard_goals_end_within_2_cm_and_2_deg(tmp_path: Path) -> None:
    """`mobman scenario backstepping_set --only …` (lockstep): every goal within 2 cm and 2° in ground truth, settled by the time bound, with both figures written."""
    goals = generate_goals(DEFAULT_SEED)
    assert {"near_large_heading", "behind", "beside"} <= set().union(
        *(classify(goals[i]) for i in HARD)
    )
    out = tmp_path / "set.json"
    argv = [
        sys.executable,
        "-m",
        "mobman.cli",
        "scenario",
        "backstepping_set",
        "--json",
        str(out),
        "--plot",
        str(tmp_path / "fig"),
        "--log-dir",
        str(tmp_path / "logs"),
    ]
    for i in HARD:
        argv += ["--only", str(i)]
    done = subprocess.run(
        argv, capture_output=True, text=True, timeout=900, cwd=Path(__file__).resolve().parents[1]
    )
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(out.read_text())
    assert summary["seed"] == DEFAULT_SEED and [g["index"] for g in summary["goals"]] == list(HARD)
    for g in summary["goals"]:
        assert g["status_ok"], g
        assert g["settled_time_s"] is not None and g["run_time_s"] <= g["time_bound_s"], g
        assert g["position_error_m"] < 0.02 and g["heading_error_rad"] < math.radians(2.0), g
    assert summary["all_ok"] and summary["max_position_error_m"] < 0.02
    assert (tmp_path / "fig" / "backstepping_set_paths.png").stat().st_size > 0
    assert (tmp_path / "fig" / "backstepping_set_errors.png").stat().st_size > 0
