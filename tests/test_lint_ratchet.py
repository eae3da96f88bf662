"""scripts/mypy_ratchet.py: the counts it compares and the verdicts it gives."""

from __future__ import annotations

import importlib.util
import sys
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def ratchet(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("mypy_ratchet", ROOT / "scripts/mypy_ratchet.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "BASELINE", tmp_path / "baseline.txt")
    return module


STRICT_OUT = "mobman/control/x.py:3: error: Missing type  [type-arg]\n"
REST_OUT = (
    "mobman/runtime/a.py:1: error: one  [misc]\n"
    "mobman/runtime/host/b.py:2:5: error: two  [misc]\n"
    "services/sim/c.py:9: error: three  [misc]\n"
    "services/sim/c.py:9: note: not an error\n"
    "mobman/models/m.py:4: error: strict package, counted by the strict run  [misc]\n"
)


def test_errors_are_counted_per_package(ratchet):
    """Errors count per mobman/<package> or services/<service>; notes and other runs' files do not."""
    assert ratchet.count_errors(REST_OUT, strict=False) == Counter(
        {"mobman/runtime": 2, "services/sim": 1}
    )
    assert ratchet.count_errors(STRICT_OUT, strict=True) == Counter({"strict:mobman/control": 1})


def _run(ratchet, monkeypatch, strict_out: str, out: str, argv: list[str]) -> int:
    outputs = iter([(1 if strict_out else 0, strict_out), (1, out)])
    monkeypatch.setattr(ratchet, "run_mypy", lambda args: next(outputs))
    monkeypatch.setattr(sys, "argv", ["mypy_ratchet.py", *argv])
    return ratchet.main()


def test_a_count_above_its_baseline_fails_and_below_passes(ratchet, monkeypatch, capsys):
    """One error more than the baseline fails; the same or fewer pass, fewer asking to lower it."""
    assert _run(ratchet, monkeypatch, "", REST_OUT, ["--update"]) == 0
    assert _run(ratchet, monkeypatch, "", REST_OUT, []) == 0
    more = REST_OUT + "services/sim/d.py:1: error: new  [misc]\n"
    assert _run(ratchet, monkeypatch, "", more, []) == 1
    assert "services/sim has 2 errors, baseline 1" in capsys.readouterr().err
    fewer = "mobman/runtime/a.py:1: error: one  [misc]\n"
    assert _run(ratchet, monkeypatch, "", fewer, []) == 0
    assert "lower the baseline" in capsys.readouterr().out


def test_a_strict_error_fails_without_a_baseline(ratchet, monkeypatch):
    """A mypy --strict error in a strict package fails when the baseline has none for it."""
    ratchet.BASELINE.write_text("mobman/runtime 2\nservices/sim 1\n")
    assert _run(ratchet, monkeypatch, STRICT_OUT, REST_OUT, []) == 1
