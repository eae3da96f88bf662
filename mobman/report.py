"""``out/report.md``.

The scenarios of ``mobman main``, their metrics next to the targets and the thesis's results, the
figures (PNG, relative links) and the recordings.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def _rel(path: Path | str, base: Path) -> str:
    return os.path.relpath(Path(path).resolve(), base.resolve())


def _mark(ok: bool | None) -> str:
    return "—" if ok is None else ("✅" if ok else "❌")


def write_report(
    out_dir: Path, results: Sequence[dict[str, Any]], *, quick: bool, wall_s: float
) -> Path:
    """Write ``out_dir/report.md``.

    Args:
        out_dir: Output directory (the report links the files relative to it).
        results: Per scenario: ``name``, ``title``, ``thesis``, ``rows`` (``suite.Row``), ``plots``,
            ``recordings``, ``wall_s``, ``error`` (None or the message), ``summary_file``.
        quick: Whether it was the short CI version.
        wall_s: Total wall-clock time [s].
    """
    out_dir = Path(out_dir)
    lines = [
        "# mobman — the thesis end to end",
        "",
        f"{'Quick (CI) run' if quick else 'Full run'} of `mobman main`: every scenario against the stack over Zenoh "
        f"(sim, controller hosts, recorder as separate processes), {time.strftime('%Y-%m-%d %H:%M')}, "
        f"{platform.node()}, {os.cpu_count()} cores, total {wall_s:.0f} s.",
        "",
        "## Summary",
        "",
        "| scenario | result | checks passed | wall [s] | recording |",
        "|---|---|---|---|---|",
    ]
    for r in results:
        checks = [row for row in r["rows"] if row.ok is not None]
        passed = sum(1 for row in checks if row.ok)
        verdict = "error" if r["error"] else ("pass" if passed == len(checks) else "FAIL")
        recs = ", ".join(f"[{Path(p).name}]({_rel(p, out_dir)})" for p in r["recordings"]) or "—"
        lines.append(
            f"| {r['title']} | {verdict} | {passed}/{len(checks)} | {r['wall_s']:.0f} | {recs} |"
        )
    lines += ["", "✅ meets the target, ❌ misses it, — reported only (qualitative).", ""]
    missed = [(r, row) for r in results for row in r["rows"] if row.ok is False]
    failed = [r for r in results if r["error"]]
    if missed or failed:
        lines += ["## Targets missed", ""]
        if failed:
            lines += ["Failed (no result): " + ", ".join(r["title"] for r in failed) + ".", ""]
        if missed:
            lines += [
                "| scenario | metric | measured | target | missed by |",
                "|---|---|---|---|---|",
            ]
            for r, row in missed:
                lines.append(
                    f"| {r['title']} | {row.metric} | {row.measured} | {row.target} | {getattr(row, 'missed_by', '') or '—'} |"
                )
            lines.append("")
    for r in results:
        lines += [f"## {r['title']}", ""]
        if r["thesis"]:
            lines += [f"Thesis: {r['thesis']}.", ""]
        if r["error"]:
            lines += ["**The scenario failed:**", "", "```", str(r["error"])[-3000:], "```", ""]
        if r["rows"]:
            lines += ["| metric | measured | target | | thesis |", "|---|---|---|---|---|"]
            for row in r["rows"]:
                lines.append(
                    f"| {row.metric} | {row.measured} | {row.target} | {_mark(row.ok)} | {row.thesis} |"
                )
            lines.append("")
        if r.get("summary_file"):
            lines += [
                f"Summary: [{Path(r['summary_file']).name}]({_rel(r['summary_file'], out_dir)})",
                "",
            ]
        for p in r["plots"]:
            lines.append(f"![{Path(p).stem}]({_rel(p, out_dir)})")
        lines.append("")
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


__all__ = ["write_report"]
