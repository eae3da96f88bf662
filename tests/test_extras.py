"""Optional parts: without the viz extra (rerun-sdk), the Rerun commands fail with one clear line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mobman.errors import MobmanError
from mobman.extras import EXTRAS, missing_extra

ROOT = Path(__file__).resolve().parents[1]
#: Python prelude that makes ``rerun`` unimportable (as when the extra is not installed).
NO_RERUN = "import sys; sys.modules['rerun'] = None; sys.modules['rerun.blueprint'] = None; "


def _python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", NO_RERUN + code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_missing_extra_names_the_pip_command():
    """The error of a missing extra is a MobmanError that names the module and the pip command."""
    error = missing_extra(ModuleNotFoundError("No module named 'rerun'", name="rerun"), "viz")
    assert isinstance(error, MobmanError) and "'rerun'" in str(error)
    assert "pip install 'mobman[viz]'" in str(error) and "rerun-sdk" in str(error)
    assert set(EXTRAS) == {"viz", "foxglove"}


@pytest.mark.parametrize(
    "module",
    ["mobman.viz.rerun_log", "mobman.viz.blueprint", "mobman.viz.convert", "mobman.viz.live"],
)
def test_rerun_modules_raise_missing_extra_without_rerun(module: str):
    """Importing a Rerun module without rerun-sdk raises MissingExtra with the pip hint."""
    done = _python(
        f"from mobman.extras import MissingExtra\n"
        f"try:\n    import {module}\nexcept MissingExtra as exc:\n    print('MISSING', exc)\n"
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("MISSING") and "pip install 'mobman[viz]'" in done.stdout


def test_bag_to_rerun_cli_says_which_extra(tmp_path: Path):
    """``mobman bag to-rerun`` without rerun-sdk exits 1 with the pip command, no traceback."""
    done = _python(
        "from mobman.cli import main; "
        f"sys.argv = ['mobman', 'bag', 'to-rerun', {str(tmp_path / 'x.mcap')!r}, '-o', "
        f"{str(tmp_path / 'x.rrd')!r}]; main()"
    )
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert "pip install 'mobman[viz]'" in done.stderr and "Traceback" not in done.stderr


def test_models_scenarios_and_services_import_without_rerun():
    """The CLI, the scenarios, the recorder and the services import without rerun-sdk."""
    done = _python(
        "import mobman.cli, mobman.scenarios.open_loop, mobman.record.recorder, services.sim, "
        "services.supervisor, mobman.viz.plots; print('ok')"
    )
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
