"""mobman.control stays pure: no zenoh, pybullet or rerun."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def test_control_imports_no_io_library() -> None:
    """Importing every control module loads none of zenoh, pybullet, rerun."""
    code = (
        "import sys, mobman.control.builtin, mobman.control.config;"
        "bad = [m for m in ('zenoh', 'pybullet', 'rerun') if m in sys.modules];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert out.returncode == 0, out.stdout + out.stderr
