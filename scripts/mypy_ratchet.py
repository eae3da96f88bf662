"""The mypy ratchet: strict on the pure layers, error counts that may only go down.

``mypy --strict`` runs on mobman/models, mobman/control, mobman/ident and mobman/msgs, where the
target is no error at all; the rest of the tree (mobman's other packages and services/) is
checked non-strict. Each package's error count is compared with ``.ci/mypy-baseline.txt``: more
errors than its baseline fails, fewer asks for the baseline to be lowered (``--update`` writes
the counts measured). A package absent from the baseline may have no error.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STRICT = ["mobman/models", "mobman/control", "mobman/ident", "mobman/msgs"]
RATCHET = ["mobman", "services"]
BASELINE = ROOT / ".ci" / "mypy-baseline.txt"
_ERROR = re.compile(r"^(?P<path>[^:\s]+\.py):\d+(?::\d+)?: error: ")


def run_mypy(args: list[str]) -> tuple[int, str]:
    """Run mypy from the checkout's root; its exit code and output."""
    proc = subprocess.run(
        [sys.executable, "-m", "mypy", *args], cwd=ROOT, capture_output=True, text=True
    )
    return proc.returncode, proc.stdout + proc.stderr


def module_of(path: str) -> str:
    """The ratchet's unit for a file: ``mobman/<package>`` or ``services/<service>``."""
    parts = Path(path).parts
    return "/".join(parts[:2]) if len(parts) > 2 else parts[0]


def count_errors(output: str, strict: bool) -> Counter[str]:
    """Errors per ratchet unit in mypy's output.

    A strict run counts only the strict packages' files (as ``strict:<package>``), a non-strict
    run only the others'.
    """
    counts: Counter[str] = Counter()
    for line in output.splitlines():
        match = _ERROR.match(line)
        if match is None:
            continue
        in_strict = any(match["path"].startswith(p + "/") for p in STRICT)
        if in_strict and strict:
            counts["strict:" + module_of(match["path"])] += 1
        elif not in_strict and not strict:
            counts[module_of(match["path"])] += 1
    return counts


def read_baseline() -> dict[str, int]:
    """``unit count`` per line; ``#`` starts a comment."""
    baseline: dict[str, int] = {}
    if BASELINE.exists():
        for line in BASELINE.read_text().splitlines():
            line = line.split("#", 1)[0].strip()
            if line:
                unit, count = line.split()
                baseline[unit] = int(count)
    return baseline


def write_baseline(counts: Counter[str]) -> None:
    """Write the measured counts as the new baseline."""
    lines = [
        "# mypy errors per package: scripts/mypy_ratchet.py fails when a count goes up; lower it",
        "# when it goes down (python scripts/mypy_ratchet.py --update). strict:<package> counts",
        "# `mypy --strict` errors in the strict layers (the target is none: no line).",
    ]
    lines += [f"{unit} {count}" for unit, count in sorted(counts.items()) if count]
    BASELINE.write_text("\n".join(lines) + "\n")


def main() -> int:
    """Run the strict check and the ratchet; 0 when no count exceeds its baseline."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--update", action="store_true", help="write the counts as the baseline")
    args = parser.parse_args()

    _, strict_out = run_mypy(["--strict", *STRICT])
    _, out = run_mypy(RATCHET)
    counts = count_errors(strict_out, strict=True) + count_errors(out, strict=False)
    if args.update:
        write_baseline(counts)
        print(f"baseline written: {sum(counts.values())} errors")
        return 0
    baseline = read_baseline()
    failed = False
    for unit in sorted(set(counts) | set(baseline)):
        now, allowed = counts.get(unit, 0), baseline.get(unit, 0)
        if now > allowed:
            failed = True
            print(f"mypy ratchet: {unit} has {now} errors, baseline {allowed}:", file=sys.stderr)
            package = unit.removeprefix("strict:")
            for line in (strict_out if unit.startswith("strict:") else out).splitlines():
                m = _ERROR.match(line)
                if m and module_of(m["path"]) == package:
                    print("  " + line, file=sys.stderr)
        elif now < allowed:
            print(
                f"mypy ratchet: {unit} is down to {now} errors from {allowed}: lower the baseline"
                " (python scripts/mypy_ratchet.py --update)"
            )
    strict_now = sum(n for u, n in counts.items() if u.startswith("strict:"))
    rest_now = sum(counts.values()) - strict_now
    rest_allowed = sum(n for u, n in baseline.items() if not u.startswith("strict:"))
    print(
        f"mypy --strict on {', '.join(STRICT)}: {strict_now} errors;"
        f" mypy elsewhere: {rest_now} errors (baseline {rest_allowed})"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
