"""``mobman view``: the live stack in Rerun, straight from Zenoh."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from mobman.extras import missing_extra

try:
    import rerun as rr
except ModuleNotFoundError as exc:  # the viz extra
    raise missing_extra(exc, "viz") from exc

from mobman import ROBOTS_DIR
from mobman.bus import Bus, Subscriber
from mobman.msgs import Message
from mobman.viz.blueprint import default_blueprint
from mobman.viz.rerun_log import RerunSink


def view_live(
    bus: Bus,
    *,
    urdf: str | Path | None = None,
    world: str = "twil_wam",
    save: str | Path | None = None,
    connect_url: str | None = None,
    spawn: bool = False,
    stop: threading.Event | None = None,
    duration_s: float = 0.0,
    flush_period_s: float = 0.1,
) -> int:
    """Stream every message under the bus prefix into Rerun until ``stop`` (or ``duration_s``).

    Args:
        bus: The bus whose prefix is streamed.
        urdf: Robot description (default ``robots/<world>.urdf``).
        world: The simulator's world (its URDF is the default ``urdf``).
        save: Write an ``.rrd`` instead of (or as well as nothing else) streaming to a viewer.
        connect_url: gRPC URL of a running viewer (``rerun+http://127.0.0.1:9876/proxy``).
        spawn: Start a viewer process.
        stop: Ends the stream when set (default: a new event, so only ``duration_s`` ends it).
        duration_s: Stream for this long [s] (0: until ``stop``).
        flush_period_s: Period of the sink's flush to the viewer [s].

    Returns:
        Messages logged.
    """
    stop = stop or threading.Event()
    rec = rr.RecordingStream("mobman_live")
    if save:
        rec.save(str(save), default_blueprint=default_blueprint())
    elif spawn:
        rec.spawn(default_blueprint=default_blueprint())
    else:
        rec.connect_grpc(
            connect_url or "rerun+http://127.0.0.1:9876/proxy",
            default_blueprint=default_blueprint(),
        )
    urdf_path = Path(urdf) if urdf else ROBOTS_DIR / f"{world}.urdf"
    sink = RerunSink(rec, urdf_path if urdf_path.exists() else None)
    sub: Subscriber[Message] = bus.subscriber(bus.key("**"), None, mode="queue", depth=1_000_000)
    start = time.monotonic()
    last_flush = start
    n = 0
    while not stop.is_set():
        got = sub.recv(0.05)
        while got is not None:
            sink.add(got.message)
            n += 1
            got = sub.recv(0.0)
        now = time.monotonic()
        if now - last_flush >= flush_period_s:
            sink.flush()
            last_flush = now
        if duration_s and now - start >= duration_s:
            break
    sink.close()
    rec.disconnect()
    return n


__all__ = ["view_live"]
