"""Third-party plugins through entry points: ``mobman.controllers`` and ``mobman.backends``.

Two tiny distributions are written and installed with pip into temporary folders, offline
(``--no-build-isolation --no-deps --no-index``: setuptools comes from the current environment),
as a third party would ship them: ``mobman-hello`` (a controller type ``hello_effort`` and a
backend ``hello_model``) and ``brokenplugins`` (entry points that cannot load, and one whose
class says another type name). Each check runs
in processes whose ``PYTHONPATH`` holds such a folder, so this process's registries are untouched.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import pytest

from mobman.runtime.launch import bus_args
from mobman.scenarios.harness import twil_host
from tests.supervisor_stack import SupervisedStack

ROOT = Path(__file__).resolve().parents[1]

HELLO_PYPROJECT = """\
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "mobman-hello"
version = "0.1.0"

[tool.setuptools]
py-modules = ["mobman_hello"]

[project.entry-points."mobman.controllers"]
hello_effort = "mobman_hello:HelloController"

[project.entry-points."mobman.backends"]
hello_model = "mobman_hello:make_backend"
"""

HELLO_MODULE = '''\
"""A third party's controller type and backend."""

from dataclasses import dataclass

import numpy as np

from mobman.control import Controller


@dataclass(frozen=True)
class HelloParams:
    joints: tuple[str, ...] = ()
    effort: float = 0.0


class HelloController(Controller):
    """Commands one constant effort on every joint."""

    type_name = "hello_effort"
    description = "a third party's constant effort"
    params_type = HelloParams

    def compute(self, tick, t_s, dt_s, state):
        return np.full(len(self.joints), self.params.effort), ()


def make_backend(config):
    """The project's model backend, built by a third party's factory."""
    from services.sim.model_backend import ModelBackend

    return ModelBackend(config.world, physics_dt_s=config.physics_dt_s)
'''

BROKEN_PYPROJECT = """\
[build-system]
requires = ["setuptools"]
build-backend = "setuptools.build_meta"

[project]
name = "brokenplugins"
version = "0.2.0"

[tool.setuptools]
py-modules = ["brokenplugins"]

[project.entry-points."mobman.controllers"]
missing_module = "brokenplugins_no_such_module:Thing"
not_a_controller = "brokenplugins:NotAController"
renamed = "brokenplugins:Renamed"

[project.entry-points."mobman.backends"]
missing_backend = "brokenplugins_no_such_module:make_backend"
"""

BROKEN_MODULE = '''\
"""Entry points that do not name a Controller, and one whose class names another type."""

from mobman.control import Controller


class NotAController:
    pass


class Renamed(Controller):
    type_name = "something_else"
'''


def _install(base: Path, name: str, pyproject: str, module: str, text: str) -> Path:
    """Write a distribution's sources under ``base`` and pip-install it into a folder of its own."""
    source = base / f"{name}_src"
    source.mkdir()
    (source / "pyproject.toml").write_text(pyproject)
    (source / f"{module}.py").write_text(text)
    target = base / f"{name}_site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-build-isolation", "--no-deps"]
        + ["--no-index", "--target", str(target), str(source)],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return target


@pytest.fixture(scope="module")
def sites(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The installed folders of the two distributions (``hello``, ``broken``)."""
    base = tmp_path_factory.mktemp("plugins")
    return {
        "hello": _install(base, "hello", HELLO_PYPROJECT, "mobman_hello", HELLO_MODULE),
        "broken": _install(base, "broken", BROKEN_PYPROJECT, "brokenplugins", BROKEN_MODULE),
    }


def _pythonpath(*folders: Path) -> str:
    return os.pathsep.join([*map(str, folders), *filter(None, [os.environ.get("PYTHONPATH")])])


def _python(code: str, *folders: Path) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in a fresh interpreter with ``folders`` on its path."""
    env = {**os.environ, "PYTHONPATH": _pythonpath(*folders)}
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_controller_types_has_the_entry_point(sites: dict[str, Path]) -> None:
    """controller_types() holds an installed distribution's 'hello_effort', its class from the entry point."""
    done = _python(
        """
        from mobman.control import controller_types
        cls = controller_types()["hello_effort"]
        print(cls.__module__, cls.__qualname__)
        """,
        sites["hello"],
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["mobman_hello", "HelloController"]


def test_broken_entry_points_are_skipped_with_a_warning(sites: dict[str, Path]) -> None:
    """Entry points that fail to import or name no Controller are skipped with a warning naming the distribution and the error; the rest load."""
    done = _python(
        """
        import json
        from mobman.control import controller_types
        print(json.dumps(sorted(controller_types())))
        """,
        sites["broken"],
        sites["hello"],
    )
    assert done.returncode == 0, done.stderr
    types_ = set(json.loads(done.stdout))
    assert {"computed_torque", "nonsmooth_backstepping", "hello_effort"} <= types_
    assert not {"missing_module", "not_a_controller"} & types_
    warnings = [line for line in done.stderr.splitlines() if "skipping controller type" in line]
    assert len(warnings) == 2, done.stderr
    assert all("brokenplugins 0.2.0" in line for line in warnings)
    assert any("ModuleNotFoundError" in line and "missing_module" in line for line in warnings)
    assert any("not a Controller subclass" in line for line in warnings)


def test_the_entry_point_name_is_the_type_name(sites: dict[str, Path]) -> None:
    """A class whose type_name differs is registered under the entry point's name only, with a warning."""
    done = _python(
        """
        from mobman.control import controller_types
        types_ = controller_types()
        print(types_["renamed"].__qualname__, "something_else" in types_)
        """,
        sites["broken"],
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["Renamed", "False"]
    assert "says type_name 'something_else'; registered as 'renamed'" in done.stderr


def test_make_backend_builds_an_entry_point_backend(sites: dict[str, Path]) -> None:
    """SimConfig accepts the entry point's backend name and make_backend builds it with the factory, in the configured initial state."""
    done = _python(
        """
        from services.sim.backend import make_backend
        from services.sim.config import load_sim_config
        from services.sim.model_backend import ModelBackend
        config = load_sim_config(
            None,
            {"world": "wam", "backend": "hello_model", "initial_joint_positions": {"wam_joint_2": 0.3}},
        )
        backend = make_backend(config)
        q, _, _ = backend.read_joints()
        print(type(backend) is ModelBackend, backend.name, q[backend.joint_names.index("wam_joint_2")])
        """,
        sites["hello"],
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "wam", "0.3"]


def test_a_backend_that_cannot_import_is_a_config_error(sites: dict[str, Path]) -> None:
    """make_backend of an entry point that fails to import is a ConfigError naming the distribution and the error."""
    done = _python(
        """
        from mobman.errors import ConfigError
        from services.sim.backend import make_backend
        from services.sim.config import load_sim_config
        config = load_sim_config(None, {"world": "wam", "backend": "missing_backend"})
        try:
            make_backend(config)
        except ConfigError as exc:
            print(exc.key, "|", exc.data["got"])
        """,
        sites["broken"],
    )
    assert done.returncode == 0, done.stderr
    key, got = done.stdout.split("|")
    assert key.strip() == "backend"
    assert "brokenplugins 0.2.0" in got and "ModuleNotFoundError" in got


def test_unknown_backend_lists_the_entry_points_too(sites: dict[str, Path]) -> None:
    """An unknown backend name is a ConfigError listing the built-in and the entry-point backends."""
    done = _python(
        """
        from mobman.errors import ConfigError
        from services.sim.config import load_sim_config
        try:
            load_sim_config(None, {"world": "wam", "backend": "gazebo"})
        except ConfigError as exc:
            print(exc.key, "|", exc.data["expected"])
        """,
        sites["hello"],
    )
    assert done.returncode == 0, done.stderr
    key, expected = done.stdout.split("|")
    assert key.strip() == "backend"
    assert "one of pybullet, model, hello_model" in expected


# ---------------------------------------------------------------------- a real stack


@pytest.fixture(scope="module")
def stack(
    sites: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[SupervisedStack]:
    """Sim, twil_ctrl and the supervisor as processes with both distributions on their path."""
    with pytest.MonkeyPatch.context() as patch:
        # the processes inherit it
        patch.setenv("PYTHONPATH", _pythonpath(sites["broken"], sites["hello"]))
        with SupervisedStack("twil", [twil_host()], tmp_path_factory.mktemp("plugin_stack")) as s:
            yield s


def control(s: SupervisedStack, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mobman.cli", "control", *args, *bus_args(s.peer_config())],
        capture_output=True,
        text=True,
        timeout=90,
    )


@pytest.mark.slow
def test_control_types_lists_the_entry_point_type(stack: SupervisedStack) -> None:
    """With a broken distribution beside it, `mobman control types` lists hello_effort and the built-ins of the host."""
    out = control(stack, "types", "--json")
    assert out.returncode == 0, out.stderr
    types_ = {t["type"] for t in json.loads(out.stdout)["types"] if t["host"] == "twil_ctrl"}
    assert {"hello_effort", "nonsmooth_backstepping", "effort_forward"} <= types_
    assert not {"missing_module", "not_a_controller"} & types_


@pytest.mark.slow
def test_control_load_loads_the_entry_point_type(stack: SupervisedStack) -> None:
    """`mobman control load hello --type hello_effort` loads it on the host and `control list` shows it."""
    out = control(stack, "load", "hello", "--type", "hello_effort")
    assert out.returncode == 0, out.stderr
    stack.wait_controllers(lambda states: "hello" in states, timeout_s=20.0)
    listed = control(stack, "list", "--json")
    assert listed.returncode == 0, listed.stderr
    rows = {c["name"]: c for c in json.loads(listed.stdout)["controllers"]}
    assert rows["hello"]["type"] == "hello_effort"
    assert rows["hello"]["host"] == "twil_ctrl"
    assert rows["hello"]["state"] == "unconfigured"
