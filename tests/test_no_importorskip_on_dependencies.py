"""No test skips itself when a hard dependency is missing: a broken install must fail, not skip.

``pytest.importorskip`` is kept for the optional extras only (``foxglove``: foxglove-sdk and the
websockets client its live test uses). Everything in ``[project] dependencies`` of pyproject.toml,
and the project's own packages, is imported plainly.
"""

from __future__ import annotations

import ast
import re
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: Import names of the distributions in ``[project] dependencies`` (distribution -> modules).
IMPORT_NAMES: dict[str, tuple[str, ...]] = {
    "eclipse-zenoh": ("zenoh",),
    "numpy": ("numpy",),
    "msgspec": ("msgspec",),
    "typer": ("typer",),
    "rich": ("rich",),
    "pyyaml": ("yaml",),
    "pin": ("pinocchio",),
    "pybullet": ("pybullet", "pybullet_data"),
    "mcap": ("mcap",),
    "rerun-sdk": ("rerun",),
    "matplotlib": ("matplotlib",),
    "ruckig": ("ruckig",),
    "scipy": ("scipy",),
}
#: The project's own top-level packages: never optional.
OWN = ("mobman", "services", "tests")


def _dependency_names() -> list[str]:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    return [re.split(r"[<>=!~;\[ ]", d, maxsplit=1)[0].lower() for d in project["dependencies"]]


def hard_modules() -> set[str]:
    """Top-level import names that must never be importorskip'd."""
    modules = set(OWN)
    for name in _dependency_names():
        modules.update(IMPORT_NAMES[name])
    return modules


def importorskip_targets(source: str) -> list[tuple[int, str]]:
    """(line, module) of every ``importorskip("module")`` call in ``source`` (any receiver)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if name != "importorskip":
            continue
        arg = node.args[0] if node.args else None
        module = arg.value if isinstance(arg, ast.Constant) and isinstance(arg.value, str) else "?"
        found.append((node.lineno, module))
    return found


def test_every_dependency_has_its_import_names() -> None:
    """Each [project] dependency is in IMPORT_NAMES, so a new dependency is checked too."""
    missing = [n for n in _dependency_names() if n not in IMPORT_NAMES]
    assert not missing, f"add the import names of {missing} to IMPORT_NAMES"


def test_the_scan_finds_an_importorskip_of_a_dependency() -> None:
    """The scanner sees pytest.importorskip and a bare importorskip, dotted names included."""
    source = 'import pytest\npb = pytest.importorskip("pybullet")\nimportorskip("mobman.models.wam_ik")\n'
    targets = importorskip_targets(source)
    assert targets == [(2, "pybullet"), (3, "mobman.models.wam_ik")]
    assert all(m.split(".")[0] in hard_modules() for _, m in targets)


def test_no_test_importorskips_a_hard_dependency() -> None:
    """No file under tests/ calls importorskip on a [project] dependency or a project package."""
    hard = hard_modules()
    offenders = [
        f"{path.relative_to(REPO)}:{line} importorskip({module!r})"
        for path in sorted((REPO / "tests").rglob("*.py"))
        for line, module in importorskip_targets(path.read_text())
        if module == "?" or module.split(".")[0] in hard
    ]
    assert not offenders, "import these plainly (a missing one is a broken install): " + "; ".join(
        offenders
    )
