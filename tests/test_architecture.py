"""Import rules of ARCHITECTURE.md: the library's maths never touches I/O, only mobman.bus imports zenoh, and every exception has one root."""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PURE = ["mobman/models", "mobman/control", "mobman/ident", "mobman/description"]
IO_LIBRARIES = {"zenoh", "pybullet", "pybullet_data", "rerun", "mcap", "services"}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
            if node.module.startswith("mobman."):
                names.add(node.module)
    return names


@pytest.mark.parametrize("package", PURE)
def test_pure_packages_import_no_io_library(package):
    """mobman.models, mobman.control and mobman.ident import none of zenoh, pybullet, rerun, mcap or services."""
    offenders = {
        str(p.relative_to(ROOT)): sorted(imported_modules(p) & IO_LIBRARIES)
        for p in (ROOT / package).rglob("*.py")
        if imported_modules(p) & IO_LIBRARIES
    }
    assert offenders == {}


#: The layers above the maths (import direction services → runtime/bus → msgs → models).
OUTER_LAYERS = (
    "mobman.bus",
    "mobman.runtime",
    "mobman.record",
    "mobman.viz",
    "mobman.scenarios",
    "mobman.cli",
)


def test_pure_packages_do_not_import_the_bus_or_runtime():
    """The maths packages never import mobman.bus, runtime, record, viz, scenarios or cli (import direction services → runtime/bus → msgs → models)."""
    offenders = {}
    for package in PURE:
        for p in (ROOT / package).rglob("*.py"):
            bad = [m for m in imported_modules(p) if m.startswith(OUTER_LAYERS)]
            if bad:
                offenders[str(p.relative_to(ROOT))] = bad
    assert offenders == {}


#: Where the tree's Python lives (besides the package, the services, the tests, the benchmarks).
TREE = ["mobman", "services", "tests", "benchmarks", "scripts"]
#: Files outside mobman/bus allowed raw Zenoh, each for a reason.
RAW_ZENOH_ALLOWED = {
    # the ceilings the bus is measured against are raw zenoh-python by definition
    "benchmarks/sim_step.py",
    "benchmarks/bus_roundtrip.py",
    # the recorder benchmark's floor: a bare Zenoh subscriber, the least any recorder can cost
    "benchmarks/recorder.py",
}


def tree_files() -> list[Path]:
    return sorted(p for d in TREE if (ROOT / d).is_dir() for p in (ROOT / d).rglob("*.py"))


def outside_the_bus(path: Path) -> bool:
    rel = path.relative_to(ROOT).as_posix()
    return not rel.startswith("mobman/bus/") and rel not in RAW_ZENOH_ALLOWED


def test_only_the_bus_imports_zenoh():
    """In the whole tree (mobman, services, tests, benchmarks), zenoh is imported only by mobman/bus."""
    offenders = [
        str(p.relative_to(ROOT))
        for p in tree_files()
        if outside_the_bus(p) and "zenoh" in imported_modules(p)
    ]
    assert offenders == []


def raw_session_uses(path: Path) -> list[int]:
    """Lines where a bus's Zenoh session is reached (``<…bus>.session``)."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Attribute) and node.attr == "session":
            owner = node.value
            name = (
                owner.id
                if isinstance(owner, ast.Name)
                else owner.attr
                if isinstance(owner, ast.Attribute)
                else ""
            )
            if name == "bus" or name.endswith("_bus"):
                lines.append(node.lineno)
    return lines


def test_nothing_outside_the_bus_touches_a_raw_zenoh_session():
    """No module outside mobman/bus reaches a Bus's Zenoh session (Bus.raw_subscriber, raw_publisher and query_raw are the bus's raw API)."""
    offenders = {
        str(p.relative_to(ROOT)): lines
        for p in tree_files()
        if outside_the_bus(p) and (lines := raw_session_uses(p))
    }
    assert offenders == {}


def test_the_raw_session_rule_can_fail(tmp_path):
    """The session rule finds ``bus.session`` and ``self.bus.session`` in a module."""
    module = tmp_path / "m.py"
    module.write_text("def f(bus, h):\n    bus.session.put('k', b'')\n    h.bus.session.get('k')\n")
    assert raw_session_uses(module) == [2, 3]


#: What mobman/msgs may import: the standard library, msgspec, itself and mobman.errors.
MSGS_ALLOWED = {"msgspec", "mobman", "mobman.errors"}


def test_msgs_imports_no_transport():
    """mobman/msgs imports only msgspec, the standard library and mobman.errors (no transport, no I/O layer)."""
    import sys

    offenders = {}
    for p in (ROOT / "mobman/msgs").rglob("*.py"):
        bad = sorted(
            m
            for m in imported_modules(p)
            if "." not in m
            and m not in sys.stdlib_module_names
            and m not in MSGS_ALLOWED
            or m.startswith("mobman.")
            and not m.startswith("mobman.msgs")
            and m not in MSGS_ALLOWED
        )
        if bad:
            offenders[str(p.relative_to(ROOT))] = bad
    assert offenders == {}


#: Built-in exception classes a project exception must not derive from directly.
_BUILTIN_EXCEPTIONS = {
    name
    for name in dir(builtins)
    if isinstance(getattr(builtins, name), type)
    and issubclass(getattr(builtins, name), BaseException)
}


def test_every_project_exception_derives_from_the_root():
    """Every exception class defined in mobman/ or services/ derives from MobmanError (only the root derives from Exception)."""
    stray = []
    for path in sorted([*(ROOT / "mobman").rglob("*.py"), *(ROOT / "services").rglob("*.py")]):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.ClassDef):
                continue
            bases = {b.id for b in node.bases if isinstance(b, ast.Name)}
            if bases & _BUILTIN_EXCEPTIONS and not (
                node.name == "MobmanError" and path.name == "errors.py"
            ):
                stray.append(
                    f"{path.relative_to(ROOT)}:{node.lineno} {node.name}({', '.join(sorted(bases))})"
                )
    assert not stray, "derive these from mobman.errors.MobmanError: " + "; ".join(stray)
