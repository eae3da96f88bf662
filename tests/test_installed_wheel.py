"""The wheel, installed in a fresh virtual environment outside the checkout, runs on its own data.

The wheel is built from a copy of the checkout's sources without build isolation (no network: setuptools and wheel
come from the ``test`` extra). The new environment gets the wheel with ``--no-deps --no-index``;
its third-party dependencies come from the current environment's site-packages through a
``.pth`` file that adds that folder (and re-runs that folder's own ``.pth`` files, except the one
of the editable mobman install), so the only mobman it can import is the installed wheel's.
Every command runs with a temporary working directory and no ``PYTHONPATH``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def _dependency_pth(site_packages: Path) -> str:
    """``.pth`` text that makes ``site_packages`` importable without its editable mobman."""
    lines = [str(site_packages)]
    for pth in sorted(site_packages.glob("*.pth")):
        if pth.name.startswith("__editable__") or "mobman" in pth.name:
            continue
        for line in pth.read_text().splitlines():
            if line.startswith(("import ", "import\t")):
                lines.append(line)
            elif line.strip() and not line.startswith("#"):
                lines.append(str(site_packages / line.strip()))
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Build the wheel, install it in a new venv outside the checkout; the venv's paths."""
    base = tmp_path_factory.mktemp("installed_wheel")
    assert ROOT not in base.parents, "the environment must be outside the checkout"
    # A copy of the sources, so setuptools' build/ folder (stale files of earlier builds) and
    # the checkout's egg-info play no part; the data symlink (docker-compose.yml) is followed.
    source = base / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md", "docker-compose.yml"):
        shutil.copy(ROOT / name, source / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("mobman", "services"):
        shutil.copytree(ROOT / name, source / name, ignore=ignore)
    wheels = base / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
        + ["--no-index", "-w", str(wheels), str(source)],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    )
    (wheel,) = wheels.glob("mobman-*.whl")
    env_dir = base / "venv"
    venv.EnvBuilder(with_pip=True, clear=True).create(env_dir)
    python = env_dir / "bin" / "python"
    purelib = Path(
        subprocess.check_output(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            text=True,
        ).strip()
    )
    subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    )
    # After the install: pip must not see the current environment's mobman as installed.
    current = Path(sysconfig.get_paths()["purelib"])
    assert current.is_dir()
    (purelib / "_mobman_test_dependencies.pth").write_text(_dependency_pth(current))
    work = base / "elsewhere"
    work.mkdir()
    return {"python": python, "mobman": env_dir / "bin" / "mobman", "venv": env_dir, "cwd": work}


def _run(installed: dict[str, Path], *argv: str, timeout_s: float = 120) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{installed['venv'] / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    done = subprocess.run(
        list(argv), cwd=installed["cwd"], env=env, capture_output=True, text=True, timeout=timeout_s
    )
    assert done.returncode == 0, f"{argv} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def test_mobman_and_its_data_come_from_the_new_environment(installed: dict[str, Path]) -> None:
    """Mobman, its robots, config and schemas resolve inside the new venv, not in the checkout."""
    out = _run(
        installed,
        str(installed["python"]),
        "-c",
        "import json, mobman, services, mobman.resources as r; print(json.dumps([mobman.__file__,"
        " services.__file__, str(r.robot_file('twil_wam.urdf')), str(r.config_file("
        "'controllers.yaml')), str(r.schema_file('mobman.JointState.json')),"
        " str(r.data_dir() / 'docker-compose.yml')]))",
    )
    paths = [Path(p) for p in json.loads(out)]
    venv_dir = installed["venv"].resolve()
    for path in paths:
        assert venv_dir in path.resolve().parents, path
        assert ROOT not in path.resolve().parents, path
        assert path.is_file(), path


def test_model_twil_json(installed: dict[str, Path]) -> None:
    """``mobman model twil --json`` reads the packaged twil.urdf and prints K1…K8 (K1 > 0)."""
    data = json.loads(_run(installed, str(installed["mobman"]), "model", "twil", "--json"))
    assert Path(data["urdf"]).name == "twil.urdf"
    assert installed["venv"].resolve() in Path(data["urdf"]).resolve().parents
    assert data["radius_m"] == pytest.approx(0.1)
    assert all(f"K{i}" in data for i in range(1, 9)) and data["K1"] > 0


def test_sim_help(installed: dict[str, Path]) -> None:
    """``mobman sim --world twil --help`` prints the simulator's usage."""
    out = _run(installed, str(installed["mobman"]), "sim", "--world", "twil", "--help")
    assert "Usage: mobman sim" in out and "--mode" in out


def test_open_loop_scenario_in_lockstep(installed: dict[str, Path]) -> None:
    """A short lockstep open-loop scenario: all cases move forward, left and right steps turn oppositely."""
    summary_path = installed["cwd"] / "open_loop.json"
    _run(
        installed,
        str(installed["mobman"]),
        "scenario",
        "open_loop",
        "--duration",
        "0.6",
        "--delay",
        "0.2",
        "--json",
        str(summary_path),
        timeout_s=300,
    )
    summary = json.loads(summary_path.read_text())
    assert summary["scenario"] == "open_loop" and summary["duration_s"] == 0.6
    left, right, both = (
        summary["left"]["final_u"],
        summary["right"]["final_u"],
        summary["both"]["final_u"],
    )
    assert left[0] > 0 and right[0] > 0 and both[0] > 0
    assert left[1] * right[1] < 0
