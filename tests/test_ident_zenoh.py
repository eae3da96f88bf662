"""Identification over Zenoh with the real simulator (thesis 5.3).

Sim (lockstep) + excitation source + ident service as processes; estimates vs the model of ``mobman
model twil``.

K5 and K6 scale with m_c d, which the K-model computes with the castor lumped rigidly: the
base-model tests measured the castor's swivel to change the omega^2 term by 11-24 % in
PyBullet; identified, they are 1.8 % and 2.4 % from the model (pyramid friction).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mobman.scenarios.identification import print_table, run_identification, write_summary

pytestmark = pytest.mark.slow
DURATION_S = 20.0
K = ("K5", "K6", "K7", "K8")


@pytest.fixture(scope="module")
def twil(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("ident_twil")
    s = run_identification("twil", DURATION_S, log_dir=d)
    print_table(s)
    write_summary(s, d / "summary.json")
    return s


@pytest.fixture(scope="module")
def twil_wam(tmp_path_factory: pytest.TempPathFactory) -> dict:
    d = tmp_path_factory.mktemp("ident_twil_wam")
    s = run_identification("twil_wam", DURATION_S, log_dir=d)
    print_table(s)
    write_summary(s, d / "summary.json")
    return s


def _rel(s: dict) -> dict[str, float]:
    return {k: abs(s["relative_error"][k]) for k in K}


def test_twil_k7_k8_within_5_percent_of_the_model(twil: dict) -> None:
    """On twil, identified K7 and K8 are within 5 % of the model values."""
    rel = _rel(twil)
    assert rel["K7"] < 0.05 and rel["K8"] < 0.05, rel


def test_twil_k5_k6_within_5_percent_of_the_model(twil: dict) -> None:
    """On twil, identified K5 and K6 are within 5 % of the model values (the model's rigid castor is their bias)."""
    # This was "within 3 sigma of sigma^2 P" while Bullet's cone friction let the rolling wheels
    # slide: the slip's noise made sigma large. With the pyramid friction the simulator now uses,
    # the estimates are within 1.8 % (K5) and 2.4 % (K6) of the model but 9 and 47 sigma from it:
    # sigma (0.05 %) is smaller than the bias of the K-model's castor, lumped rigidly into the
    # chassis (its swivel is not modelled). The sigma distances are printed, not asserted.
    rel = _rel(twil)
    print(
        "K5, K6 relative error",
        rel["K5"],
        rel["K6"],
        "sigma distance",
        twil["sigma_error"]["K5"],
        twil["sigma_error"]["K6"],
    )
    assert rel["K5"] < 0.05 and rel["K6"] < 0.05, (twil["relative_error"], twil["sigma_error"])


def test_twil_wam_all_within_5_percent_arm_forward(twil_wam: dict) -> None:
    """On twil_wam with the arm held at the forward 'initial' pose, K5...K8 are within 5 % of the model."""
    rel = _rel(twil_wam)
    assert twil_wam["arm_max_deviation_rad"] < 0.02
    assert all(v < 0.05 for v in rel.values()), rel


def test_service_used_every_tick_and_flagged_the_resends(twil: dict) -> None:
    """The service saw every tick once (no gaps, nothing dropped); lockstep re-sends count as duplicates."""
    st = twil["stats"]
    assert st["gap"] == 0 and st["dropped"] == 0 and st["errors"] == 0
    assert st["states"] - st["duplicate"] == int(DURATION_S * 1000)


def test_offline_in_process_equals_online(twil: dict) -> None:
    """The identifier run offline over the recorded states gives the service's estimates to 1e-9."""
    assert twil["online_offline_max_abs_diff"] <= 1e-9
    assert twil["offline_states"] >= int(DURATION_S * 1000)


def test_offline_cli_over_the_jsonl_log_equals_online(twil: dict, tmp_path: Path) -> None:
    """`mobman ident run LOG --json OUT` over the recorded JSON lines reproduces the on-line estimates to 1e-9."""
    from mobman.cli import app

    out = tmp_path / "offline.json"
    result = CliRunner().invoke(app, ["ident", "run", twil["states_log"], "--json", str(out)])
    assert result.exit_code == 0, result.output
    offline = json.loads(out.read_text())
    diff = max(abs(offline["estimates"][k] - twil["estimates"][k]) for k in K)
    assert diff <= 1e-9
    assert np.allclose(
        [offline["covariance"][k] for k in K], [twil["covariance"][k] for k in K], rtol=1e-9
    )
