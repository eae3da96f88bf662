"""Every Markdown file a docstring or comment points to is in the repository.

Docstrings once pointed to design notes that lived outside the checkout (a developers' guide, a
thesis map); what they needed now stands in ARCHITECTURE.md or the module docstrings. A path
``x/y.md`` named in a docstring or a comment of mobman/, services/, tests/, scripts/ or
benchmarks/ must exist relative to the repository root, to the mentioning file's folder, or to
the package data root ``mobman/data`` (where ``schemas/README.md`` and the other package data
live). Generated outputs (``out/…``, ``report.md``, ``benchmarks.md``) are not pointers.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCANNED = ("mobman", "services", "tests", "scripts", "benchmarks")
DATA_ROOT = REPO / "mobman" / "data"
#: Files the project writes (outputs, not documentation).
GENERATED = {"report.md", "benchmarks.md"}
MD_PATH = re.compile(r"[\w./-]*\w\.md\b")


def prose_of(source: str) -> list[tuple[int, str]]:
    """(line, text) of every docstring and comment of a Python source."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc is not None and node.body:
                found.append((node.body[0].lineno, doc))
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            found.append((tok.start[0], tok.string))
    return found


def dangling(path: Path, text: str) -> list[str]:
    """The ``*.md`` paths in ``text`` (written in ``path``) that are not in the repository."""
    missing = []
    for name in MD_PATH.findall(text):
        if name in GENERATED or name.startswith(("out/", "out_dir/")):
            continue
        if name.startswith("/"):
            missing.append(name)  # outside the checkout, even if this machine has it
            continue
        if not any((base / name).is_file() for base in (REPO, path.parent, DATA_ROOT)):
            missing.append(name)
    return missing


def test_the_scan_flags_a_missing_and_an_absolute_note() -> None:
    """A docstring naming DESIGN.md or an absolute /…/README.md is flagged; ARCHITECTURE.md is not."""
    source = '"""See DESIGN.md and /work/notes/README.md."""\n# ARCHITECTURE.md, services/sim/README.md\n'
    here = REPO / "tests" / "x.py"
    texts = [t for _, t in prose_of(source)]
    assert [m for t in texts for m in dangling(here, t)] == ["DESIGN.md", "/work/notes/README.md"]


def test_every_md_named_in_docstrings_and_comments_exists() -> None:
    """No docstring or comment in the scanned folders points to a Markdown file that is not here."""
    offenders = [
        f"{path.relative_to(REPO)}:{line} {name}"
        for folder in SCANNED
        for path in sorted((REPO / folder).rglob("*.py"))
        if path != Path(__file__).resolve()
        for line, text in prose_of(path.read_text())
        for name in dangling(path, text)
    ]
    assert not offenders, "bring what these point to into the repository: " + "; ".join(offenders)
