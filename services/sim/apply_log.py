"""Per-tick log of what the simulator applied (``--apply-log FILE``).

JSON lines, for auditing the claim table against the commands (tests of the supervisor's switches,
fault analyses).

Line 1 is a header ``{"interfaces": [...]}`` (the command interfaces, in the order of every
later list). Then one line per tick, written after the commands of the tick were collected and
before physics stepped::

    {"tick": k, "owners": [owner or null, ...], "applied": [controller or null, ...]}

``owners[i]`` is the owner of interface i in the claim table in force for tick k; ``applied[i]``
is the controller whose command entry for tick k was applied to it (null: nobody's, so the
safe command, zero effort). By construction ``applied[i]`` is ``owners[i]`` or null; the log
lets an independent reader check it. Lines are flushed every ``flush_every`` ticks and on close.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO


class ApplyLog:
    """Writes the per-tick applied-owner log.

    Args:
        path: File to write (truncated).
        interfaces: Command interfaces, in the mixer's joint order.
        flush_every: Flush after this many tick lines.
    """

    def __init__(self, path: str | Path, interfaces: Sequence[str], flush_every: int = 200) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: TextIO | None = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 (closed by close())
        self._file.write(json.dumps({"interfaces": list(interfaces)}) + "\n")
        self._flush_every = max(1, flush_every)
        self._pending = 0
        self._dumps = json.JSONEncoder(separators=(",", ":")).encode

    def write(self, tick: int, owners: Sequence[str | None], applied: Sequence[str | None]) -> None:
        """Log tick ``tick``: owner and applied controller per interface."""
        f = self._file
        if f is None:
            return
        f.write(
            self._dumps({"tick": tick, "owners": list(owners), "applied": list(applied)}) + "\n"
        )
        self._pending += 1
        if self._pending >= self._flush_every:
            f.flush()
            self._pending = 0

    def flush(self) -> None:
        """Flush what was written."""
        if self._file is not None:
            self._file.flush()
            self._pending = 0

    def close(self) -> None:
        """Flush and close (idempotent)."""
        if self._file is not None:
            self._file.close()
            self._file = None


def read_apply_log(path: str | Path) -> tuple[list[str], list[dict[str, object]]]:
    """The interfaces and the tick records of a log (a last, partly written line is skipped)."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    interfaces = list(json.loads(lines[0])["interfaces"])
    records = []
    for line in lines[1:]:
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return interfaces, records


__all__ = ["ApplyLog", "read_apply_log"]
