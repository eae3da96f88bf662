"""Import rules of ARCHITECTURE.md: the library's maths never touches I/O, only mobman.bus imports zenoh, and every exception has one root."""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PURE = ["mobman/models", "mobman/control", "mobman/ident"]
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


def test_pure_packages_do_not_import_the_bus_or_runtime():
    """The maths packages never import mobman.bus or mobman.runtime (import direction services → runtime/bus → msgs → models)."""
    offenders = {}
    for package in PURE:
        for p in (ROOT / package).rglob("*.py"):
            bad = [m for m in imported_modules(p) if m.startswith(("mobman.bus", "mobman.runtime"))]
            if bad:
                offenders[str(p.relative_to(ROOT))] = bad
    assert offenders == {}


def test_only_the_bus_imports_zenoh():
    """Inside mobman/, zenoh is imported only by mobman/bus."""
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "mobman").rglob("*.py")
        if "zenoh" in imported_modules(p) and "mobman/bus" not in str(p.relative_to(ROOT))
    ]
    assert offenders == []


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
