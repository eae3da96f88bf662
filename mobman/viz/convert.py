"""``mobman bag to-rerun``: an MCAP recording to a Rerun ``.rrd``, headless."""

from __future__ import annotations

import tempfile
from pathlib import Path

from mobman.extras import missing_extra

try:
    import rerun as rr
except ModuleNotFoundError as exc:  # the viz extra
    raise missing_extra(exc, "viz") from exc

from mobman.errors import MessageError
from mobman.msgs import codec
from mobman.record.reader import read_attachment, read_messages
from mobman.viz.blueprint import default_blueprint
from mobman.viz.rerun_log import RerunSink


def urdf_name_for(robots: set[str]) -> str:
    """The URDF that holds the robots seen (``twil_wam`` for both, else the one)."""
    if {"twil", "wam"} <= robots:
        return "twil_wam"
    return next(iter(sorted(robots)), "twil_wam")


def _robots_in(path: Path) -> set[str]:
    robots: set[str] = set()
    for m in read_messages(path, include_derived=False):
        if m.schema_name == "mobman.JointState":
            try:
                robots.add(codec.decode_any(m.payload, m.schema_name).robot)  # type: ignore[attr-defined]
            except MessageError:
                continue
            if len(robots) >= 2:
                break
    return robots


def mcap_to_rrd(
    mcap_path: str | Path, rrd_path: str | Path, *, urdf: str | Path | None = None
) -> dict[str, int]:
    """Convert a recording to ``.rrd`` (with the default blueprint).

    The URDF comes from ``urdf``, else from the recording's attachment ``robots/<name>.urdf``
    (the robots seen in its joint states), else from ``robots/``.

    Returns:
        Messages converted per schema name.
    """
    mcap_path = Path(mcap_path)
    rec = rr.RecordingStream("mobman", recording_id=str(mcap_path.resolve()))
    rec.save(str(rrd_path), default_blueprint=default_blueprint())
    counts: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        urdf_path: Path | None = Path(urdf) if urdf else None
        if urdf_path is None:
            name = urdf_name_for(_robots_in(mcap_path))
            data = read_attachment(mcap_path, f"robots/{name}.urdf")
            if data is not None:
                urdf_path = Path(tmp) / f"{name}.urdf"
                urdf_path.write_bytes(data)
            else:
                from mobman import ROBOTS_DIR

                candidate = ROBOTS_DIR / f"{name}.urdf"
                urdf_path = candidate if candidate.exists() else None
        sink = RerunSink(rec, urdf_path)
        for i, m in enumerate(read_messages(mcap_path, include_derived=False)):
            try:
                message = codec.decode_any(m.payload, m.schema_name, key_expr=m.key_expr)
            except MessageError:
                continue
            counts[m.schema_name] = counts.get(m.schema_name, 0) + 1
            sink.add(message)
            if i % 20000 == 19999:
                sink.flush()
        sink.close()
    rec.disconnect()
    return counts


__all__ = ["mcap_to_rrd", "urdf_name_for"]
